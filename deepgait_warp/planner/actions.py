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
    [K+12:K+14] roll, pitch         of the proposed phase, about the mean slope of the ground under
                                    its feet (``attitude_reference`` "ground"; "level": absolute)
    [K+14:K+17] base velocity       x, y, z in the proposed base yaw frame
    [K+17:K+19] t_elapsed, t_switch of the proposed phase

Every number except the logits is clipped to [-1, 1] and mapped affinely onto its range in
``ActionConfig`` (-1 -> low, +1 -> high). Only feet that touch down in the proposal (in contact
there, not in the current phase) move; their height is read from the terrain raster. Stance feet
and feet that stay in the air keep their positions, so a stance foot never slides. Placing the
base relative to ``neutral_base`` (inside its own support polygon, as central in the legs' reach
as balance allows) and tilting it with the ground makes the zero offset a statically balanced,
reachable phase, on stairs too: the policy explores around feasibility instead of having to find
it.
"""

from __future__ import annotations

import dataclasses

from typing import Callable

import torch

from deepgait_warp.planner.config import ActionConfig
from deepgait_warp.frames import base_to_world, rotate_xy_by_yaw, rpy_to_matrix, world_to_base, wrap_angle
from deepgait_warp.planner.footholds import FOOTHOLD_FLAT_TOLERANCE_M, move_off_edges
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.planner.support import base_point_at, ground_tilt, inside_support, reach_box, support_margin_m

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


def action_value(u: torch.Tensor, rng: tuple[float, float]) -> torch.Tensor:
    """The decoder's affine map: action number in [-1, 1] -> physical value in ``rng``."""
    lo, hi = rng
    return lo + (u + 1.0) * (0.5 * (hi - lo))


