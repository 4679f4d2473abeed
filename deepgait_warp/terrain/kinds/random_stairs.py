"""Random-Stairs: a square of flat cells at random elevations (paper Sec. IV.A).

The square (``cells_per_side`` x ``cells_per_side`` cells of ``cell_size_m``, 20 x 20 m by
default, lower-left corner at the origin) rises along the +x+y diagonal: a cell's nominal
height is ``diagonal_rise_per_m`` times the distance of its centre along (1, 1)/sqrt(2),
plus uniform noise of +-``noise_m``. The step between edge-sharing neighbours is then
limited to ``max_step_m`` by iterated clamping (see ``_limit_steps``). Heights are shifted so
the lowest tread is at z = 0. Each cell is one box from ``floor_z_m`` (= -``floor_depth_m``)
up to its tread; around the square there is no ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh

from deepgait_warp.config import bounds
from deepgait_warp.errors import UserInputError
from deepgait_warp.terrain.boxes import BoxList, merge_boxes
from deepgait_warp.terrain.terrain import terrain_mesh

_STEP_TOL_M = 1e-9


@dataclass
class RandomStairsConfig:
    cell_size_m: float = field(default=1.0, metadata=bounds(0.2, 5.0))
    cells_per_side: int = field(default=20, metadata=bounds(2, 100))
    diagonal_rise_per_m: float = field(default=0.05, metadata=bounds(0.0, 0.5))
    noise_m: float = field(default=0.12, metadata=bounds(0.0, 1.0))
    max_step_m: float = field(default=0.16, metadata=bounds(0.01, 0.5))
    floor_depth_m: float = field(default=1.0, metadata=bounds(0.1, 10.0))

    def check(self, where: str) -> None:
        # The pure trend must itself satisfy the step limit, else no valid map exists.
        trend_step_m = self.diagonal_rise_per_m * self.cell_size_m / math.sqrt(2.0)
        if self.max_step_m < trend_step_m:
            raise UserInputError(
                f"{where}.max_step_m: {self.max_step_m} is below the trend's own step "
                f"{trend_step_m:.4f} m (diagonal_rise_per_m * cell_size_m / sqrt(2)); "
                f"expected a value >= {trend_step_m:.4f}")


def _violation(h: np.ndarray) -> float:
    return max(float(np.abs(np.diff(h, axis=0)).max(initial=0.0)),
               float(np.abs(np.diff(h, axis=1)).max(initial=0.0)))


def _clamp_pass(h: np.ndarray, step_m: float) -> np.ndarray:
    """Clamp each cell into [max neighbour - step, min neighbour + step] (Jacobi style)."""
    pad_hi = np.pad(h, 1, constant_values=-np.inf)
    pad_lo = np.pad(h, 1, constant_values=np.inf)
    nb_max = np.maximum.reduce([pad_hi[:-2, 1:-1], pad_hi[2:, 1:-1], pad_hi[1:-1, :-2], pad_hi[1:-1, 2:]])
    nb_min = np.minimum.reduce([pad_lo[:-2, 1:-1], pad_lo[2:, 1:-1], pad_lo[1:-1, :-2], pad_lo[1:-1, 2:]])
    lo, hi = nb_max - step_m, nb_min + step_m
    clamped = np.clip(h, np.minimum(lo, hi), np.maximum(lo, hi))
    # Where the allowed interval is empty, sit in its middle: that halves the worst step.
    return np.where(lo <= hi, clamped, 0.5 * (lo + hi))


def _limit_steps(h: np.ndarray, trend: np.ndarray, step_m: float) -> np.ndarray:
    """Heights whose neighbour steps are <= step_m, staying close to ``h``.

    Iterated clamping almost always converges; if it stalls, the noise around the trend
    is shrunk (the trend alone is valid, so this terminates).
    """
    target = step_m * (1 - 1e-6)  # a hair inside the limit so rounding cannot break it
    for _ in range(60):
        for _ in range(200):
            if _violation(h) <= step_m + _STEP_TOL_M:
                return h
            h = _clamp_pass(h, target)
        h = trend + 0.5 * (h - trend)
    return trend


def generate_random_stairs(config: RandomStairsConfig, rng: np.random.Generator) -> trimesh.Trimesh:
    n, cell = config.cells_per_side, config.cell_size_m
    centres_m = (np.arange(n) + 0.5) * cell
    along_diag_m = (centres_m[:, None] + centres_m[None, :]) / math.sqrt(2.0)  # [ix, iy]
    trend = config.diagonal_rise_per_m * along_diag_m
    h = trend + rng.uniform(-config.noise_m, config.noise_m, size=(n, n))
    h = _limit_steps(h, trend, config.max_step_m)
    h = h - h.min()
    floor_z_m = -config.floor_depth_m
    boxes = BoxList()
    for ix in range(n):
        for iy in range(n):
            boxes.add(ix * cell, (ix + 1) * cell, iy * cell, (iy + 1) * cell, floor_z_m, float(h[ix, iy]))
    side = n * cell
    rect = (0.0, 0.0, side, side)
    return terrain_mesh(merge_boxes(boxes.array()), floor_z_m=floor_z_m, bounds_xy=rect,
                        regions={"stairs": [rect]})


def cell_heights(mesh_or_terrain, config: RandomStairsConfig) -> np.ndarray:
    """(n, n) tread heights [ix, iy], read back from the raster at the cell centres."""
    raster = mesh_or_terrain.raster(0.04)
    c = (np.arange(config.cells_per_side) + 0.5) * config.cell_size_m
    xx, yy = np.meshgrid(c, c, indexing="ij")
    return raster.height_at(np.stack([xx.ravel(), yy.ravel()], 1)).reshape(xx.shape)
