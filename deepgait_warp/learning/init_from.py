"""Start a new training run from another run's checkpoint (``--init-from``).

The new run folder gets a copy of the checkpoint (weights, optimiser state, iteration count)
whose recorded env config is the *new* run's, so that ``train_policy(..., resume=True)``
continues from it under the new settings (a resume proper refuses changed settings). A shipped
policy (trimmed: actor weights only, ``learning/shipped.py: trim_checkpoint``) seeds the actor;
the critic and the optimiser then start afresh (``train_policy`` loads what the copy has).
"""

from __future__ import annotations

from pathlib import Path

import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.learning.checkpoint import load_checkpoint, save_checkpoint
from deepgait_warp.learning.run_config import env_table_of
from deepgait_warp.learning.run_dir import RunDir


def refuse_other_decoding(checkpoint: str, meta: dict, resolved: dict) -> None:
    """A planner's action numbers are scaled by its decoding's ranges (``[planner.action]``, e.g.
    ``foot_step_x_range_m``): a run with other ranges would start from a policy whose steps it
    misreads. (The decoding rules, e.g. ``attitude_reference``, may change between runs.)"""
    trained = env_table_of(meta, "planner").get("action") or {}
    new = env_table_of({"env_config": resolved}, "planner").get("action") or {}
    scales = [key for key in sorted(trained.keys() & new.keys()) if "_range_" in key or key.endswith("_max_rad")]
    differing = [key for key in scales if _plain(trained[key]) != _plain(new[key])]
    if differing:
        key = differing[0]
        raise UserInputError(
            f"--init-from: {checkpoint!r} decodes actions with {key} = {_plain(trained[key])}, this run with "
            f"{_plain(new[key])} ({len(differing)} field(s) differ: {', '.join(differing)}); set them in "
            "[planner.action] of --config to the checkpoint's")


def _plain(value):
    return [_plain(v) for v in value] if isinstance(value, (list, tuple)) else value


def seed_run_from_checkpoint(checkpoint: str, run_dir: str, resolved: dict, iterations: int, kind: str) -> Path:
    """Put ``checkpoint`` (a ``kind`` training checkpoint) into the fresh ``run_dir``; returns its path."""
    run = RunDir(Path(run_dir))
    if run.latest_checkpoint() is not None:
        raise UserInputError(f"--run-dir {run_dir!r} already holds checkpoints; --init-from needs a new folder")
    state = load_checkpoint(checkpoint)
    if state["meta"].get("kind") != kind:
        raise UserInputError(f"--init-from: {checkpoint!r} is not a {kind} checkpoint")
    if state.get("iteration") is None:
        raise UserInputError(f"--init-from: {checkpoint!r} records no iteration count; expected a training "
                             "checkpoint or a shipped policy (deepgait_warp/policies/*.pt)")
    if kind == "planner":
        refuse_other_decoding(checkpoint, state["meta"], resolved)
    done = int(state["iteration"])
    if done >= iterations:
        raise UserInputError(f"--iterations: {iterations} is not above the {done} iterations of --init-from")
    state["meta"] = dict(state["meta"], env_config=resolved, init_from=str(checkpoint))
    state.setdefault("torch_rng_state", torch.get_rng_state())
    path = run.checkpoint(done)
    save_checkpoint(path, state)
    return path


def resume_or_init_from(args, run_dir: str, resolved: dict, kind: str, iterations: int) -> bool:
    """Whether ``train_policy`` resumes: ``--resume``, or a run just seeded by ``--init-from``."""
    if args.init_from is None:
        return bool(args.resume)
    if args.resume:
        raise UserInputError("--init-from: cannot be combined with --resume; resume the new run without it")
    seed_run_from_checkpoint(args.init_from, run_dir, resolved, iterations, kind=kind)
    return True
