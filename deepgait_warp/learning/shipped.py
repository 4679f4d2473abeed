"""The policies shipped in the package (``deepgait_warp/policies/KIND_TERRAIN.pt`` with its
``.onnx`` and ``.json``), found by kind and terrain, and how a training checkpoint becomes one."""

from __future__ import annotations

from pathlib import Path

import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.io_utils import atomic_path

POLICY_DIR = Path(__file__).resolve().parent.parent / "policies"


def shipped_policy_path(kind: str, terrain: str) -> Path:
    """Where the shipped ``kind`` ("planner", "controller") policy for ``terrain`` lives (it may not exist)."""
    return POLICY_DIR / f"{kind}_{terrain}.pt"


def shipped_terrains(kind: str) -> list[str]:
    return sorted(p.stem.removeprefix(f"{kind}_") for p in POLICY_DIR.glob(f"{kind}_*.pt"))


def resolve_policy(policy: str | None, kind: str, terrain: str, option: str = "--policy") -> Path:
    """The ``option`` file if given (it must exist), else the shipped ``kind`` policy for ``terrain``;
    a one-line ``UserInputError`` when neither exists."""
    if policy:
        path = Path(policy)
        if not path.is_file():
            raise UserInputError(f"{option}: {policy!r} does not exist; expected a .pt checkpoint or .onnx file")
        return path
    path = shipped_policy_path(kind, terrain)
    if not path.is_file():
        raise UserInputError(f"{option}: no shipped {kind} policy for terrain {terrain!r}; pass {option} FILE "
                             f"(shipped: {', '.join(shipped_terrains(kind)) or 'none'})")
    return path


def trim_checkpoint(checkpoint: str | Path, out_path: str | Path) -> Path:
    """Write a small shippable copy of a training checkpoint: actor weights + meta only."""
    from deepgait_warp.learning.checkpoint import load_checkpoint

    state = load_checkpoint(checkpoint)
    meta = dict(state["meta"])
    meta["history"] = meta.get("history", [])[-1:]
    small = {"actor_state_dict": state["actor_state_dict"], "meta": meta, "iteration": state.get("iteration")}
    with atomic_path(out_path) as tmp:
        torch.save(small, tmp)
    return Path(out_path)
