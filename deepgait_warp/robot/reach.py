"""Leg-reach limits of the ANYmal-B-like robot, for the feasibility LP and the planner.

Self-contained (no joint kinematics): two simple summaries of where a foot can be
relative to the base, derived from the published figures in ``robot/anymal_b.py``.

1. ``max_hip_to_foot_m``: the largest distance from the HAA joint origin (the "hip") to
   the foot contact point. With the leg straight (all joints 0) the foot frame sits at
   haa_to_hfe + hfe_to_kfe + kfe_to_adapter + adapter_to_foot from the HAA origin,
   |(0.1635, 0.130, -0.57125)| = 0.608 m, and the contact point is a further
   0.031 - 0.02325 = 0.00775 m below the foot frame (bottom of the foot sphere). A straight
   knee is singular and cannot push, so we keep ``reach_fraction`` (0.95) of that:
   about 0.585 m. The thigh (0.25 m) and shank (0.3365 m) lengths enter through the
   link offsets; a longer shank (the paper's l_shank variation) scales the figure.

2. ``com_box_rel_foot``: an axis-aligned box, in the heading (yaw) frame of the base,
   bounding where the CoM (= base origin + offset) may be relative to each stance foot.
   Centre: minus the nominal HFE position in the base frame (so the foot sits under the
   HFE joint) and the nominal base height 0.50 m above the foot. Half-extents x ±0.22 m,
   y ±0.12 m; z from 0.30 m (base-box clearance: the base box bottom is 0.04 m below the
   base origin, the knees need room) to 0.56 m. Against the thigh + shank length
   (0.25 + 0.3365 = 0.5865 m from the HFE) the box is coarse: its top corners,
   |(0.22, 0.12, 0.56)| = 0.61 m from the nominal HFE offset, exceed it slightly, while its
   centre column is well inside (0.50 m). Base attitude is ignored (heading frame only),
   so this is a convex stand-in for the reach, not a bound; ``max_hip_to_foot_m`` is
   checked separately at the given base poses.
   It is a box (not a tighter polytope) because a box in the heading frame of
   one phase intersects across feet into one box, i.e. 3 two-sided LP rows per instant.

Units: m. Frames: base x forward, y left, z up; the box is in the yaw-only frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from deepgait_warp.robot.anymal_b import ANYMAL_B, LEG_NAMES, mirror


def _add(*vs):
    return tuple(sum(c) for c in zip(*vs))


def hip_positions_base_m(figures=ANYMAL_B) -> torch.Tensor:
    """(4,3) HAA origins in the base frame, LF RF LH RH (float64)."""
    return torch.tensor([mirror(figures.base_to_haa_m, leg) for leg in LEG_NAMES], dtype=torch.float64)


def hfe_positions_base_m(figures=ANYMAL_B) -> torch.Tensor:
    """(4,3) HFE origins in the base frame: where a foot sits under at nominal stance."""
    lf = _add(figures.base_to_haa_m, figures.haa_to_hfe_m)
    return torch.tensor([mirror(lf, leg) for leg in LEG_NAMES], dtype=torch.float64)


def straight_leg_hip_to_foot_m(figures=ANYMAL_B) -> float:
    """HAA origin to foot contact point with all joints at zero (m)."""
    v = _add(figures.haa_to_hfe_m, figures.hfe_to_kfe_m, figures.kfe_to_adapter_m, figures.adapter_to_foot_m)
    v = (v[0], v[1], v[2] - (figures.foot_radius_m - figures.foot_sphere_above_foot_frame_m))
    return math.sqrt(sum(c * c for c in v))


@dataclass(frozen=True)
class ReachLimits:
    """Reach summaries (see module doc). All in m."""

    reach_fraction: float = 0.95
    box_half_x_m: float = 0.22
    box_half_y_m: float = 0.12
    box_z_min_m: float = 0.30
    box_z_max_m: float = 0.56

    @property
    def max_hip_to_foot_m(self) -> float:
        return self.reach_fraction * straight_leg_hip_to_foot_m()

    def com_box_rel_foot(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(lower, upper), each (4,3): bounds of (CoM − foot) in the heading frame, per foot."""
        hfe = hfe_positions_base_m()
        centre = -hfe
        centre[:, 2] = 0.0
        half = torch.tensor([self.box_half_x_m, self.box_half_y_m, 0.0], dtype=torch.float64)
        lower = centre - half
        upper = centre + half
        lower[:, 2] = self.box_z_min_m
        upper[:, 2] = self.box_z_max_m
        return lower, upper


DEFAULT_REACH = ReachLimits()


def feet_within_reach(base_rotation: torch.Tensor, base_position: torch.Tensor, feet: torch.Tensor,
                      contacts: torch.Tensor, limits: ReachLimits = DEFAULT_REACH) -> torch.Tensor:
    """(N,) bool: every stance foot within ``max_hip_to_foot_m`` of its hip at this base pose."""
    hips = base_position[:, None, :] + torch.einsum("nij,fj->nfi", base_rotation, hip_positions_base_m().to(feet))
    dist = (feet - hips).norm(dim=-1)
    return ((dist <= limits.max_hip_to_foot_m) | ~contacts).all(-1)