def normalised_action(value: torch.Tensor, rng: tuple[float, float]) -> torch.Tensor:
    """The inverse of the decoder's affine map: physical value -> action number in [-1, 1]."""
    lo, hi = rng
    return (2.0 * (value - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0)


FOOT_STEP_RANGES = ("foot_step_x_range_m", "foot_step_y_range_m")


def decoding_differences_beyond_foot_steps(from_cfg: ActionConfig, to_cfg: ActionConfig) -> list[str]:
    """Fields other than the foot step ranges in which two decodings differ."""
    return [f.name for f in dataclasses.fields(from_cfg)
            if f.name not in FOOT_STEP_RANGES and getattr(from_cfg, f.name) != getattr(to_cfg, f.name)]


def reencode_foot_steps(actions: torch.Tensor, from_cfg: ActionConfig, to_cfg: ActionConfig) -> torch.Tensor:
    """(N, A) actions decoded in ``from_cfg`` as the action numbers of ``to_cfg`` that decode to the
    same phase (steps outside ``to_cfg``'s ranges clipped to them); the two decodings may differ
    only in their foot step ranges."""
    differing = decoding_differences_beyond_foot_steps(from_cfg, to_cfg)
    if differing:
        raise ValueError(f"the decodings differ in {differing}; only the foot step ranges may")
    k = num_contact_logits(from_cfg)
    out = actions.clone()
    for offset, name in enumerate(FOOT_STEP_RANGES):
        cols = slice(k + offset, k + 8, 2)          # the x (y) step numbers of the four feet
        step_m = action_value(actions[:, cols].clamp(-1.0, 1.0), getattr(from_cfg, name))
        out[:, cols] = normalised_action(step_m, getattr(to_cfg, name))
    return out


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

    step = torch.stack([action_value(u[:, 0:8:2], cfg.foot_step_x_range_m), action_value(u[:, 1:8:2], cfg.foot_step_y_range_m)], -1)
    offset = torch.stack([action_value(u[:, 8], cfg.base_offset_x_range_m), action_value(u[:, 9], cfg.base_offset_y_range_m)], -1)
    dyaw = action_value(u[:, 10], cfg.base_dyaw_range_rad)
    height = action_value(u[:, 11], cfg.base_height_range_m)
    d_roll = u[:, 12] * cfg.roll_pitch_max_rad
    d_pitch = u[:, 13] * cfg.roll_pitch_max_rad
    vel_local = torch.stack(
        [action_value(u[:, 14], cfg.velocity_x_range_m_s), action_value(u[:, 15], cfg.velocity_y_range_m_s)], -1
    )
    vel_z = action_value(u[:, 16], cfg.velocity_z_range_m_s)
    t_elapsed = action_value(u[:, 17], cfg.t_elapsed_range_s)
    t_switch = action_value(u[:, 18], cfg.t_switch_range_s)

    new_yaw = wrap_angle(current.yaw + dyaw)

    # Footholds of touching-down feet: last position + step (new yaw frame), z from the raster.
    target_xy = current.feet[..., :2] + rotate_xy_by_yaw(step, new_yaw)
    if cfg.foothold_edge_shift_m > 0.0:
        target_xy = move_off_edges(target_xy, landing, height_at, cfg.foothold_edge_radius_m,
                                   FOOTHOLD_FLAT_TOLERANCE_M, cfg.foothold_edge_shift_m)
    target_z = height_at(target_xy.reshape(-1, 2)).view(n, 4)
    target = torch.cat([target_xy, target_z.unsqueeze(-1)], -1)
    feet = torch.where(landing.unsqueeze(-1), target, current.feet)

    if cfg.attitude_reference == "ground":
        tilt_roll, tilt_pitch = ground_tilt(feet, new_yaw, height_at)
        roll, pitch = tilt_roll + d_roll, tilt_pitch + d_pitch
    else:
        roll, pitch = d_roll, d_pitch
    euler = torch.stack([roll, pitch, new_yaw], -1)

    reach_contacts = contacts | current.contacts if cfg.neutral_base_reach == "both_phases" else contacts
    base_xy, base_z = neutral_base(feet, contacts, rpy_to_matrix(euler), reach_contacts=reach_contacts)
    new_xy = base_xy + rotate_xy_by_yaw(offset, new_yaw)
    if cfg.three_foot_margin_m > 0.0:
        new_xy = keep_inside_triangle(new_xy, feet, contacts, rpy_to_matrix(euler), reach_contacts,
                                      cfg.three_foot_margin_m)
    position = torch.cat([new_xy, (base_z + height).unsqueeze(-1)], -1)
    velocity = torch.cat([rotate_xy_by_yaw(vel_local, new_yaw), vel_z.unsqueeze(-1)], -1)

    proposal = PhaseBatch(
        euler=euler,
        position=position,
        velocity=velocity,
        feet=feet,
        contacts=contacts,
        t_elapsed=t_elapsed,
        t_switch=t_switch,
    )
    return proposal, {"config_index": config_index, "landing": landing, "lifting": lifting}


def keep_inside_triangle(xy: torch.Tensor, feet: torch.Tensor, contacts: torch.Tensor, rotation: torch.Tensor,
                         reach_contacts: torch.Tensor, margin_m: float) -> torch.Tensor:
    """(N,2) world ``xy`` of rows with exactly three stance feet (of feet (N,4,3)) moved towards
    the point of the ``reach_contacts`` feet's reach box (base attitude ``rotation``) deepest inside
    the triangle, until it lies ``margin_m`` inside the triangle (as deep as that point where it is
    less); other rows, and rows whose box is empty, unchanged. The margin is concave and the box
    convex along the segment, so the step λ = (target − m(xy)) / (m(deepest) − m(xy)) reaches the
    target and leaves a base that was in the box inside it."""
    three = contacts.sum(1) == 3
    if not bool(three.any()):
        return xy
    lower, upper = reach_box(feet, reach_contacts, rotation)
    rows = (three & (lower[:, :2] <= upper[:, :2]).all(1)).nonzero().squeeze(1)
    if rows.numel() == 0:
        return xy
    f, c, rot = feet[rows], contacts[rows], rotation[rows].to(feet)
    deepest = _most_stable_in_box(f, c, rot, lower[rows], upper[rows], xy[rows])
    depth = support_margin_m(deepest, f[..., :2], c)
    now = support_margin_m(xy[rows], f[..., :2], c)
    target = depth.clamp(max=margin_m)
    lam = ((target - now) / (depth - now).clamp_min(1e-9)).clamp(0.0, 1.0)
    move = (now < target).unsqueeze(-1)
    out = xy.clone()
    out[rows] = torch.where(move, xy[rows] + lam.unsqueeze(-1) * (deepest - xy[rows]), xy[rows])
    return out


def neutral_base(feet: torch.Tensor, contacts: torch.Tensor, rotation: torch.Tensor,
                 reach_contacts: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """The base position the zero offset means, for the base attitude ``rotation`` (N,3,3).

    Its reach box is that of the ``reach_contacts`` feet (default: the stance feet; the decoding
    passes the feet of both phases, because a lifting foot carries the base until it lifts). xy:
    on the segment from the centroid c of the stance feet towards the centre b of that box (base
    frame, so tilted with the base), c + λ(b − c) with the largest λ in {1, 0.75, 0.5, 0.25} that
    lies inside the box and 3 cm inside the support polygon; where none does, the point of a 7×7
    grid over the box deepest inside the polygon; c where no grid point is inside it or below 3
    stance feet. z: where the point's base-frame height is the middle of the box's height range
    (the mean stance height + 0.43 m on flat ground with a level base)."""
    w = contacts.float()
    w = torch.where(w.sum(1, keepdim=True) > 0, w, torch.ones_like(w))
    mask = w > 0
    centroid = (feet * w.unsqueeze(-1)).sum(1) / w.sum(1, keepdim=True)
    lower, upper = reach_box(feet, mask if reach_contacts is None else reach_contacts, rotation)
    ok_box = (lower[:, :2] <= upper[:, :2]).all(1)
    centre_base = torch.where(lower <= upper, 0.5 * (lower + upper), torch.zeros_like(lower))
    centre_xy = base_to_world(rotation.to(feet), centre_base)[:, :2]
    # The four candidates of every row checked in one batch (rows of lam 0.25, then 0.5, ...).
    n, k = feet.shape[0], _NEUTRAL_LAMBDAS.numel()
    lam = _NEUTRAL_LAMBDAS.to(feet)[:, None, None]
    cand = (centroid[:, :2] + lam * (centre_xy - centroid[:, :2])).reshape(k * n, 2)
    tile = lambda t: t.repeat(k, *([1] * (t.dim() - 1)))  # noqa: E731
    good = (tile(ok_box) & inside_support(cand, tile(feet[..., :2]), tile(mask), 0.03)
            & _inside_box_xy(cand, tile(centre_base[:, 2]), tile(rotation), tile(lower), tile(upper))).view(k, n)
    found = good.any(0)
    largest = k - 1 - good.flip(0).float().argmax(0)      # the largest lam that is good
    base_xy = torch.where(found.unsqueeze(-1), cand.view(k, n, 2)[largest, torch.arange(n, device=feet.device)],
                          centroid[:, :2])
    fallback = ~found & ok_box & (mask.sum(1) >= 3)
    if bool(fallback.any()):
        base_xy[fallback] = _most_stable_in_box(feet[fallback], mask[fallback], rotation[fallback].to(feet),
                                                lower[fallback], upper[fallback], centroid[fallback, :2])
    z_mid = torch.where(lower[:, 2] <= upper[:, 2], base_point_at(base_xy, centre_base[:, 2], rotation),
                        centroid[:, 2] + 0.43)
    return base_xy, z_mid


# The neutral base's candidates on the segment from the stance centroid to the reach box's centre.
_NEUTRAL_LAMBDAS = torch.tensor([0.25, 0.5, 0.75, 1.0])
# The fallback's candidates: a 7 × 7 grid over the reach box's xy, this far inside its faces (m).
_FALLBACK_GRID = torch.linspace(0.0, 1.0, 7)
_FALLBACK_INSET_M = 0.01


def _inside_box_xy(xy, box_z, rotation, lower, upper):
    """(N,) the base at world ``xy`` (N,2), at base-frame height ``box_z``, lies inside the reach
    box's xy faces (base frame)."""
    rot = rotation.to(xy)
    point = torch.cat([xy, base_point_at(xy, box_z, rot)[:, None]], -1)
    local = world_to_base(rot, point)[:, :2]
    return ((local >= lower[:, :2] - 1e-6) & (local <= upper[:, :2] + 1e-6)).all(1)


def _most_stable_in_box(feet, mask, rotation, lower, upper, centroid_xy):
    """(M,2) world xy: of a 7×7 grid over the reach box's xy (base frame, 1 cm inside its faces,
    at the box's mid height), the point deepest inside the support polygon; the centroid where
    no grid point lies inside it."""
    m = feet.shape[0]
    lo, hi = lower[:, :2] + _FALLBACK_INSET_M, upper[:, :2] - _FALLBACK_INSET_M
    hi = torch.maximum(lo, hi)
    g = _FALLBACK_GRID.to(feet)
    u = lo[:, None, None, 0] + (hi - lo)[:, None, None, 0] * g[None, :, None]
    v = lo[:, None, None, 1] + (hi - lo)[:, None, None, 1] * g[None, None, :]
    z = 0.5 * (lower[:, 2] + upper[:, 2])
    pts = torch.stack(torch.broadcast_tensors(u, v, z[:, None, None]), -1).reshape(m, -1, 3)  # base frame
    k = pts.shape[1]
    world_xy = base_to_world(rotation, pts)[..., :2]
    margin = support_margin_m(world_xy.reshape(-1, 2), feet[..., :2].repeat_interleave(k, 0),
                              mask.repeat_interleave(k, 0)).view(m, k)
    best = margin.argmax(1)
    chosen = world_xy[torch.arange(m), best]
    return torch.where((margin.amax(1) > 0)[:, None], chosen, centroid_xy)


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
