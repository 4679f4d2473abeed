"""Decoding the policy's continuous action vector into the proposed next support phase.

Layout of one action row (K = 5 contact logits, 7 with ``allow_two_contact``)::

    [0:K]       contact logits      argmax picks a row of CONTACT_TABLE (a 3 -> 3 change of swing
                                    foot reads as 3 -> 4 unless ``allow_three_to_three``)
    [K:K+8]     foot steps x,y      per foot LF RF LH RH: a touching-down foot lands this far from
                                    its last position, in the proposed base yaw frame
    [K+8:K+10]  base offset x,y     base xy = ``neutral_base`` (balanced, reachable) + this offset
                                    (proposed base yaw frame)
    [K+10]      base dyaw           change of heading
    [K+11]      base height         offset from the middle of the stance feet's reach range in z
    [K+12:K+14] roll, pitch         absolute, of the proposed phase
    [K+14:K+17] base velocity       x, y, z in the proposed base yaw frame
    [K+17:K+19] t_elapsed, t_switch of the proposed phase

Every number except the logits is clipped to [-1, 1] and mapped affinely onto its range in
``ActionConfig`` (-1 -> low, +1 -> high). Only feet that touch down in the proposal (in contact
there, not in the current phase) move; their height is read from the terrain raster. Stance feet
and feet that stay in the air keep their positions, so a stance foot never slides. Placing the
base relative to ``neutral_base`` (inside its own support polygon, as central in the legs' reach
as balance allows) makes the zero offset a statically balanced, reachable phase: the policy
explores around feasibility instead of having to find it.
"""

from __future__ import annotations

from typing import Callable

import torch

from deepgait_warp.planner.config import ActionConfig
from deepgait_warp.frames import rotate_xy_by_yaw, wrap_angle
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.planner.support import inside_support, reach_box

# Rows: 4 feet, swing LF, swing RF, swing LH, swing RH, (trot: swing LF+RH, swing RF+LH).
CONTACT_TABLE = torch.tensor(
    [
        [1, 1, 1, 1],
        [0, 1, 1, 1],
        [1, 0, 1, 1],
        [1, 1, 0, 1],
        [1, 1, 1, 0],
        [0, 1, 1, 0],
        [1, 0, 0, 1],
    ],
    dtype=torch.bool,
)
CONTACT_NAMES = ("4", "-LF", "-RF", "-LH", "-RH", "-LF-RH", "-RF-LH")


def num_contact_logits(cfg: ActionConfig) -> int:
    return 7 if cfg.allow_two_contact else 5


def action_dim(cfg: ActionConfig) -> int:
    return num_contact_logits(cfg) + 19


def action_names(cfg: ActionConfig) -> list[str]:
    k = num_contact_logits(cfg)
    names = [f"contact_logit[{CONTACT_NAMES[i]}]" for i in range(k)]
    for leg in ("LF", "RF", "LH", "RH"):
        names += [f"{leg}_step_x", f"{leg}_step_y"]
    names += ["base_offset_x", "base_offset_y", "base_dyaw", "base_height", "roll", "pitch",
              "vel_x", "vel_y", "vel_z", "t_elapsed", "t_switch"]
    return names


def _affine(u: torch.Tensor, rng: tuple[float, float]) -> torch.Tensor:
    lo, hi = rng
    return lo + (u + 1.0) * (0.5 * (hi - lo))


