"""The GC reward: the terms of Eq. (4), r_e + r_tc + r_sw + r_sl + r_t + r_v + r_a, plus r_td.

The excerpt gives the terms' meaning and weights (Table II caption) but not their
formulas; these are this project's (also in docs/controller.md). k indexes the feet,
e_k = target - foot (world), c_k / c*_k actual / target contact, b_k = 1 when the foot
is inside the vertical cylinder of radius d = 5 cm (half-height 5 cm) around its target,
n_k = consecutive policy updates foot k has stayed grounded, v_k foot velocity:

    r_e  = w_e  * ( a + (1 - a)/4 sum_k [ 0.5 exp(-|e_k| / sigma) + 0.5 b_k c_k ] )   in [a w_e, w_e]
    r_tc = w_tc * sum_k ( [c_k == c*_k] - [c_k != c*_k] )                     in [-4 w_tc, 4 w_tc]
    r_sw = -w_sw * sum_k (1 - c_k) |v_k|^2                                    (swing feet)
    r_sl = -w_sl * sum_k c_k [n_k >= n_min] |v_k,xy|                          (slip of settled feet)
    r_t  = -w_t  * |tau|_2                                                    (N m)
    r_v  = -w_v  * (1 - exp(-( v_z^2 + w_x^2 + w_y^2 ) / s_v^2))              (base frame, s_v = 2)
    r_a  = -w_a  * angle(B e_z^W, e_z)                                        (rad)
    r_td =  w_td * ( sum_matched exp(-(d / d_r)^2) - misses )                 (this step's touchdowns)

r_td is not in the paper: it pays each planned touchdown the step it is matched to the foot's
real touchdown (d its horizontal error, d_r = ``reach_radius_m``) and charges each planned
touchdown whose window closed without one (``touchdowns.py``), so that placement itself pays,
not only standing near a target. It is computed by the touchdown tracker's kernel; the other
terms by the step kernel (``step_kernels.py``), with this module's functions as their reference.

``REWARD_TERMS`` is the one table of (name, weight field of ``RewardConfig``, reference
function); the step kernel reads its weights in this order, and the step reward is
``scale * sum``. a = ``survival_share`` (0.5) is a constant part
of the foothold reward: without it the penalties of an exploring policy outweigh r_e on
most steps and ending the episode by falling becomes the best return. r_v is saturated
(quadratic near zero, bounded by w_v) so that the jitter of an exploring policy cannot make
every step negative, which also teaches it to fall early (the runs behind both choices:
docs/controller.md, "Reward (Eq. 4)").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch

from deepgait_warp.controller.config import RewardConfig
from deepgait_warp.controller.observations import RobotState, gravity_axis_b


def reach_flags(err_w: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    """b_k (N, 4) bool: foot within the cylinder (radius, half-height) around its target."""
    return (err_w[..., :2].norm(dim=-1) <= cfg.reach_radius_m) & (err_w[..., 2].abs() <= cfg.reach_half_height_m)


def tilt_angle(rot_w: torch.Tensor) -> torch.Tensor:
    """(N,) angle (rad) between the base z-axis and the world z-axis."""
    return torch.acos(gravity_axis_b(rot_w)[:, 2].clamp(-1.0, 1.0))


@dataclass(frozen=True)
class StepInputs:
    """What the per-step terms read."""

    state: RobotState
    targets_w: torch.Tensor        # (N, 4, 3)
    target_contacts: torch.Tensor  # (N, 4) bool
    foot_vel_w: torch.Tensor       # (N, 4, 3)
    contact_count: torch.Tensor    # (N, 4) consecutive grounded updates


def _foothold(x: StepInputs, cfg: RewardConfig) -> torch.Tensor:
    err = x.targets_w - x.state.feet_w
    c = x.state.contacts.float()
    b = reach_flags(err, cfg).float()
    dense = torch.exp(-err.norm(dim=-1) / cfg.foothold_sigma_m)
    return cfg.survival_share + (1.0 - cfg.survival_share) * 0.25 * (0.5 * dense + 0.5 * b * c).sum(1)


def _contact_schedule(x: StepInputs, cfg: RewardConfig) -> torch.Tensor:
    return (2.0 * (x.state.contacts == x.target_contacts.bool()).float() - 1.0).sum(1)


def _swing_velocity(x: StepInputs, cfg: RewardConfig) -> torch.Tensor:
    return -((1.0 - x.state.contacts.float()) * x.foot_vel_w.square().sum(-1)).sum(1)


def _slip(x: StepInputs, cfg: RewardConfig) -> torch.Tensor:
    settled = (x.contact_count >= cfg.slip_min_contact_updates).float() * x.state.contacts.float()
    return -(settled * x.foot_vel_w[..., :2].norm(dim=-1)).sum(1)


def _torque(x: StepInputs, cfg: RewardConfig) -> torch.Tensor:
    return -x.state.joint_torque.norm(dim=1)


def _base_motion(x: StepInputs, cfg: RewardConfig) -> torch.Tensor:
    lin_b, ang_b = x.state.lin_vel_b, x.state.ang_vel_b
    motion = lin_b[:, 2].square() + ang_b[:, 0].square() + ang_b[:, 1].square()
    return -(1.0 - torch.exp(-motion / cfg.base_motion_sigma**2))


def _attitude(x: StepInputs, cfg: RewardConfig) -> torch.Tensor:
    return -tilt_angle(x.state.base_rot_w)


@dataclass(frozen=True)
class RewardTerm:
    name: str
    weight: str                                          # the RewardConfig field weighting it
    reference: Callable[[StepInputs, RewardConfig], torch.Tensor] | None  # None: from the touchdown tracker


REWARD_TERMS = (
    RewardTerm("r_e", "w_e", _foothold),
    RewardTerm("r_tc", "w_tc", _contact_schedule),
    RewardTerm("r_sw", "w_sw", _swing_velocity),
    RewardTerm("r_sl", "w_sl", _slip),
    RewardTerm("r_t", "w_t", _torque),
    RewardTerm("r_v", "w_v", _base_motion),
    RewardTerm("r_a", "w_a", _attitude),
    RewardTerm("r_td", "w_td", None),
)
TERMS = tuple(t.name for t in REWARD_TERMS)
# The terms the step kernel computes, in its column order.
STEP_TERMS = tuple(t.name for t in REWARD_TERMS if t.reference is not None)


def term_weights(cfg: RewardConfig, names: tuple[str, ...] = TERMS) -> list[float]:
    """The weights of ``names`` from the table, in that order."""
    by_name = {t.name: t for t in REWARD_TERMS}
    return [float(getattr(cfg, by_name[k].weight)) for k in names]


def reward_terms(
    state: RobotState,
    targets_w: torch.Tensor,
    target_contacts: torch.Tensor,
    foot_vel_w: torch.Tensor,
    contact_count: torch.Tensor,
    cfg: RewardConfig,
) -> dict[str, torch.Tensor]:
    """Each per-step term (``STEP_TERMS``), weighted, as (N,) tensors (see the module doc)."""
    x = StepInputs(state, targets_w, target_contacts, foot_vel_w, contact_count)
    return {t.name: getattr(cfg, t.weight) * t.reference(x, cfg) for t in REWARD_TERMS if t.reference is not None}


def total_reward(terms: dict[str, torch.Tensor], cfg: RewardConfig) -> torch.Tensor:
    """``scale`` times the sum of the given weighted terms."""
    return cfg.scale * torch.stack(list(terms.values())).sum(0)
