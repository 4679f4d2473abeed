"""Support geometry shared by the action decoding, the start sampler and the static check (torch, batched).

``inside_support``: is a point inside the convex support polygon of the stance feet (shrunk by a
margin)? ``reach_box``: the box (in a base frame) where the base may be so that every stance foot
stays inside its leg-reach box of ``deepgait_warp.robot.reach`` (the LP's kinematic rows): the
intersection over stance feet of [foot + lower, foot + upper]. ``ground_tilt``: the roll and pitch of
the ground's mean slope under the feet, the base attitude that keeps the legs' boxes level with
the ground (on stairs the front and hind feet stand risers apart). ``support_margin_m``: how deep
a point lies inside the support polygon.
"""

from __future__ import annotations

import torch

from deepgait_warp.frames import rotate_xy_by_yaw, world_to_base
from deepgait_warp.robot.reach import DEFAULT_REACH

# Feet in counter-clockwise order seen from above: LF, LH, RH, RF (indices into LF RF LH RH).
_CCW = (0, 2, 3, 1)
# In that order, the vertex after each one and the one after that.
_NEXT1 = (1, 2, 3, 0)
_NEXT2 = (2, 3, 0, 1)
_BOX = DEFAULT_REACH.com_box_rel_foot()
# The steepest ground tilt the base follows (Temple-Ascent's flights: atan(0.12 / 0.30) = 0.38 rad).
MAX_TILT_RAD = 0.45


def inside_support(point_xy: torch.Tensor, feet_xy: torch.Tensor, mask: torch.Tensor, margin_m: float) -> torch.Tensor:
    """(N,) point (N,2) inside the CCW polygon of the masked feet (N,4,2) by ``margin_m``; needs >= 3 feet."""
    return support_margin_m(point_xy, feet_xy, mask) >= margin_m


def support_margin_m(point_xy: torch.Tensor, feet_xy: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(N,) signed distance (m) of the point (N,2) inside the CCW polygon of the masked feet
    (N,4,2): the smallest over its edges, negative outside; −inf below 3 feet."""
    order = torch.tensor(_CCW, device=feet_xy.device)
    pts = feet_xy[:, order]
    m = mask[:, order]
    # Edge from each active vertex to the next active one (skipping one inactive at most), all four at once.
    nxt = torch.where(m[:, _NEXT1, None], pts[:, _NEXT1], pts[:, _NEXT2])
    e = nxt - pts
    length = e.norm(dim=-1).clamp_min(1e-9)
    rel = point_xy[:, None, :] - pts
    cross = (e[..., 0] * rel[..., 1] - e[..., 1] * rel[..., 0]) / length
    inf = torch.tensor(float("inf"), dtype=point_xy.dtype, device=feet_xy.device)
    margin = torch.where(m, cross, inf).amin(1)
    return torch.where(mask.sum(1) >= 3, margin, -inf)


def reach_box(feet: torch.Tensor, mask: torch.Tensor, rotation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(lower, upper) (N,3) of the base position in the base frame of ``rotation`` (N,3,3, world
    from base), i.e. of Rᵀ·p, allowed by the reach boxes of the masked feet; lower > upper: none."""
    lo, hi = (b.to(feet) for b in _BOX)
    local = world_to_base(rotation.to(feet), feet)  # (N,4,3)
    inf = torch.tensor(float("inf"), dtype=feet.dtype, device=feet.device)
    act = mask.unsqueeze(-1)
    lower = torch.where(act, local + lo, -inf).amax(1)
    upper = torch.where(act, local + hi, inf).amin(1)
    return lower, upper


def base_point_at(xy: torch.Tensor, base_z: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """(N,) world z of the point above world ``xy`` (N,2) whose base-frame z coordinate
    (row 3 of Rᵀ·p) is ``base_z`` (N,): how a reach-box height maps to a base height when the
    base is tilted."""
    r = rotation.to(xy)
    return (base_z - r[:, 0, 2] * xy[:, 0] - r[:, 1, 2] * xy[:, 1]) / r[:, 2, 2]


# The ground patch whose mean slope the base follows: a grid in the heading frame around the
# stance feet's centroid, as long and wide as the default stance (m).
_TILT_GRID_X_M = torch.linspace(-0.45, 0.45, 7)
_TILT_GRID_Y_M = torch.linspace(-0.25, 0.25, 5)


def ground_tilt(feet: torch.Tensor, yaw: torch.Tensor, height_at, max_rad: float = MAX_TILT_RAD) -> tuple[torch.Tensor, torch.Tensor]:
    """(roll, pitch) (N,) rad of the least-squares plane through the ground under the robot, for
    R = Rz(yaw) Ry(pitch) Rx(roll): front higher gives a nose-up (negative) pitch, left higher a
    positive roll. The ground is sampled with ``height_at`` (world xy (M,2) -> z (M,)) on a grid
    around the centroid of the feet (N,4,3), in the heading frame of ``yaw``, and clamped to the
    feet's own height range, so a pit or gap beside the feet does not tilt the base. The ground,
    not the four feet: feet staggered on stair treads would fit a plane with a spurious roll.
    Clipped to ±``max_rad``."""
    n = feet.shape[0]
    gx, gy = (g.to(feet) for g in (_TILT_GRID_X_M, _TILT_GRID_Y_M))
    local = torch.stack(torch.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)  # (K,2)
    k = local.shape[0]
    centre = feet[..., :2].mean(1)
    xy = centre[:, None] + rotate_xy_by_yaw(local[None].expand(n, k, 2), yaw[:, None].expand(n, k))
    z = height_at(xy.reshape(-1, 2)).view(n, k).to(feet)
    z = torch.minimum(torch.maximum(z, feet[..., 2].amin(1, keepdim=True)), feet[..., 2].amax(1, keepdim=True))
    dz = z - z.mean(1, keepdim=True)
    # the grid is centred and symmetric, so the plane's two slopes decouple
    slope_x = (dz * local[None, :, 0]).sum(1) / (local[:, 0] ** 2).sum()
    slope_y = (dz * local[None, :, 1]).sum(1) / (local[:, 1] ** 2).sum()
    pitch = -torch.atan(slope_x)
    roll = torch.atan(slope_y * torch.cos(pitch))
    return roll.clamp(-max_rad, max_rad), pitch.clamp(-max_rad, max_rad)
