"""A resumable PPO training run (rsl-rl's PPO, our loop around it).

Why not ``OnPolicyRunner.learn``: we need a checkpoint when the run is interrupted
(Ctrl-C, SIGTERM), a compact progress line, per-episode metrics such as the ESR, and
a run folder with everything in it (see ``run_dir.RunDir``). The PPO maths, storage and
models are rsl-rl's own.
"""

from __future__ import annotations

import contextlib
import io
import json
import signal
import time
from pathlib import Path

import torch

from deepgait_warp.config import dump_toml
from deepgait_warp.errors import UserInputError
from deepgait_warp.io_utils import atomic_write_text
from deepgait_warp.learning.checkpoint import load_checkpoint, obs_spec_of, save_checkpoint
from deepgait_warp.learning.export import export_actor, write_onnx_meta
from deepgait_warp.learning.plots import plot_learning_curves
from deepgait_warp.learning.progress import EpisodeTracker, ProgressPrinter
from deepgait_warp.learning.run_config import run_config_document
from deepgait_warp.learning.run_dir import RunDir


def _first_difference(a, b, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                return f"{path}{key}"
            diff = _first_difference(a[key], b[key], f"{path}{key}.")
            if diff:
                return diff
        return None
    return None if a == b else path.rstrip(".")


class _Interrupt:
    """Turns SIGTERM into KeyboardInterrupt so both end in a checkpoint."""

    def __enter__(self):
        self._old = signal.getsignal(signal.SIGTERM)

        def handler(signum, frame):
            raise KeyboardInterrupt

        try:
            signal.signal(signal.SIGTERM, handler)
        except ValueError:  # not the main thread (e.g. inside a test runner thread)
            self._old = None
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
        return False


def train_policy(
    env,
    train_cfg: dict,
    run_dir: str | Path,
    iterations: int,
    *,
    resume: bool = False,
    seed: int = 0,
    kind: str,
    resolved_config: dict,
    config_document: dict | None = None,
    log_every: int = 1,
    printer=print,
) -> RunDir:
    """Train ``env``'s policy with PPO until ``iterations`` in total are done.

    ``iterations`` counts from the start of the run, so a resumed run goes on from
    its last checkpoint to the same total. ``resolved_config`` (plain data, the
    environment's and the command's settings) is stored in the checkpoints and must match on
    resume. ``config_document`` is written to DIR/config.toml (``run_config.py``; default: a run
    config of ``resolved_config`` as the [KIND] table). Returns the run folder.
    """
    from rsl_rl.algorithms import PPO

    if iterations <= 0:
        raise UserInputError(f"--iterations: {iterations} is not allowed; expected an integer >= 1")
    run = RunDir(Path(run_dir))
    latest = run.latest_checkpoint()
    if latest is not None and not resume:
        raise UserInputError(
            f"--run-dir {str(run.root)!r} already holds checkpoints; pass --resume to continue it or choose a new folder"
        )
    if resume and latest is None:
        raise UserInputError(f"--resume: {str(run.root)!r} holds no checkpoint to resume from")

    device = str(env.device)
    torch.manual_seed(seed)
    obs = env.get_observations().to(device)
    train_cfg = json.loads(json.dumps(train_cfg))  # a private copy rsl-rl may edit
    train_cfg.setdefault("multi_gpu", None)
    history: list[dict] = []
    start_iteration = 0
    state = None
    if latest is not None:
        state = load_checkpoint(latest)
        diff = _first_difference(state["meta"]["env_config"], resolved_config)
        if diff is not None:
            raise UserInputError(
                f"--resume: setting {diff!r} differs from the run's config.toml; resume with the same settings"
            )
        train_cfg = state["meta"]["train_cfg"]
        history = state["meta"]["history"]
        start_iteration = int(state["iteration"])
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints whole model summaries
        alg = PPO.construct_algorithm(obs, env, train_cfg, device)
    if state is not None:
        # a run seeded from a shipped (trimmed) policy has its actor only: critic and optimiser start fresh
        full = "critic_state_dict" in state and "optimizer_state_dict" in state
        alg.load(state, None if full else {"actor": True}, strict=True)
        torch.set_rng_state(state["torch_rng_state"])

    run.root.mkdir(parents=True, exist_ok=True)
    if config_document is None:
        config_document = run_config_document(kind, resolved_config, train_cfg, {"seed": seed, "iterations": iterations})
    atomic_write_text(run.config, dump_toml(config_document))
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(log_dir=str(run.tensorboard), flush_secs=10)
    meta = {
        "kind": kind,
        "train_cfg": train_cfg,
        "obs_spec": obs_spec_of(obs),
        "num_actions": int(env.num_actions),
        "env_config": resolved_config,
        "history": history,
    }
    steps_per_iteration = int(train_cfg["num_steps_per_env"])
    save_interval = int(train_cfg.get("save_interval", 50))
    samples_per_iteration = steps_per_iteration * int(env.num_envs)
    tracker = EpisodeTracker(int(env.num_envs), device)
    progress = ProgressPrinter(start_iteration, iterations, samples_per_iteration)
    done_iterations = start_iteration

    def checkpoint() -> Path:
        path = run.checkpoint(done_iterations)
        save_checkpoint(
            path,
            {**alg.save(), "iteration": done_iterations, "meta": meta, "torch_rng_state": torch.get_rng_state()},
        )
        atomic_write_text(run.history, json.dumps({"kind": kind, "history": history}, indent=1))
        plot_learning_curves(history, run.plots / "learning_curves.png", f"{kind} training ({run.root.name})")
        return path

    alg.train_mode()
    try:
        with _Interrupt():
            for iteration in range(start_iteration, iterations):
                t0 = time.monotonic()
                tracker.reset_iteration()
                with torch.inference_mode():
                    for _ in range(steps_per_iteration):
                        actions = alg.act(obs)
                        obs, rewards, dones, extras = env.step(actions.to(env.device))
                        obs, rewards, dones = obs.to(device), rewards.to(device), dones.to(device)
                        alg.process_env_step(obs, rewards, dones, extras)
                        tracker.add_step(rewards, dones, extras)
                    collect_s = time.monotonic() - t0
                    alg.compute_returns(obs)
                losses = alg.update()
                iteration_s = time.monotonic() - t0
                done_iterations = iteration + 1
                metrics = tracker.summary()
                metrics.update({f"loss/{k}": float(v) for k, v in losses.items()})
                metrics["samples_per_s"] = samples_per_iteration / iteration_s
                metrics["collect_share"] = collect_s / iteration_s
                metrics["action_std"] = float(alg.get_policy().output_std.detach().mean())
                history.append({"iteration": done_iterations, **metrics})
                for key, value in metrics.items():
                    writer.add_scalar(key, value, done_iterations)
                if done_iterations % log_every == 0 or done_iterations == iterations:
                    printer(progress.line(done_iterations, iteration_s, metrics))
                if done_iterations % save_interval == 0:
                    checkpoint()
    except KeyboardInterrupt:
        if done_iterations > start_iteration:
            path = checkpoint()
            printer(f"interrupted: saved {path}; continue with --resume")
        writer.close()
        raise
    path = checkpoint()
    writer.close()
    err = export_actor(alg.get_policy().to("cpu"), run.onnx)
    write_onnx_meta(meta, run.onnx)
    alg.get_policy().to(device)
    printer(f"done: {done_iterations} iterations; checkpoint {path}; ONNX {run.onnx} (parity {err:.1e})")
    return run
