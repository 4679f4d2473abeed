"""Planner commands: ``train planner``, ``eval planner``, ``plot plan``, ``bench planner``."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError

TERRAINS = ("flat_world", "random_stairs", "temple_ascent")


def _terrain(text: str) -> str:
    if text not in TERRAINS:
        raise argparse.ArgumentTypeError(f"--terrain: unknown terrain {text!r}; expected one of {', '.join(TERRAINS)}")
    return text


def _add_common(p, policy: bool = True) -> None:
    p.add_argument("--terrain", type=_terrain, required=True, help=f"one of {', '.join(TERRAINS)}")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="seed of starts and goals (default 0)")
    if policy:
        p.add_argument("--policy", default=None,
                       help="a planner .pt checkpoint or .onnx file (default: the shipped planner_<terrain>.pt)")


def register_train(subparsers) -> None:
    p = subparsers.add_parser("planner", help="train the gait planner with PPO (no physics: the transition LP)")
    _add_common(p, policy=False)
    p.add_argument("--num-envs", type=int_at_least(1), default=256)
    p.add_argument("--iterations", type=int_at_least(1), required=True,
                   help="total PPO iterations of the run (a resumed run continues to this total)")
    p.add_argument("--run-dir", required=True, help="folder for checkpoints, TensorBoard, config.toml, policy.onnx")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its last checkpoint")
    p.add_argument("--feasibility", choices=("lp", "static"), default="lp",
                   help="transition check: the LP (default) or the quasi-static stand-in")
    p.add_argument("--steps-per-env", type=int_at_least(1), default=16,
                   help="phases per environment per PPO iteration (default 16)")
    p.add_argument("--init-from", default=None, metavar="CHECKPOINT",
                   help="start a new run from another planner run's checkpoint (e.g. a pre-training with "
                        "--feasibility static); its iterations count towards --iterations")
    p.set_defaults(func=cmd_train)


def register_eval(subparsers) -> None:
    p = subparsers.add_parser("planner", help="ESR, phases to goal, infeasible endings of a planner policy")
    _add_common(p)
    p.add_argument("--episodes", type=int_at_least(1), default=100)
    p.add_argument("--feasibility", choices=("lp", "static"), default="lp",
                   help="transition check to evaluate under (default: the LP)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_eval)


def register_plot(subparsers) -> None:
    p = subparsers.add_parser("plan", help="one planner episode drawn top-down on the terrain (PNG)")
    _add_common(p)
    p.add_argument("--out", required=True, help="the .png file to write")
    p.add_argument("--feasibility", choices=("lp", "static"), default="lp", help="transition check (default: the LP)")
    p.set_defaults(func=cmd_plot)


def register_bench(subparsers) -> None:
    p = subparsers.add_parser("planner", help="planner env steps/s; shares of LP, heightmaps, policy")
    p.add_argument("--terrain", type=_terrain, default="flat_world")
    p.add_argument("--num-envs", type=int_at_least(1), default=256)
    p.add_argument("--steps", type=int_at_least(1), default=20)
    p.add_argument("--policy", default=None, help="policy in the loop (default: shipped, else an untrained one)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)


# --- implementations ----------------------------------------------------------------------
def cmd_train(args) -> int:
    from deepgait_warp.config import to_dict
    from deepgait_warp.learning import train_policy
    from deepgait_warp.planner.config import default_config
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.policy import planner_train_cfg

    cfg = default_config(args.terrain, num_envs=args.num_envs, seed=args.seed, feasibility=args.feasibility)
    resolved = to_dict(cfg)
    resume = args.resume
    if args.init_from is not None:
        if resume:
            raise UserInputError("--init-from: cannot be combined with --resume; resume the new run without it")
        seed_run_from_checkpoint(args.init_from, args.run_dir, resolved, args.iterations)
        resume = True
    env = PlannerEnv(cfg)
    train_cfg = planner_train_cfg(num_steps_per_env=args.steps_per_env)
    train_policy(env, train_cfg, args.run_dir, args.iterations, resume=resume, seed=args.seed,
                 kind="planner", resolved_config=resolved)
    return 0


def seed_run_from_checkpoint(checkpoint: str, run_dir: str, resolved: dict, iterations: int) -> Path:
    """Put a copy of ``checkpoint`` (weights, optimiser, iteration) into a fresh ``run_dir`` with
    the new run's env config, so that ``train_policy(..., resume=True)`` continues from it."""
    from deepgait_warp.learning import RunDir, load_checkpoint
    from deepgait_warp.learning.checkpoint import save_checkpoint

    run = RunDir(Path(run_dir))
    if run.latest_checkpoint() is not None:
        raise UserInputError(f"--run-dir {run_dir!r} already holds checkpoints; --init-from needs a new folder")
    state = load_checkpoint(checkpoint)
    if state["meta"].get("kind") != "planner":
        raise UserInputError(f"--init-from: {checkpoint!r} is not a planner checkpoint")
    if "optimizer_state_dict" not in state:
        raise UserInputError(f"--init-from: {checkpoint!r} is a trimmed policy; expected a training checkpoint")
    done = int(state["iteration"])
    if done >= iterations:
        raise UserInputError(f"--iterations: {iterations} is not above the {done} iterations of --init-from")
    state["meta"] = dict(state["meta"], env_config=resolved, init_from=str(checkpoint))
    state.setdefault("torch_rng_state", __import__("torch").get_rng_state())
    path = run.checkpoint(done)
    save_checkpoint(path, state)
    return path


