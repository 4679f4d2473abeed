"""Support geometry shared by the action decoding and the static check (torch, batched).

``inside_support``: is a point inside the convex support polygon of the stance feet (shrunk by a
margin)? ``reach_box``: the box (heading frame of a yaw) where the base may be so that every
stance foot stays inside its leg-reach box of ``deepgait_warp.robot.reach`` (the LP's kinematic
rows): the intersection over stance feet of [foot + lower, foot + upper].
"""

from __future__ import annotations

import torch

from deepgait_warp.frames import rotate_xy_by_yaw
from deepgait_warp.robot.reach import DEFAULT_REACH

# Feet in counter-clockwise order seen from above: LF, LH, RH, RF (indices into LF RF LH RH).
_CCW = (0, 2, 3, 1)
_BOX = DEFAULT_REACH.com_box_rel_foot()


def inside_support(point_xy: torch.Tensor, feet_xy: torch.Tensor, mask: torch.Tensor, margin_m: float) -> torch.Tensor:
    """(N,) point (N,2) inside the CCW polygon of the masked feet (N,4,2) by ``margin_m``; needs >= 3 feet."""
    order = torch.tensor(_CCW, device=feet_xy.device)
    pts = feet_xy[:, order]
    m = mask[:, order]
    inside = torch.ones(point_xy.shape[0], dtype=torch.bool, device=feet_xy.device)
    for i in range(4):
        # Edge from active vertex i to the next active vertex (skipping one inactive at most).
        j1, j2 = (i + 1) % 4, (i + 2) % 4
        nxt = torch.where(m[:, j1:j1 + 1], pts[:, j1], pts[:, j2])
        a = pts[:, i]
        e = nxt - a
        length = e.norm(dim=-1).clamp_min(1e-9)
        cross = (e[:, 0] * (point_xy[:, 1] - a[:, 1]) - e[:, 1] * (point_xy[:, 0] - a[:, 0])) / length
        inside &= ~m[:, i] | (cross >= margin_m)
    return inside & (mask.sum(1) >= 3)


def reach_box(feet: torch.Tensor, mask: torch.Tensor, yaw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(lower, upper) (N,3) of the base position in the heading frame of ``yaw`` (xy rotated by
    −yaw, z unchanged) allowed by the reach boxes of the masked feet; lower > upper: none."""
    lo, hi = (b.to(feet) for b in _BOX)
    local = torch.cat([rotate_xy_by_yaw(feet[..., :2], -yaw), feet[..., 2:]], -1)      # (N,4,3)
    inf = torch.tensor(float("inf"), dtype=feet.dtype, device=feet.device)
    act = mask.unsqueeze(-1)
    lower = torch.where(act, local + lo, -inf).amax(1)
    upper = torch.where(act, local + hi, inf).amin(1)
    return lower, upper
