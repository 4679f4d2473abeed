"""ONNX export of a trained actor, checked against torch with onnxruntime."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import torch

from deepgait_warp.io_utils import atomic_path, atomic_write_text
from deepgait_warp.learning.checkpoint import actor_from_checkpoint


def _export_module(actor: torch.nn.Module, path: Path) -> torch.nn.Module:
    onnx_model = actor.as_onnx()
    onnx_model.to("cpu").eval()
    inputs = onnx_model.get_dummy_inputs()
    names = list(onnx_model.input_names)
    dynamic_axes = {name: {0: "batch"} for name in names + list(onnx_model.output_names)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation chatter
        torch.onnx.export(
            onnx_model,
            inputs,
            str(path),
            export_params=True,
            opset_version=18,
            input_names=names,
            output_names=list(onnx_model.output_names),
            dynamic_axes=dynamic_axes,
            dynamo=False,
        )
    return onnx_model


def onnx_parity(onnx_path: str | Path, onnx_model: torch.nn.Module, batch: int = 64, seed: int = 0) -> float:
    """Max abs difference between onnxruntime and torch on random observations: the 1-D
    observation drawn from the policy's own normaliser statistics (mean + std * N(0, 1)) where it
    has one, everything else N(0, 1). Raw N(0, 1) observations lie tens of standard deviations
    outside some normalised inputs, where a policy's means reach tens and float32 rounding alone
    differs by more than 1e-5."""
    import onnxruntime as ort

    gen = torch.Generator().manual_seed(seed)
    dummy = onnx_model.get_dummy_inputs()
    inputs = [torch.randn(batch, *d.shape[1:], generator=gen) for d in dummy]
    normalizer = getattr(onnx_model, "obs_normalizer", None)
    names = list(onnx_model.input_names)
    if normalizer is not None and hasattr(normalizer, "_mean") and "obs" in names:
        k = names.index("obs")
        inputs[k] = normalizer._mean + normalizer._std * inputs[k]
    with torch.no_grad():
        expected = onnx_model(*inputs).numpy()
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    feeds = {name: x.numpy() for name, x in zip(names, inputs)}
    got = session.run(None, feeds)[0]
    return float(np.max(np.abs(got - expected)))


def export_actor(actor: torch.nn.Module, out_path: str | Path, tolerance: float = 1e-5) -> float:
    """Export ``actor`` to ``out_path`` (atomically); returns the parity error.

    Raises RuntimeError when onnxruntime disagrees with torch by more than ``tolerance``:
    a silently wrong export is worse than none.
    """
    out_path = Path(out_path)
    with atomic_path(out_path) as tmp:
        onnx_model = _export_module(actor, tmp)
        err = onnx_parity(tmp, onnx_model)
        if err > tolerance:
            raise RuntimeError(f"ONNX export disagrees with torch: max abs diff {err:.2e} > {tolerance:.0e}")
    return err


def write_onnx_meta(meta: dict, out_path: str | Path) -> Path:
    """The observation layout beside the ONNX file (FILE.json): what a robot needs to feed it."""
    keep = {k: meta[k] for k in ("kind", "obs_spec", "num_actions", "train_cfg", "env_config") if k in meta}
    keep["inputs"] = {
        "obs": "the 1-D actor groups concatenated in this order: "
        + ", ".join(g for g in meta["train_cfg"]["obs_groups"]["actor"] if len(meta["obs_spec"][g]) == 1),
    }
    path = Path(out_path).with_suffix(".json")
    atomic_write_text(path, json.dumps(keep, indent=1, default=str))
    return path


def export_onnx(checkpoint: str | Path, out_path: str | Path) -> float:
    """Export a project checkpoint's actor to ONNX (+ its layout as FILE.json); returns the parity error."""
    actor, meta = actor_from_checkpoint(checkpoint)
    err = export_actor(actor, out_path)
    write_onnx_meta(meta, out_path)
    return err
