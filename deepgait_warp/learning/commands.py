"""``deepgait export``: a training checkpoint to ONNX (with a parity check)."""

from __future__ import annotations

from pathlib import Path

from deepgait_warp.errors import UserInputError


def _export(args) -> int:
    from deepgait_warp.learning.export import export_onnx

    out = Path(args.out)
    if out.suffix != ".onnx":
        raise UserInputError(f"--out: {str(out)!r} must end in .onnx")
    err = export_onnx(args.checkpoint, out)
    print(f"wrote {out} and {out.with_suffix('.json')} (onnxruntime vs torch max abs diff {err:.2e})")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("export", help="export a trained policy checkpoint to ONNX")
    p.add_argument("--checkpoint", required=True, help="a .pt checkpoint written by 'deepgait train'")
    p.add_argument("--out", required=True, help="the .onnx file to write (its layout goes to FILE.json)")
    p.set_defaults(func=_export)
