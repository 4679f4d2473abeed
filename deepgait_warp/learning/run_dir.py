"""One training run, one folder.

    DIR/config.toml              the resolved config (environment + training)
    DIR/checkpoints/model_NNNNN.pt   rsl-rl state + what is needed to rebuild the policy
    DIR/tensorboard/             TensorBoard event files
    DIR/history.json             per-iteration metrics (for plots and resume)
    DIR/policy.onnx              the exported policy (at the end of training)
    DIR/plots/learning_curves.png
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

_CKPT = re.compile(r"model_(\d+)\.pt$")


@dataclass(frozen=True)
class RunDir:
    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.toml"

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    @property
    def tensorboard(self) -> Path:
        return self.root / "tensorboard"

    @property
    def history(self) -> Path:
        return self.root / "history.json"

    @property
    def onnx(self) -> Path:
        return self.root / "policy.onnx"

    @property
    def plots(self) -> Path:
        return self.root / "plots"

    def checkpoint(self, iteration: int) -> Path:
        return self.checkpoints / f"model_{iteration:05d}.pt"

    def latest_checkpoint(self) -> Path | None:
        found = sorted(
            (int(m.group(1)), p) for p in self.checkpoints.glob("model_*.pt") if (m := _CKPT.search(p.name))
        )
        return found[-1][1] if found else None
