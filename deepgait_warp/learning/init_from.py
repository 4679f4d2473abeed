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
from deepgait_warp.learning.run_dir import RunDir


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
