"""A quasi-static stand-in for the transition LP (pure torch, batched): ``feasibility = "static"``.

Not the paper's criterion: it exists so that the planner can be developed, tested and
pre-trained without the LP, and as a cheap baseline in ``deepgait bench planner``. A transition
Φ_t -> Φ_{t+1} passes when

1. reach (the same limits as the LP, from ``deepgait_warp.robot.reach``): in each phase, the
   base minus every stance foot lies in that foot's box in the base frame, and every stance
   foot is within the hip-to-foot reach;
2. balance: each base position (the CoM stand-in) projects inside the support polygon of its
   own phase, shrunk by 2 cm, and the feet common to both stances (which carry the robot at
   the switch) are at least 3 (fewer: infeasible);
3. speed: the base moves at most 0.8 m/s on average over t_S(t) + t_E(t+1), and |v| <= 1 m/s.
"""

from __future__ import annotations

import torch

from deepgait_warp.frames import world_to_base
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.planner.support import inside_support
from deepgait_warp.robot.reach import DEFAULT_REACH, feet_within_reach

from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE

MARGIN_M = 0.02
MAX_MEAN_SPEED_M_S = 0.8
MAX_SPEED_M_S = 1.0


def _reach_ok(phase: PhaseBatch, feet_mask: torch.Tensor) -> torch.Tensor:
    lo, hi = DEFAULT_REACH.com_box_rel_foot()
    rel = phase.position.unsqueeze(1) - phase.feet                     # base - foot, world
    local = world_to_base(phase.rotation(), rel)  # in the base frame, as the LP's box
    inside = ((local >= lo.to(local)) & (local <= hi.to(local))).all(-1)
    ok = (inside | ~feet_mask).all(dim=1)
    return ok & feet_within_reach(phase.rotation(), phase.position, phase.feet, feet_mask)


def _inside_support(point_xy: torch.Tensor, feet_xy: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return inside_support(point_xy, feet_xy, mask, MARGIN_M)


def static_check(prev: PhaseBatch, nxt: PhaseBatch) -> torch.Tensor:
    """(N,) status: FEASIBLE or INFEASIBLE (this stand-in never fails as a solver)."""
    common = prev.contacts & nxt.contacts
    ok = _reach_ok(nxt, nxt.contacts) & _reach_ok(prev, prev.contacts)
    ok &= _inside_support(prev.position[:, :2], prev.feet[..., :2], prev.contacts)
    ok &= _inside_support(nxt.position[:, :2], nxt.feet[..., :2], nxt.contacts)
    ok &= common.sum(1) >= 3
    duration = (prev.t_switch + nxt.t_elapsed).clamp_min(1e-3)
    ok &= (nxt.position - prev.position).norm(dim=1) / duration <= MAX_MEAN_SPEED_M_S
    ok &= nxt.velocity.norm(dim=1) <= MAX_SPEED_M_S
    return torch.where(ok, FEASIBLE, INFEASIBLE).to(torch.int64)
