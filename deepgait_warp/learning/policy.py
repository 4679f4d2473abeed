"""A trained policy as a callable on observation TensorDicts, from .pt or .onnx."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import torch
from tensordict import TensorDict

from deepgait_warp.errors import UserInputError
from deepgait_warp.learning.checkpoint import actor_from_checkpoint


class Policy:
    """Deterministic actions (the Gaussian's mean) for a batch of observations."""

    def __init__(self, fn: Callable[[TensorDict], torch.Tensor], meta: dict | None, source: Path):
        self._fn = fn
        self.meta = meta
        self.source = source

    def __call__(self, obs: TensorDict) -> torch.Tensor:
        return self._fn(obs)


def _onnx_policy(path: Path) -> Policy:
    import onnxruntime as ort

    try:
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as exc:
        raise UserInputError(f"policy {str(path)!r} is not a readable ONNX model ({type(exc).__name__})") from exc
    meta_path = path.with_suffix(".json")
    import json

    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else None
    if meta is None:
        raise UserInputError(
            f"policy {str(path)!r}: the observation layout file {meta_path.name!r} is missing beside it"
        )
    groups_1d = [g for g in meta["train_cfg"]["obs_groups"]["actor"] if len(meta["obs_spec"][g]) == 1]
    groups_2d = [g for g in meta["train_cfg"]["obs_groups"]["actor"] if len(meta["obs_spec"][g]) == 3]

    def run(obs: TensorDict) -> torch.Tensor:
        feeds = {"obs": torch.cat([obs[g] for g in groups_1d], dim=-1).cpu().numpy().astype(np.float32)}
        for g in groups_2d:
            feeds[g] = obs[g].cpu().numpy().astype(np.float32)
        if not groups_2d:
            feeds = {"obs": feeds["obs"]}
        out = session.run(None, feeds)[0]
        return torch.from_numpy(out).to(obs.device)

    return Policy(run, meta, path)


def load_policy(path: str | Path, device: str = "cpu") -> Policy:
    """Load a checkpoint (.pt, from 'deepgait train') or an exported .onnx (+ .json beside it)."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"policy {str(path)!r} does not exist; expected a .pt checkpoint or .onnx file")
    if path.suffix == ".onnx":
        return _onnx_policy(path)
    if path.suffix != ".pt":
        raise UserInputError(f"policy {str(path)!r}: unknown file type {path.suffix!r}; expected .pt or .onnx")
    actor, meta = actor_from_checkpoint(path)
    actor.to(device)

    @torch.no_grad()
    def run(obs: TensorDict) -> torch.Tensor:
        return actor(obs.to(device))

    return Policy(run, meta, path)
