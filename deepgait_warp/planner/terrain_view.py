"""What the planner needs from a terrain, as torch: ground height, robocentric heightmaps and
standing poses. Wraps a ``deepgait_warp.terrain.Terrain``.

``height_at`` is a torch re-implementation of ``HeightRaster.height_at`` (nearest cell, x index
first, ``floor_z_m`` off the grid) so that the hot path needs no numpy round trip.
"""

from __future__ import annotations

import time

import numpy as np
import torch

RASTER_RESOLUTION_M = 0.04


class TerrainView:
    """``height_at(xy (M,2)) -> (M,)``, ``heightmaps(pos (N,3), yaw (N,)) -> (N,32,32)`` relative
    to base z, ``standing_poses(rng, n, region)`` -> (positions (n,3), yaws (n,)) numpy.
    Accumulates time spent in ``heightmap_seconds`` and ``height_seconds``."""

    def __init__(self, terrain, device: str = "cpu", sampler=None):
        self.terrain = terrain
        self.device = torch.device(device)
        self.raster = terrain.raster(RASTER_RESOLUTION_M)
        if sampler is None:
            from deepgait_warp.terrain.heightmap import HeightmapSampler

            sampler = HeightmapSampler(self.raster, device=str(self.device))
        self.sampler = sampler
        self.floor_z_m = float(terrain.floor_z_m)
        self.regions = dict(getattr(terrain, "regions", {}) or {})
        r = self.raster
        self._heights = torch.as_tensor(np.asarray(r.heights), dtype=torch.float32, device=self.device)
        self._origin = torch.tensor(r.origin_xy, dtype=torch.float32, device=self.device)
        self._inv_res = 1.0 / float(r.resolution_m)
        self.heightmap_seconds = 0.0
        self.height_seconds = 0.0

    def height_at(self, xy: torch.Tensor) -> torch.Tensor:
        t0 = time.perf_counter()
        idx = torch.floor((xy.to(self.device, torch.float32) - self._origin) * self._inv_res).long()
        nx, ny = self._heights.shape
        inside = (idx[:, 0] >= 0) & (idx[:, 0] < nx) & (idx[:, 1] >= 0) & (idx[:, 1] < ny)
        ix, iy = idx[:, 0].clamp(0, nx - 1), idx[:, 1].clamp(0, ny - 1)
        out = torch.where(inside, self._heights[ix, iy], torch.full_like(ix, 0, dtype=torch.float32) + self.floor_z_m)
        self.height_seconds += time.perf_counter() - t0
        return out

    def heightmaps(self, position: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
        t0 = time.perf_counter()
        hm = self.sampler.sample(position.float(), yaw.float())
        hm = torch.as_tensor(hm).to(self.device, torch.float32)
        self.heightmap_seconds += time.perf_counter() - t0
        return hm

    def standing_poses(self, rng: np.random.Generator, n: int, region: str | None = None):
        pos, yaw = self.terrain.sample_standing_poses(rng, n, region=region or None)
        return np.asarray(pos, dtype=np.float64), np.asarray(yaw, dtype=np.float64)
