"""The leg-reach model of the ANYmal-B-like robot, shared by the feasibility LP and the planner.

Where can a foot be relative to the base? Sample the leg's forward kinematics over the joint
ranges a walking leg uses (``WorkspaceSampling``: HAA ±0.6 rad, HFE the default ±1.2 rad, the
knee bent between 0.3 rad, away from the straight-leg singularity, and 2.2 rad): the contact
points (bottom of the foot sphere) lie in a ball and reach its surface, to within a few
millimetres, everywhere but close under the body, where the HAA range ends:

* centre ``workspace_centres_base_m()``: x of the HFE joint, y of the HAA axis, z of the base
  origin (the HFE swings the leg in its sagittal plane, the HAA rotates that plane about an
  axis through the HAA origin; the leg's 0.13 m lateral chain offset only moves the foot on the
  ball's surface);
* radius ``radius_m``: the largest sampled distance from that centre, 0.583 m
  (``fit_leg_workspace`` recomputes it; a test keeps the two equal).

The default stance's feet (±0.451, ±0.246) m stand 0.11 m ahead / behind and 0.13 m outside
of the ball's centre, well inside it. docs/images/leg_workspace.png shows the samples, the ball
and the box below (``python scripts/plot_leg_workspace.py`` draws it).

Two uses, one model:

1. ``feet_within_reach``: every stance foot inside its ball at a given base pose (attitude
   included). The transition check applies it at both phases' poses.
2. ``com_box_rel_foot``: the LP's kinematic rows, which must be linear, bound the CoM (= base
   origin) relative to each stance foot by a box in the phase's base frame, centred over the
   ball's centre: in x and y the square inscribed in the ball's cross-section at the nominal
   stance height h (half width sqrt((R² − h²) / 2) = 0.216 m), in z from ``z_min_m`` (base-box
   and knee clearance) to ``z_max_m`` (0.56 m, 2.3 cm short of the ball's depth). Up to the
   nominal height the box lies inside the ball; above it the box's corners leave it (at 0.56 m
   they are 0.638 m from the ball's centre, 5.5 cm beyond its radius). The z range was made
   this tall while the box lay in the yaw-only frame, blind to the base's pitch, with the feet
   of a stair stance up to two risers apart (docs/feasibility.md, "Kinematics"); the box now
   turns with the base, roll and pitch included, as the legs do. The ball check above bounds both
   phases' poses exactly. It is a box because boxes of one phase intersect across feet into
   one box: 3 two-sided LP rows per instant.

Units: m, rad. Frames: base x forward, y left, z up; the box is in the base frame.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import torch

from deepgait_warp.robot.anymal_b import ANYMAL_B, LEG_NAMES, mirror
from deepgait_warp.robot.kinematics import default_stance, forward_kinematics, nominal_stance_height_m


def _add(*vs):
    return tuple(sum(c) for c in zip(*vs))


def hip_positions_base_m(figures=ANYMAL_B) -> torch.Tensor:
    """(4,3) HAA origins in the base frame, LF RF LH RH (float64)."""
    return torch.tensor([mirror(figures.base_to_haa_m, leg) for leg in LEG_NAMES], dtype=torch.float64)


def hfe_positions_base_m(figures=ANYMAL_B) -> torch.Tensor:
    """(4,3) HFE origins in the base frame (float64)."""
    lf = _add(figures.base_to_haa_m, figures.haa_to_hfe_m)
    return torch.tensor([mirror(lf, leg) for leg in LEG_NAMES], dtype=torch.float64)


def workspace_centres_base_m(figures=ANYMAL_B) -> torch.Tensor:
    """(4,3) centres of the legs' reach balls in the base frame: HFE x, HAA y, z 0 (float64)."""
    return _workspace_centres(figures).clone()


@functools.lru_cache(maxsize=8)
def _workspace_centres(figures) -> torch.Tensor:
    centre = hfe_positions_base_m(figures)
    centre[:, 1] = hip_positions_base_m(figures)[:, 1]
    centre[:, 2] = 0.0
    return centre


def default_stance_feet_base_m() -> torch.Tensor:
    """(4,3) contact points (bottom of the foot spheres) of the default stance, base frame (float64)."""
    feet = forward_kinematics(default_stance(1, dtype=torch.float64))[0]
    feet[:, 2] -= ANYMAL_B.foot_radius_m
    return feet


