"""Initial states and goals of planner episodes (paper Sec. IV.B), batched.

Starts and goals come from pools of valid standing poses that the terrain provides
(``Terrain.sample_standing_poses``; optionally restricted to named regions). A goal is accepted
when its distance from the start lies in ``goal_distance_range_m`` (and, with ``course_axis``,
when it lies further along that axis: "further along the course"). The base attitude is uniform
within (roll, pitch, yaw) = ±``attitude_bounds_rad`` around the heading that faces the goal; the
feet are uniform in a ``foot_box_m`` square (base frame) around the nominal footholds under the
shoulders, their heights read from the raster. A draw is valid when every foot stands on flat
ground (the ring probe of the foothold reward reads no height difference above 1 cm) that is
not a gap (above ``floor_z_m`` and within ``gap_depth_m`` of the start's ground); invalid rows
are redrawn (start, goal, attitude and feet), so no robot starts over a gap or an edge.
"""

from __future__ import annotations

import numpy as np
import torch

from deepgait_warp.planner.actions import NOMINAL_FEET_XY
from deepgait_warp.planner.config import ActionConfig, EpisodeConfig
from deepgait_warp.planner.state import PhaseBatch, rotation_from_euler

MAX_ROUNDS = 50
FLAT_TOLERANCE_M = 0.01
_RING = torch.tensor([[np.cos(a), np.sin(a)] for a in np.arange(8) * np.pi / 4], dtype=torch.float32) * 0.04


class EpisodeSampler:
    def __init__(self, view, cfg: EpisodeConfig, action_cfg: ActionConfig, seed: int, device="cpu"):
        self.view = view
        self.cfg = cfg
        self.action_cfg = action_cfg
        self.device = torch.device(device)
        self.rng = np.random.default_rng(seed)
        self.gen = torch.Generator().manual_seed(seed)
        p = cfg.pose_pool_size
        start, _ = view.standing_poses(self.rng, p, cfg.start_region or None)
        self.start_pool = torch.as_tensor(start, dtype=torch.float32)
        if cfg.goal_region == cfg.start_region:
            self.goal_pool = self.start_pool
        else:
            goal, _ = view.standing_poses(self.rng, p, cfg.goal_region or None)
            self.goal_pool = torch.as_tensor(goal, dtype=torch.float32)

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

    def _draw(self, n: int):
        cfg = self.cfg
        start = self.start_pool[torch.randint(len(self.start_pool), (n,), generator=self.gen)]
        goal = self.sample_goals(start)
        heading = torch.atan2(goal[:, 1] - start[:, 1], goal[:, 0] - start[:, 0])
        b = torch.tensor(cfg.attitude_bounds_rad)
        euler = self._uniform((n, 3), -b, b)
        euler[:, 2] += heading
        rot = rotation_from_euler(euler)
        half = cfg.foot_box_m / 2
        h = cfg.nominal_base_height_m
        off = self._uniform((n, 4, 2), -half, half)
        local = torch.cat([NOMINAL_FEET_XY.unsqueeze(0) + off, torch.full((n, 4, 1), -h)], -1)
        xy = start[:, None, :2] + torch.einsum("nij,nkj->nki", rot, local)[..., :2]
        z = self.view.height_at(xy.reshape(-1, 2)).view(n, 4).cpu()
        ring = self.view.height_at((xy[:, :, None, :] + _RING).reshape(-1, 2)).view(n, 4, 8).cpu()
        valid = (
            (z > self.view.floor_z_m + 1e-4) & (z >= start[:, None, 2] - cfg.gap_depth_m)
            & ((ring - z.unsqueeze(-1)).abs().amax(-1) <= FLAT_TOLERANCE_M)
        ).all(1)
        feet = torch.cat([xy, z.unsqueeze(-1)], -1)
        return start, goal, euler, feet, valid

    def sample(self, n: int) -> tuple[PhaseBatch, torch.Tensor]:
        """n initial phases (all four feet in contact, at rest) and their goals (n,3)."""
        start, goal, euler, feet, valid = self._draw(n)
        for _ in range(MAX_ROUNDS):
            bad = (~valid).nonzero().flatten()
            if bad.numel() == 0:
                break
            s2, g2, e2, f2, v2 = self._draw(int(bad.numel()))
            start[bad], goal[bad], euler[bad], feet[bad], valid[bad] = s2, g2, e2, f2, v2
        if not valid.all():
            raise RuntimeError(f"planner: no valid initial state for {int((~valid).sum())} environments")
        position = start.clone()
        position[:, 2] = feet[..., 2].mean(1) + self.cfg.nominal_base_height_m
        phase = PhaseBatch(
            euler=euler,
            position=position,
            velocity=torch.zeros(n, 3),
            feet=feet,
            contacts=torch.ones(n, 4, dtype=torch.bool),
            t_elapsed=self._uniform((n,), *self.action_cfg.t_elapsed_range_s),
            t_switch=self._uniform((n,), *self.action_cfg.t_switch_range_s),
        )
        dev = self.device
        phase = PhaseBatch(**{k: v.to(dev) for k, v in phase.__dict__.items()})
        return phase, goal.to(dev)
