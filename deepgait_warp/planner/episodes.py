"""Initial states and goals of planner episodes (paper Sec. IV.B), batched.

Starts and goals come from pools of valid standing poses that the terrain provides
(``Terrain.sample_standing_poses``; optionally restricted to named regions; for training, a
``focus_share`` of the starts may come from ``focus_regions``, a curriculum on the hard parts). A goal is accepted
when its distance from the start lies in ``goal_distance_range_m`` (and, with ``course_axis``,
when it lies further along that axis: "further along the course"). The base attitude is uniform
within (roll, pitch, yaw) = ±``attitude_bounds_rad`` around the heading that faces the goal; the
feet are uniform in a ``foot_box_m`` square (base frame) around the nominal footholds under the
shoulders, their heights read from the raster. A draw is valid when every foot stands on flat
ground (the ring probe of the foothold reward reads no height difference above 1 cm) that is
not a gap (above ``floor_z_m`` and within ``gap_depth_m`` of the start's ground); invalid rows
are redrawn (start, goal, attitude and feet), so no robot starts over a gap or an edge. With the
action's ``attitude_reference`` "ground" the attitude is then tilted with the ground's slope
under the feet (``support.ground_tilt``, as the decoding tilts every proposal). The base height is clamped into every foot's reach
range (in the base frame), and with the env's transition check a draw
must also be able to stand still (the phase to itself is feasible): "reachable standing positions".
"""

from __future__ import annotations

import numpy as np
import torch

from deepgait_warp.frames import base_to_world, rpy_to_matrix, world_to_base
from deepgait_warp.planner.config import ActionConfig, EpisodeConfig
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.planner.support import base_point_at, ground_tilt, reach_box
from deepgait_warp.robot.reach import start_stance_feet_xy
from deepgait_warp.transition_status import FEASIBLE

MAX_ROUNDS = 50
FLAT_TOLERANCE_M = 0.01
# The start's base height keeps this margin inside every foot's reach range in z.
REACH_MARGIN_M = 0.005
_RING = torch.tensor([[np.cos(a), np.sin(a)] for a in np.arange(8) * np.pi / 4], dtype=torch.float32) * 0.04
# A drawn foot on an edge, over a gap or off a stone is moved to the nearest valid foothold within
# this radius (on a grid of SNAP_PITCH_M) before the draw is judged: starts on stepping stones.
SNAP_RADIUS_M = 0.12
SNAP_PITCH_M = 0.02


def _snap_offsets() -> torch.Tensor:
    """(K,2) offsets within SNAP_RADIUS_M, nearest first (the first is no move)."""
    k = torch.arange(-SNAP_RADIUS_M, SNAP_RADIUS_M + 1e-6, SNAP_PITCH_M)
    grid = torch.cartesian_prod(k, k)
    grid = grid[grid.norm(dim=1) <= SNAP_RADIUS_M + 1e-6]
    order = torch.argsort(grid.norm(dim=1), stable=True)
    return grid[order].float()


_SNAP = _snap_offsets()


