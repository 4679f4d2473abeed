"""The planner's transition: one batched feasibility call per step for all environments.

``lp`` calls ``deepgait_warp.feasibility.check_transitions`` (the CROC-style LP, paper Sec.
III.A); ``static`` calls the quasi-static stand-in of ``planner/static_check.py``. Both return a
status per environment (``deepgait_warp.transition_status``).
"""

from __future__ import annotations

import time

import torch

from deepgait_warp.planner import static_check
from deepgait_warp.planner.state import PhaseBatch



class TransitionCheck:
    """Callable (prev, nxt) -> status (N,) int64; accumulates its own wall time in ``seconds``."""

    def __init__(self, mode: str = "lp", friction: float = 0.7, lp_config=None):
        self.mode = mode
        self.friction = friction
        self.lp_config = lp_config
        self.seconds = 0.0
        self.calls = 0
        if mode == "lp":
            from deepgait_warp.feasibility import check_transitions  # noqa: F401 - fail early if missing

            self._check = check_transitions
        elif mode != "static":
            raise ValueError(f"unknown transition mode {mode!r}")

    def __call__(self, prev: PhaseBatch, nxt: PhaseBatch) -> torch.Tensor:
        t0 = time.perf_counter()
        if self.mode == "static":
            status = static_check.static_check(prev, nxt)
        else:
            result = self._check(prev.to_support_phase(), nxt.to_support_phase(), mu=self.friction, config=self.lp_config)
            status = torch.as_tensor(result.status, device=prev.position.device).to(torch.int64)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return status
