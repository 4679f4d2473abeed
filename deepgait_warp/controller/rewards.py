"""The GC reward of Eq. (4): r_C = r_e + r_tc + r_sw + r_sl + r_t + r_v + r_a.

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

and the step reward is ``scale * sum``. a = ``survival_share`` (0.5) is a constant part
of the foothold reward: without it the penalties of an exploring policy outweigh r_e on
most steps (measured: -0.5 against +0.2 per step in the first 175 iterations of a flat-
world run) and ending the episode by falling becomes the best return. r_v is
saturated (quadratic near zero, bounded by w_v) so that the jitter of an exploring
policy cannot make every step negative (measured: the plain quadratic reached -5 per
step under 0.25 rad action noise, against r_e <= 2, teaching the agent to fall early).
"""

from __future__ import annotations

import torch

from deepgait_warp.controller.config import RewardConfig
from deepgait_warp.controller.observations import RobotState, gravity_axis_b

TERMS = ("r_e", "r_tc", "r_sw", "r_sl", "r_t", "r_v", "r_a")


def reach_flags(err_w: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    """b_k (N, 4) bool: foot within the cylinder (radius, half-height) around its target."""
    return (err_w[..., :2].norm(dim=-1) <= cfg.reach_radius_m) & (err_w[..., 2].abs() <= cfg.reach_half_height_m)


def tilt_angle(rot_w: torch.Tensor) -> torch.Tensor:
    """(N,) angle (rad) between the base z-axis and the world z-axis."""
    return torch.acos(gravity_axis_b(rot_w)[:, 2].clamp(-1.0, 1.0))


def reward_terms(
    state: RobotState,
    targets_w: torch.Tensor,
    target_contacts: torch.Tensor,
    foot_vel_w: torch.Tensor,
    contact_count: torch.Tensor,
    cfg: RewardConfig,
) -> dict[str, torch.Tensor]:
    """Each term of Eq. (4), weighted, as (N,) tensors (see the module doc)."""
    err = targets_w - state.feet_w
    c = state.contacts.float()
    b = reach_flags(err, cfg).float()
    dense = torch.exp(-err.norm(dim=-1) / cfg.foothold_sigma_m)
    agree = (state.contacts == target_contacts.bool()).float()
    settled = (contact_count >= cfg.slip_min_contact_updates).float() * c
    lin_b, ang_b = state.lin_vel_b, state.ang_vel_b
    return {
        "r_e": cfg.w_e * (cfg.survival_share + (1.0 - cfg.survival_share) * 0.25 * (0.5 * dense + 0.5 * b * c).sum(1)),
        "r_tc": cfg.w_tc * (2.0 * agree - 1.0).sum(1),
        "r_sw": -cfg.w_sw * ((1.0 - c) * foot_vel_w.square().sum(-1)).sum(1),
        "r_sl": -cfg.w_sl * (settled * foot_vel_w[..., :2].norm(dim=-1)).sum(1),
        "r_t": -cfg.w_t * state.joint_torque.norm(dim=1),
        "r_v": -cfg.w_v * (1.0 - torch.exp(-(lin_b[:, 2].square() + ang_b[:, 0].square() + ang_b[:, 1].square())
                                            / cfg.base_motion_sigma**2)),
        "r_a": -cfg.w_a * tilt_angle(state.base_rot_w),
    }


def total_reward(terms: dict[str, torch.Tensor], cfg: RewardConfig) -> torch.Tensor:
    return cfg.scale * torch.stack([terms[k] for k in TERMS]).sum(0)
