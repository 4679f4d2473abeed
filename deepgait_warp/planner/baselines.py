"""Baseline policies for the planner's ESR, evaluated on the same episodes as a trained policy.

Both are callables ``obs TensorDict -> actions (N, A)`` like a loaded planner policy; their
actions go through the same decoding (``planner/actions.py``) and the same transition check.

* ``zero_actions``: every action number 0. The contact logits tie, argmax picks row 0 of
  ``CONTACT_TABLE`` (all four feet), so no foot lands or lifts: the decoded proposal is the
  neutral base over the same four feet, i.e. standing still. It can only succeed where the goal
  is already within the success radius, so it checks that a section's episodes need motion.
* ``ScriptedCrawl``: a blind statically stable crawl. Lift order LH, LF, RH, RF; a phase with
  four feet lifts the next foot, the next phase lands it ``CRAWL_STEP_M`` towards the goal (in
  the base frame, clipped to the step ranges). It never turns (a turn on every lift made the LP
  refuse its early transitions even on Flat-World); it steers by stepping sideways. Base offsets,
  height, attitude and velocity are the zero (neutral) ones. It reads only the observation
  (contacts, goal direction, phase index), never the heightmap: a lower bound that walks, not a
  terrain-aware planner.
* ``HeightmapCrawl``: the same lift order, with each landing searched on the observed heightmap
  (the model-based baseline). Its nominal foothold keeps the stance's shape: the foot's place in
  the "reach" stance (the centres of the legs' reach boxes), laid on the ground plane the base
  is tilted to and centred on the current feet, ``LEAD_M`` ahead towards the goal. Keeping the
  shape matters: a crawl that steps a fixed length from each foot's last position stretches or
  squeezes its stance out of the legs' boxes once one foot has to shorten a step; one that places
  feet relative to the base narrows its stance, because the base stands shifted towards the
  support triangle whenever a foot is about to land; and on stairs a stance laid out level,
  not along the slope, leaves the hind feet behind. Among the steps of a 4 cm grid within the
  action's step ranges it takes the one nearest that foothold whose cell and its eight
  neighbours are flat (within ``FLAT_TOLERANCE_M``, the start sampler's rule), not over a gap
  (ground no more than ``gap_depth_m`` below the foot's current ground) and no more than
  ``MAX_STEP_UP_M`` above it; where none qualifies, the nominal one. Base, timing and attitude
  as the crawl's.
"""

from __future__ import annotations

import torch

from deepgait_warp.frames import base_to_world, rpy_to_matrix
from deepgait_warp.planner.actions import action_dim, action_names, normalised_action, num_contact_logits
from deepgait_warp.planner.config import ActionConfig
from deepgait_warp.planner.episodes import FLAT_TOLERANCE_M
from deepgait_warp.robot.reach import start_stance_feet_xy

# Legs in state order LF, RF, LH, RH; the crawl lifts LH, LF, RH, RF (the static walk's order).
CRAWL_ORDER = (2, 0, 3, 1)
# How far a landing foot steps towards the goal (m), before clipping to the action's step ranges.
CRAWL_STEP_M = 0.25
# The heightmap crawl's search: candidate steps on a grid of this pitch (the map's cell size),
# and the largest rise onto a foothold it accepts.
SEARCH_PITCH_M = 0.04
MAX_STEP_UP_M = 0.2
# How far ahead of its stance place (towards the goal) the heightmap crawl sets a foot down: about
# the stride of one crawl cycle (docs/planner.md, "Heightmap crawl").
LEAD_M = 0.18


def zero_actions(action_cfg: ActionConfig):
    def policy(obs) -> torch.Tensor:
        n = obs["state"].shape[0]
        return torch.zeros(n, action_dim(action_cfg))

    return policy