class EpisodeSampler:
    def __init__(self, view, cfg: EpisodeConfig, action_cfg: ActionConfig, seed: int, device="cpu",
                 stand_check=None):
        """``stand_check(prev, nxt) -> status (N,)`` (0 = feasible): see ``sample``."""
        self.view = view
        self.stand_check = stand_check
        self.cfg = cfg
        self.action_cfg = action_cfg
        self.device = torch.device(device)
        self.rng = np.random.default_rng(seed)
        self.gen = torch.Generator().manual_seed(seed)
        self._build_pools()

    def _build_pools(self) -> None:
        """Start and goal pools (and the curriculum's focus pool); ``SectionSampler`` replaces them."""
        cfg, view = self.cfg, self.view
        p = cfg.pose_pool_size
        start, _ = view.standing_poses(self.rng, p, cfg.start_region or None)
        self.start_pool = torch.as_tensor(start, dtype=torch.float32)
        if cfg.goal_region == cfg.start_region:
            self.goal_pool = self.start_pool
        else:
            goal, _ = view.standing_poses(self.rng, p, cfg.goal_region or None)
            self.goal_pool = torch.as_tensor(goal, dtype=torch.float32)
        # Training on crossings: (start, goal) pairs of the named sections, equal shares per crossing.
        self.section_starts = self.section_goals = None
        if cfg.section_share > 0.0:
            self._build_section_pool()
        # Training curriculum: a pool per focus region, equal shares.
        self.focus_pool = None
        if cfg.focus_share > 0.0:
            names = [r.strip() for r in cfg.focus_regions.split(",") if r.strip()]
            pools = [view.standing_poses(self.rng, max(1, p // len(names)), name)[0] for name in names]
            self.focus_pool = torch.as_tensor(np.concatenate(pools), dtype=torch.float32)

    def _uniform(self, shape, low, high) -> torch.Tensor:
        return low + (high - low) * torch.rand(shape, generator=self.gen)

    def sample_goals(self, start: torch.Tensor) -> torch.Tensor:
        """A goal per start: uniform among the pool poses at an allowed distance (and further
        along ``course_axis``); where none qualifies, the pose whose distance is nearest the range."""
        lo, hi = self.cfg.goal_distance_range_m
        pool = self.goal_pool
        d = torch.cdist(start[:, :2], pool[:, :2])                        # (n, P)
        ok = (d >= lo) & (d <= hi)
        if self.cfg.course_axis:
            k = "xy".index(self.cfg.course_axis)
            ok &= pool[None, :, k] > start[:, None, k]
        score = torch.where(ok, torch.rand(d.shape, generator=self.gen), torch.full_like(d, -1.0))
        miss = torch.where(d < lo, lo - d, (d - hi).clamp_min(0.0))
        pick = torch.where(ok.any(1), score.argmax(1), miss.argmin(1))
        return pool[pick]

    def _build_section_pool(self) -> None:
        from deepgait_warp.planner.sections import Section, section_pairs, select_sections

        terrain = self.view.terrain
        names = [n.strip() for n in self.cfg.sections.split(",") if n.strip()]
        chosen = [s for name in names for s in select_sections(terrain, name)]
        # one pool over every crossing of the chosen sections (names may repeat a section: once)
        crossings = tuple(dict.fromkeys(c for s in chosen for c in s.crossings))
        start, goal = section_pairs(terrain, Section("training", "", crossings), self.rng)
        self.section_starts = torch.as_tensor(start, dtype=torch.float32)
        self.section_goals = torch.as_tensor(goal, dtype=torch.float32)

    def pick_starts_and_goals(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """n start poses from the pool (a ``focus_share`` of them from the focus pool) and a goal
        each; a ``section_share`` of the episodes instead as a crossing (start and its goal)."""
        start = self.start_pool[torch.randint(len(self.start_pool), (n,), generator=self.gen)]
        if self.focus_pool is not None:
            focus = torch.rand(n, generator=self.gen) < self.cfg.focus_share
            start[focus] = self.focus_pool[torch.randint(len(self.focus_pool), (int(focus.sum()),), generator=self.gen)]
        goal = self.sample_goals(start)
        if self.section_starts is not None:
            crossing = torch.rand(n, generator=self.gen) < self.cfg.section_share
            pick = torch.randint(len(self.section_starts), (int(crossing.sum()),), generator=self.gen)
            start[crossing], goal[crossing] = self.section_starts[pick], self.section_goals[pick]
        return start, goal

    def _draw(self, n: int):
        cfg = self.cfg
        start, goal = self.pick_starts_and_goals(n)
        heading = torch.atan2(goal[:, 1] - start[:, 1], goal[:, 0] - start[:, 0])
        b = torch.tensor(cfg.attitude_bounds_rad)
        euler = self._uniform((n, 3), -b, b)
        euler[:, 2] += heading
        rot = rpy_to_matrix(euler)
        half = cfg.foot_box_m / 2
        h = cfg.nominal_base_height_m
        off = self._uniform((n, 4, 2), -half, half)
        stance_xy = start_stance_feet_xy(cfg.start_stance).float()
        local = torch.cat([stance_xy.unsqueeze(0) + off, torch.full((n, 4, 1), -h)], -1)
        xy = start[:, None, :2] + base_to_world(rot, local)[..., :2]
        xy = self._snap_to_footholds(xy, start[:, 2])
        z, ok = self._foothold_ok(xy, start[:, 2])
        valid = ok.all(1)
        feet = torch.cat([xy, z.unsqueeze(-1)], -1)
        if self.action_cfg.attitude_reference == "ground":  # the base tilts with the ground under it
            tilt_roll, tilt_pitch = ground_tilt(feet, euler[:, 2], self.view.height_at)
            euler[:, 0] += tilt_roll
            euler[:, 1] += tilt_pitch
        rot = rpy_to_matrix(euler)
        # On stairs the feet stand at different heights: the nominal height above their mean can
        # lie outside the lowest foot's reach (then no motion at all leaves the start). Clamp the
        # base into the height range (in the base frame) every foot reaches; a start where that
        # range is empty is redrawn.
        lower, upper = reach_box(feet, torch.ones(n, 4, dtype=torch.bool), rot)
        z_lo, z_hi = lower[:, 2] + REACH_MARGIN_M, upper[:, 2] - REACH_MARGIN_M
        nominal = torch.cat([start[:, :2], (z.mean(1) + cfg.nominal_base_height_m)[:, None]], -1)
        nominal_base_z = world_to_base(rot, nominal)[:, 2]  # the nominal base's height in its own frame
        base_z = base_point_at(start[:, :2], torch.minimum(torch.maximum(nominal_base_z, z_lo), z_hi), rot)
        valid &= z_lo <= z_hi
        timing = torch.stack([self._uniform((n,), *self.action_cfg.t_elapsed_range_s),
                              self._uniform((n,), *self.action_cfg.t_switch_range_s)], 1)
        return start, goal, euler, feet, base_z, timing, valid

    def _foothold_ok(self, xy: torch.Tensor, ground_z: torch.Tensor):
        """Ground z (...) at footholds xy (...,2) and whether each is valid (module doc: on flat
        ground, not a gap; ``ground_z`` (N,) the start's ground, xy's leading dimension N)."""
        shape = xy.shape[:-1]
        z = self.view.height_at(xy.reshape(-1, 2)).view(shape).cpu()
        ring = self.view.height_at((xy[..., None, :] + _RING).reshape(-1, 2)).view(*shape, 8).cpu()
        ref = ground_z.reshape(-1, *([1] * (len(shape) - 1)))
        ok = ((z > self.view.floor_z_m + 1e-4) & (z >= ref - self.cfg.gap_depth_m)
              & ((ring - z.unsqueeze(-1)).abs().amax(-1) <= FLAT_TOLERANCE_M))
        return z, ok

    def _snap_to_footholds(self, xy: torch.Tensor, ground_z: torch.Tensor) -> torch.Tensor:
        """Feet (N,4,2) moved to the nearest valid foothold within SNAP_RADIUS_M; a valid foot, or
        one with no valid foothold near it, stays where it is."""
        cand = xy[:, :, None, :] + _SNAP  # (N,4,K,2), candidate 0 the foot itself
        _, ok = self._foothold_ok(cand, ground_z)
        first = ok.float().argmax(-1)  # nearest valid (0 where none: no move)
        return torch.gather(cand, 2, first[..., None, None].expand(-1, -1, 1, 2))[:, :, 0]

    def _phase(self, start, euler, feet, base_z, timing) -> PhaseBatch:
        n = start.shape[0]
        position = start.clone()
        position[:, 2] = base_z
        phase = PhaseBatch(
            euler=euler,
            position=position,
            velocity=torch.zeros(n, 3),
            feet=feet,
            contacts=torch.ones(n, 4, dtype=torch.bool),
            t_elapsed=timing[:, 0].clone(),
            t_switch=timing[:, 1].clone(),
        )
        return PhaseBatch(**{k: v.to(self.device) for k, v in phase.__dict__.items()})

    def sample(self, n: int) -> tuple[PhaseBatch, torch.Tensor]:
        """n initial phases (all four feet in contact, at rest) and their goals (n,3).

        With ``stand_check`` (the env's transition check), a draw is also valid only where
        standing still (the phase to itself) is feasible: on stairs some geometrically valid
        stances are outside the legs' reach, and no proposal at all could leave them."""
        start, goal, euler, feet, base_z, timing, valid = self._draw(n)
        checked = torch.zeros(n, dtype=torch.bool)
        for _ in range(MAX_ROUNDS):
            bad = (~valid).nonzero().flatten()
            if bad.numel() == 0:
                todo = (~checked).nonzero().flatten()
                if self.stand_check is None or todo.numel() == 0:
                    break
                rows = self._phase(start[todo], euler[todo], feet[todo], base_z[todo], timing[todo])
                valid[todo] = (self.stand_check(rows, rows) == FEASIBLE).cpu()
                checked[todo] = True
                continue
            s2, g2, e2, f2, z2, t2, v2 = self._draw(int(bad.numel()))
            start[bad], goal[bad], euler[bad], feet[bad], base_z[bad], timing[bad], valid[bad] = (
                s2, g2, e2, f2, z2, t2, v2)
            checked[bad] = False
        if not (valid & (checked | (self.stand_check is None))).all():
            raise RuntimeError(f"planner: no valid initial state for {int((~valid).sum())} environments")
        return self._phase(start, euler, feet, base_z, timing), goal.to(self.device)