STANCE_NAMES = ("default", "hfe", "reach")


def start_stance_feet_xy(name: str) -> torch.Tensor:
    """(4,2) base-frame foot xy (m, float64) of a named stance: "default" (the robot's default
    stance), "hfe" (under the HFE joints) or "reach" (the centres of the legs' reach balls, which
    are the centres of the LP's CoM boxes: (±0.34, ±0.12) m)."""
    if name == "default":
        return default_stance_feet_base_m()[:, :2]
    if name == "hfe":
        return hfe_positions_base_m()[:, :2]
    if name == "reach":
        return workspace_centres_base_m()[:, :2]
    raise ValueError(f"stance {name!r}: expected one of {', '.join(STANCE_NAMES)}")


@dataclass(frozen=True)
class WorkspaceSampling:
    """Joint ranges of a walking leg, sampled to find its workspace (rad)."""

    haa_range_rad: tuple[float, float] = (-0.6, 0.6)
    hfe_about_default_rad: float = 1.2
    knee_bend_range_rad: tuple[float, float] = (0.3, 2.2)
    samples: int = 200_000
    seed: int = 0


def sample_leg_workspace(sampling: WorkspaceSampling = WorkspaceSampling()) -> torch.Tensor:
    """(samples, 4, 3) contact points in the base frame over uniform joint samples (float64)."""
    gen = torch.Generator().manual_seed(sampling.seed)
    n = sampling.samples

    def uniform(lo: float, hi: float) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(n, 4, generator=gen, dtype=torch.float64)

    q = default_stance(n, dtype=torch.float64).reshape(n, 4, 3)
    bend_sign = torch.sign(q[..., 2])  # front knees bend with KFE < 0, hind with KFE > 0
    q[..., 0] = uniform(*sampling.haa_range_rad)
    q[..., 1] += uniform(-sampling.hfe_about_default_rad, sampling.hfe_about_default_rad)
    q[..., 2] = bend_sign * uniform(*sampling.knee_bend_range_rad)
    feet = forward_kinematics(q.reshape(n, 12))
    feet[..., 2] -= ANYMAL_B.foot_radius_m
    return feet


def fit_leg_workspace(sampling: WorkspaceSampling = WorkspaceSampling()) -> float:
    """The reach ball's radius (m): the largest distance of a sampled contact point from its centre."""
    feet = sample_leg_workspace(sampling)
    return float((feet - workspace_centres_base_m()).norm(dim=-1).max())


@dataclass(frozen=True)
class ReachLimits:
    """The reach model (see module doc). All in m."""

    radius_m: float = 0.583  # fit_leg_workspace() with the default sampling, rounded down to 1 mm
    z_min_m: float = 0.30
    z_max_m: float = 0.56

    @property
    def box_half_xy_m(self) -> float:
        """Half width of the box's square cross-section: inscribed in the ball at the nominal height (m)."""
        return math.sqrt(max(self.radius_m ** 2 - nominal_stance_height_m() ** 2, 0.0) / 2.0)

    def com_box_rel_foot(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(lower, upper), each (4,3): bounds of (CoM − foot) in the base frame, per foot."""
        lower, upper = _com_box(self)  # the LP asks for it several times per call: computed once
        return lower.clone(), upper.clone()


@functools.lru_cache(maxsize=8)
def _com_box(limits: ReachLimits) -> tuple[torch.Tensor, torch.Tensor]:
    centre = -workspace_centres_base_m()
    half = torch.tensor([limits.box_half_xy_m, limits.box_half_xy_m, 0.0], dtype=torch.float64)
    lower, upper = centre - half, centre + half
    lower[:, 2] = limits.z_min_m
    upper[:, 2] = limits.z_max_m
    return lower, upper


DEFAULT_REACH = ReachLimits()


def feet_within_reach(base_rotation: torch.Tensor, base_position: torch.Tensor, feet: torch.Tensor,
                      contacts: torch.Tensor, limits: ReachLimits = DEFAULT_REACH) -> torch.Tensor:
    """(N,) bool: every stance foot inside its leg's reach ball at this base pose."""
    centres = base_position[:, None, :] + torch.matmul(workspace_centres_base_m().to(feet),
                                                       base_rotation.transpose(1, 2))
    dist = (feet - centres).norm(dim=-1)
    return ((dist <= limits.radius_m) | ~contacts).all(-1)