class ScriptedCrawl:
    def __init__(self, action_cfg: ActionConfig, max_phases: int):
        self.cfg = action_cfg
        self.max_phases = max_phases
        self.names = action_names(action_cfg)
        self.k = num_contact_logits(action_cfg)

    def landing_steps(self, obs, leg: int, nominal_xy: torch.Tensor) -> torch.Tensor:
        """(N,2) step (base yaw frame, m) of a landing ``leg``; the blind crawl takes the nominal one."""
        return nominal_xy

    def order_position(self, state: torch.Tensor) -> torch.Tensor:
        """(N,) index into ``CRAWL_ORDER`` of the leg the crawl lifts next, from the observed phase
        index (two phases per leg: lift, land)."""
        phase = torch.round(state[:, 28] * self.max_phases).long()    # phases since the start
        return (phase // 2) % 4

    def __call__(self, obs) -> torch.Tensor:
        state = obs["state"]
        n = state.shape[0]
        cfg = self.cfg
        contacts = state[:, 18:22] > 0.5
        goal_dir = state[:, 24:26]                                    # unit xy in the base frame
        a = torch.zeros(n, action_dim(cfg))
        four = contacts.all(1)
        # Lift: the next leg in the order (two phases per leg: lift, land).
        leg = torch.as_tensor(CRAWL_ORDER)[self.order_position(state)]
        a[four, 1 + leg[four]] = 1.0                                  # CONTACT_TABLE row 1 + leg: swing it
        # Land: all four feet; the swinging foot steps towards the goal.
        land = ~four
        a[land, 0] = 1.0
        nominal = CRAWL_STEP_M * goal_dir
        for i, leg_name in enumerate(("LF", "RF", "LH", "RH")):
            rows = land & ~contacts[:, i]
            if not bool(rows.any()):
                continue
            step = self.landing_steps(obs, i, nominal)
            a[rows, self.names.index(f"{leg_name}_step_x")] = normalised_action(step[rows, 0], cfg.foot_step_x_range_m)
            a[rows, self.names.index(f"{leg_name}_step_y")] = normalised_action(step[rows, 1], cfg.foot_step_y_range_m)
        # The rest stay 0: the neutral base, no turn, mid-range height and timing, zero velocity
        # (the velocity ranges are symmetric), no roll or pitch.
        return a


def _yaw_frame_from_base(state: torch.Tensor, vectors_b: torch.Tensor) -> torch.Tensor:
    """Base-frame vectors (N,K,3) in the base yaw frame, the heightmap's: R_rp·v, with roll and
    pitch read from the observed gravity direction g_B = (sin p, −cos p sin r, −cos p cos r)."""
    g = state[:, 0:3]
    pitch = torch.asin(g[:, 0].clamp(-1.0, 1.0))
    roll = torch.atan2(-g[:, 1], -g[:, 2])
    r_rp = rpy_to_matrix(torch.stack([roll, pitch, torch.zeros_like(roll)], -1))  # Ry(pitch) Rx(roll)
    return base_to_world(r_rp, vectors_b)


class HeightmapCrawl(ScriptedCrawl):
    def __init__(self, action_cfg: ActionConfig, max_phases: int, gap_depth_m: float, map_resolution_m: float = 0.04,
                 lead_m: float = LEAD_M, stance_half_width_m: float | None = None,
                 side_lead_max_m: float | None = None):
        """``stance_half_width_m``: the nominal stance's feet this far left and right of its centre
        line (m); None: the "reach" stance's (0.116 m). ``side_lead_max_m``: the lead's component
        across the base heading clipped to this (m); None: the lead points at the goal."""
        super().__init__(action_cfg, max_phases)
        self.lead_m = lead_m
        self.side_lead_max_m = side_lead_max_m
        self.gap_depth_m = gap_depth_m
        self.res = map_resolution_m
        xs = torch.arange(action_cfg.foot_step_x_range_m[0], action_cfg.foot_step_x_range_m[1] + 1e-6, SEARCH_PITCH_M)
        ys = torch.arange(action_cfg.foot_step_y_range_m[0], action_cfg.foot_step_y_range_m[1] + 1e-6, SEARCH_PITCH_M)
        self.candidates = torch.cartesian_prod(xs, ys)  # (C,2) steps in the base yaw frame
        stance = start_stance_feet_xy("reach").float()
        if stance_half_width_m is not None:
            stance[:, 1] = torch.sign(stance[:, 1]) * stance_half_width_m
        self.stance_offsets = stance - stance.mean(0)  # (4,2) feet around their centroid

    def landing_steps(self, obs, leg: int, nominal_xy: torch.Tensor) -> torch.Tensor:
        good, miss, nominal = self.landing_grid(obs, leg)
        best = torch.where(good, miss, miss + 1e3).argmin(1)  # the nearest good cell
        return torch.where(good.any(1, keepdim=True), self.candidates[best],
                           nominal.clamp(self.candidates.amin(0), self.candidates.amax(0)))

    def nominal_foothold(self, state: torch.Tensor, feet_y: torch.Tensor, leg: int) -> torch.Tensor:
        """(N,2) where ``leg`` would land (base yaw frame, relative to the base; m): its place in the
        stance, laid on the plane the base is tilted to around the feet's centroid, ``lead_m``
        ahead towards the goal (its sideways part at most ``side_lead_max_m``)."""
        n = state.shape[0]
        lead = self.lead_m * state[:, 24:26]                           # towards the goal, base frame
        if self.side_lead_max_m is not None:
            lead = torch.stack([lead[:, 0], lead[:, 1].clamp(-self.side_lead_max_m, self.side_lead_max_m)], -1)
        offset_b = torch.cat([self.stance_offsets[leg].expand(n, 2) + lead, torch.zeros(n, 1)], -1)
        return feet_y[..., :2].mean(1) + _yaw_frame_from_base(state, offset_b[:, None])[:, 0, :2]

    def landing_grid(self, obs, leg: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Over the grid of candidate steps ``self.candidates`` (C,2) of a landing ``leg``: good (N,C)
        (a flat, safe cell), miss (N,C) (m from the nominal step), the nominal step (N,2)."""
        hmap = obs["heightmap"][:, 0]  # (N,S,S) ground minus base height, i along x, j along y
        n, size = hmap.shape[0], hmap.shape[-1]
        state = obs["state"]
        feet_y = _yaw_frame_from_base(state, state[:, 6:18].reshape(n, 4, 3))
        foot = feet_y[:, leg]  # (N,3) relative to the base, yaw frame
        nominal_xy = self.nominal_foothold(state, feet_y, leg) - foot[:, :2]  # the step there
        target = foot[:, None, :2] + self.candidates[None]  # (N,C,2)
        centre = (size - 1) / 2
        idx = torch.round(target / self.res + centre).long()  # (N,C,2) map cells
        inside = ((idx >= 1) & (idx <= size - 2)).all(-1)
        idx = idx.clamp(1, size - 2)
        rows = torch.arange(n)[:, None, None]
        di = torch.tensor([-1, -1, -1, 0, 0, 0, 1, 1, 1])
        dj = torch.tensor([-1, 0, 1, -1, 0, 1, -1, 0, 1])
        patch = hmap[rows, idx[..., 0:1] + di, idx[..., 1:2] + dj]  # (N,C,9), the cell is patch[..., 4]
        ground = patch[..., 4]
        foot_ground = foot[:, 2:3]  # the foot stands on its ground
        good = (inside & ((patch - ground[..., None]).abs().amax(-1) <= FLAT_TOLERANCE_M)
                & (ground >= foot_ground - self.gap_depth_m) & (ground <= foot_ground + MAX_STEP_UP_M))
        miss = (self.candidates[None] - nominal_xy[:, None]).norm(dim=-1)  # (N,C)
        return good, miss, nominal_xy


def baseline_env_config(cfg):
    """The env config the baselines run in: ``cfg`` (a PlannerEnvConfig: the same terrain, starts
    and goals as the policy's) with the current decoding of base attitude and neutral base. They
    were designed for it, whatever decoding an older policy was trained with."""
    import dataclasses

    default = ActionConfig()
    action = dataclasses.replace(cfg.action, attitude_reference=default.attitude_reference,
                                 neutral_base_reach=default.neutral_base_reach)
    return dataclasses.replace(cfg, action=action)


def baseline_policies(action_cfg: ActionConfig, max_phases: int, gap_depth_m: float) -> dict[str, object]:
    """Name -> policy callable, in the order they appear in the section table."""
    return {"zero actions": zero_actions(action_cfg), "scripted crawl": ScriptedCrawl(action_cfg, max_phases),
            "heightmap crawl": HeightmapCrawl(action_cfg, max_phases, gap_depth_m)}
