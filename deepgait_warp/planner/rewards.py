"""Reward terms of the planner MDP (table with formulas and weights in docs/planner.md).

All terms are (N,) tensors; ``compute_rewards`` returns their weighted sum and the weighted
terms by name (logged per iteration as ``/reward/<name>``).
"""

from __future__ import annotations

import torch

from deepgait_warp.planner.config import RewardConfig
from deepgait_warp.planner.footholds import edge_spread
from deepgait_warp.frames import wrap_angle
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, SOLVER_FAILED


def foothold_terms(feet: torch.Tensor, landing: torch.Tensor, height_at, ref_ground_z: torch.Tensor,
                   cfg: RewardConfig, gap_depth_m: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Per env: summed edge spread (m) under landing feet and the count of landing feet over gaps.

    Edge spread of a foot = max over 8 ring points at ``ring_radius_m`` of |h(ring) - h(centre)|
    minus ``edge_tolerance_m`` (>= 0): large at step edges, on slopes and at gap rims.
    A foot is over a gap when its ground lies ``gap_depth_m`` below ``ref_ground_z`` (N,).
    """
    spread = edge_spread(feet[..., :2], feet[..., 2], height_at, cfg.ring_radius_m)
    spread = (spread - cfg.edge_tolerance_m).clamp_min(0.0)
    edge = (spread * landing).sum(1)
    gap = ((feet[:, :, 2] < ref_ground_z.unsqueeze(1) - gap_depth_m) & landing).sum(1).float()
    return edge, gap


def compute_rewards(prev: PhaseBatch, nxt: PhaseBatch, goal: torch.Tensor, status: torch.Tensor,
                    reached: torch.Tensor, edge: torch.Tensor, gap: torch.Tensor,
                    cfg: RewardConfig) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """``nxt`` is the proposal; progress and heading count only where it was accepted (FEASIBLE).

    Progress is measured on the support (the mean xy of the four feet), not on the base: moving
    the base over fixed feet earns nothing, only steps towards the goal do (a base shift toward
    the goal is bounded by the legs' reach and would otherwise be a local optimum)."""
    accepted = status == FEASIBLE
    d_prev = (goal[:, :2] - prev.feet[..., :2].mean(1)).norm(dim=1)
    d_next = (goal[:, :2] - nxt.feet[..., :2].mean(1)).norm(dim=1)
    heading = torch.atan2(goal[:, 1] - nxt.position[:, 1], goal[:, 0] - nxt.position[:, 0])
    yaw_err = wrap_angle(nxt.yaw - heading).abs()
    af = accepted.float()
    terms = {
        "progress": cfg.progress * (d_prev - d_next) * af,
        "success": cfg.success * reached.float(),
        "infeasible": -cfg.infeasible * (status == INFEASIBLE).float(),
        "solver_failed": -cfg.solver_failed * (status == SOLVER_FAILED).float(),
        "foothold_edge": -cfg.foothold_edge * edge * af,
        "foothold_gap": -cfg.foothold_gap * gap * af,
        "heading": -cfg.heading * yaw_err * af,
        "time": -cfg.time * (prev.t_switch + nxt.t_elapsed) * af,
        "alive": torch.full_like(d_prev, cfg.alive),
    }
    total = torch.stack(list(terms.values())).sum(0)
    return total, terms