def normalised_action(value: torch.Tensor, rng: tuple[float, float]) -> torch.Tensor:
    """The inverse of the decoder's affine map: physical value -> action number in [-1, 1]."""
    lo, hi = rng
    return (2.0 * (value - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0)


def decode_actions(
    actions: torch.Tensor,
    current: PhaseBatch,
    height_at: Callable[[torch.Tensor], torch.Tensor],
    cfg: ActionConfig,
) -> tuple[PhaseBatch, dict[str, torch.Tensor]]:
    """(N,A) actions + current phases -> proposed phases and info.

    info: ``config_index`` (N,) row of CONTACT_TABLE, ``landing`` (N,4) feet that touch down,
    ``lifting`` (N,4) feet that lift off. ``height_at`` maps world xy (M,2) to ground z (M,).
    """
    n = actions.shape[0]
    dev = actions.device
    k = num_contact_logits(cfg)
    logits = actions[:, :k]
    u = actions[:, k:].clamp(-1.0, 1.0)

    config_index = logits.argmax(dim=1)
    table = CONTACT_TABLE.to(dev)
    if not cfg.allow_three_to_three:
        # Current 3 feet + proposed 3 feet with a different swing foot -> all 4 feet.
        cur3 = current.contacts.sum(1) == 3
        swap = cur3 & (config_index >= 1) & (config_index <= 4) & (table[config_index] != current.contacts).any(1)
        config_index = torch.where(swap, torch.zeros_like(config_index), config_index)
    contacts = table[config_index]
    landing = contacts & ~current.contacts
    lifting = ~contacts & current.contacts

    step = torch.stack([_affine(u[:, 0:8:2], cfg.foot_step_x_range_m), _affine(u[:, 1:8:2], cfg.foot_step_y_range_m)], -1)
    offset = torch.stack([_affine(u[:, 8], cfg.base_offset_x_range_m), _affine(u[:, 9], cfg.base_offset_y_range_m)], -1)
    dyaw = _affine(u[:, 10], cfg.base_dyaw_range_rad)
    height = _affine(u[:, 11], cfg.base_height_range_m)
    roll = u[:, 12] * cfg.roll_pitch_max_rad
    pitch = u[:, 13] * cfg.roll_pitch_max_rad
    vel_local = torch.stack(
        [_affine(u[:, 14], cfg.velocity_x_range_m_s), _affine(u[:, 15], cfg.velocity_y_range_m_s)], -1
    )
    vel_z = _affine(u[:, 16], cfg.velocity_z_range_m_s)
    t_elapsed = _affine(u[:, 17], cfg.t_elapsed_range_s)
    t_switch = _affine(u[:, 18], cfg.t_switch_range_s)

    new_yaw = wrap_angle(current.yaw + dyaw)

    # Footholds of touching-down feet: last position + step (new yaw frame), z from the raster.
    target_xy = current.feet[..., :2] + rotate_xy_by_yaw(step, new_yaw)
    target_z = height_at(target_xy.reshape(-1, 2)).view(n, 4)
    target = torch.cat([target_xy, target_z.unsqueeze(-1)], -1)
    feet = torch.where(landing.unsqueeze(-1), target, current.feet)

    base_xy, base_z = neutral_base(feet, contacts, new_yaw)
    new_xy = base_xy + rotate_xy_by_yaw(offset, new_yaw)
    position = torch.cat([new_xy, (base_z + height).unsqueeze(-1)], -1)
    velocity = torch.cat([rotate_xy_by_yaw(vel_local, new_yaw), vel_z.unsqueeze(-1)], -1)

    proposal = PhaseBatch(
        euler=torch.stack([roll, pitch, new_yaw], -1),
        position=position,
        velocity=velocity,
        feet=feet,
        contacts=contacts,
        t_elapsed=t_elapsed,
        t_switch=t_switch,
    )
    return proposal, {"config_index": config_index, "landing": landing, "lifting": lifting}


def neutral_base(feet: torch.Tensor, contacts: torch.Tensor, yaw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The base position the zero offset means: xy on the segment from the centroid of the stance
    feet c towards the centre b of their leg-reach box, c + λ(b − c) with the largest λ in
    {1, 0.75, 0.5, 0.25, 0} that keeps it 3 cm inside the support polygon (λ = 0 below 3 feet);
    z at the middle of the reach box's height range (the mean stance height + 0.43 m on flat
    ground)."""
    w = contacts.float()
    w = torch.where(w.sum(1, keepdim=True) > 0, w, torch.ones_like(w))
    mask = w > 0
    centroid = (feet * w.unsqueeze(-1)).sum(1) / w.sum(1, keepdim=True)
    lower, upper = reach_box(feet, mask, yaw)
    centre_local = torch.where(lower <= upper, 0.5 * (lower + upper), torch.zeros_like(lower))
    centre_xy = rotate_xy_by_yaw(centre_local[:, :2], yaw)
    ok_box = (lower[:, :2] <= upper[:, :2]).all(1)
    base_xy = centroid[:, :2]
    for lam in (0.25, 0.5, 0.75, 1.0):
        cand = centroid[:, :2] + lam * (centre_xy - centroid[:, :2])
        good = ok_box & inside_support(cand, feet[..., :2], mask, 0.03)
        base_xy = torch.where(good.unsqueeze(-1), cand, base_xy)
    z_mid = torch.where(lower[:, 2] <= upper[:, 2], centre_local[:, 2], centroid[:, 2] + 0.43)
    return base_xy, z_mid


def encode_example(cfg: ActionConfig, config_index: int = 0, n: int = 1, **values: float) -> torch.Tensor:
    """An (n,A) action that selects ``config_index`` with every other entry 0 unless named in
    ``values`` (keys from ``action_names`` without the logits, e.g. LF_step_x=0.5), as the
    normalised [-1, 1] numbers. For tests."""
    names = action_names(cfg)
    a = torch.zeros(n, len(names))
    a[:, config_index] = 1.0
    for key, v in values.items():
        a[:, names.index(key)] = v
    return a