def _policy_and_config(args, num_envs: int):
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.policy import load_planner_policy, resolve_policy

    path = resolve_policy(args.policy, args.terrain)
    policy = load_planner_policy(path)
    cfg = env_config_for(policy.meta, args.terrain, num_envs, args.seed, feasibility=args.feasibility)
    return path, policy, cfg


def _quiet_stdout(enabled: bool):
    """With --json, library chatter (Warp's module-load lines) goes to stderr, not into the JSON."""
    if not enabled:
        return contextlib.nullcontext()
    try:
        import warp as wp

        wp.config.quiet = True
    except ImportError:
        pass
    return contextlib.redirect_stdout(sys.stderr)


def cmd_eval(args) -> int:
    from deepgait_warp.planner.evaluate import evaluate_policy, format_report

    with _quiet_stdout(args.json):
        path, policy, cfg = _policy_and_config(args, args.episodes)
        result = evaluate_policy(policy, cfg)
    result["policy"] = str(path)
    print(json.dumps(result, indent=2) if args.json else format_report(result, path))
    return 0


def cmd_plot(args) -> int:
    from deepgait_warp.planner.plot import draw_plan, rollout_episode

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise UserInputError(f"--out: {str(out)!r} must end in .png")
    path, policy, cfg = _policy_and_config(args, 1)
    run = rollout_episode(policy, cfg)
    title = (f"{args.terrain} (seed {args.seed}), {path.name}: {len(run['phases']) - 1} phases, {run['outcome']}")
    draw_plan(run, out, title)
    print(f"wrote {out} ({len(run['phases']) - 1} phases, {run['outcome']})")
    return 0


def cmd_bench(args) -> int:
    from deepgait_warp.planner.bench import format_bench, run_bench
    from deepgait_warp.planner.policy import shipped_policy_path

    policy = args.policy
    if policy is not None and not Path(policy).is_file():
        raise UserInputError(f"--policy: {policy!r} does not exist; expected a .pt checkpoint or .onnx file")
    if policy is None and shipped_policy_path(args.terrain).is_file():
        policy = str(shipped_policy_path(args.terrain))
    with _quiet_stdout(args.json):
        result = run_bench(args.terrain, args.num_envs, args.steps, policy)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return 0
