"""Checkpoints that carry what is needed to rebuild and export the policy.

A checkpoint is rsl-rl's ``alg.save()`` dict plus::

    "iteration": completed training iterations
    "meta": {
        "kind": "planner" | "controller",
        "train_cfg": the rsl-rl config (obs_groups resolved),
        "obs_spec": {group: [shape without batch]},
        "num_actions": int,
        "env_config": the environment's resolved config (plain data),
        "history": per-iteration metrics so far,
    }

so ``build_actor(meta)`` can rebuild the actor without an environment.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict

from deepgait_warp.errors import UserInputError
from deepgait_warp.io_utils import atomic_path


def obs_spec_of(obs: TensorDict) -> dict[str, list[int]]:
    """Shapes of each observation group without the batch dimension."""
    return {key: list(obs[key].shape[1:]) for key in obs.keys()}


def dummy_obs(obs_spec: dict[str, list[int]], batch: int = 1) -> TensorDict:
    return TensorDict({k: torch.zeros(batch, *shape) for k, shape in obs_spec.items()}, batch_size=[batch])


def build_actor(meta: dict) -> torch.nn.Module:
    """The actor model described by a checkpoint's meta (untrained weights)."""
    from rsl_rl.utils import resolve_class

    cfg = meta["train_cfg"]
    actor_class, actor_cfg = resolve_class(cfg["actor"])
    obs = dummy_obs(meta["obs_spec"])
    return actor_class(obs, cfg["obs_groups"], "actor", meta["num_actions"], **actor_cfg)


def save_checkpoint(path: Path, state: dict) -> None:
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def load_checkpoint(path: str | Path) -> dict:
    """Load a project checkpoint, with a clear message for anything else."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"checkpoint {str(path)!r} does not exist; expected a .pt file written by 'deepgait train'")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises many kinds for a non-checkpoint file
        raise UserInputError(f"checkpoint {str(path)!r} could not be read as a torch checkpoint ({type(exc).__name__})") from exc
    if not isinstance(state, dict) or "meta" not in state or "actor_state_dict" not in state:
        raise UserInputError(f"checkpoint {str(path)!r} is not a deepgait-warp checkpoint (no 'meta'/'actor_state_dict')")
    return state


def actor_from_checkpoint(path: str | Path) -> tuple[torch.nn.Module, dict]:
    """The trained actor (eval mode, CPU) and the checkpoint's meta."""
    state = load_checkpoint(path)
    actor = build_actor(state["meta"])
    actor.load_state_dict(state["actor_state_dict"])
    actor.eval()
    return actor, state["meta"]
