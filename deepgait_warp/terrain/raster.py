"""Height raster: the terrain's top surface sampled on a regular grid.

Built straight from the box list, so it is exact on treads: a cell holds the top of the
highest box whose footprint covers the cell centre, or ``floor_z_m`` where no box does
(gaps, pits, off the terrain). Indexing is ``heights[ix, iy]`` (x index first); cell
``(ix, iy)`` has its centre at ``origin_xy + (ix + 0.5, iy + 0.5) * resolution_m``, so
``origin_xy`` is the lower-left *corner* of the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deepgait_warp.terrain.boxes import box_bounds

# Cell centres exactly on a box edge count as inside (sub-nanometre slack for rounding).
_EDGE_EPS_M = 1e-9


@dataclass
class HeightRaster:
    heights: np.ndarray          # (nx, ny) float64, metres, x index first
    origin_xy: tuple[float, float]  # lower-left corner of cell (0, 0), metres
    resolution_m: float
    floor_z_m: float             # value returned where there is no ground / off the grid

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape

    def indices(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest-cell indices (ix, iy) and an inside-the-grid mask for points (M, 2)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ix = np.floor((xy[:, 0] - self.origin_xy[0]) / self.resolution_m).astype(np.int64)
        iy = np.floor((xy[:, 1] - self.origin_xy[1]) / self.resolution_m).astype(np.int64)
        nx, ny = self.heights.shape
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        return ix, iy, inside

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Ground height (M,) at points (M, 2): the cell containing each point; floor_z_m outside."""
        ix, iy, inside = self.indices(xy)
        out = np.full(len(ix), self.floor_z_m, dtype=np.float64)
        out[inside] = self.heights[ix[inside], iy[inside]]
        return out


def rasterize_boxes(boxes: np.ndarray, bounds_xy: tuple[float, float, float, float],
                    floor_z_m: float, resolution_m: float) -> HeightRaster:
    """Top-surface raster of ``boxes`` over ``bounds_xy`` (xmin, ymin, xmax, ymax)."""
    if not resolution_m > 0:
        raise ValueError(f"resolution_m must be > 0, got {resolution_m}")
    xmin, ymin, xmax, ymax = bounds_xy
    nx = max(1, int(math.ceil((xmax - xmin) / resolution_m - 1e-9)))
    ny = max(1, int(math.ceil((ymax - ymin) / resolution_m - 1e-9)))
    heights = np.full((nx, ny), floor_z_m, dtype=np.float64)
    lo, hi = box_bounds(boxes)
    # Index range of cell centres inside [lo, hi]: centre_k = min + (k + 0.5) * res.
    i0 = np.ceil((lo[:, 0] - xmin) / resolution_m - 0.5 - _EDGE_EPS_M).astype(np.int64).clip(0, nx)
    i1 = np.floor((hi[:, 0] - xmin) / resolution_m - 0.5 + _EDGE_EPS_M).astype(np.int64).clip(-1, nx - 1)
    j0 = np.ceil((lo[:, 1] - ymin) / resolution_m - 0.5 - _EDGE_EPS_M).astype(np.int64).clip(0, ny)
    j1 = np.floor((hi[:, 1] - ymin) / resolution_m - 0.5 + _EDGE_EPS_M).astype(np.int64).clip(-1, ny - 1)
    # One slice-max per box: a few hundred boxes, each a contiguous block of cells.
    for k in range(len(lo)):
        if i1[k] >= i0[k] and j1[k] >= j0[k]:
            block = heights[i0[k]:i1[k] + 1, j0[k]:j1[k] + 1]
            np.maximum(block, hi[k, 2], out=block)
    return HeightRaster(heights=heights, origin_xy=(float(xmin), float(ymin)),
                        resolution_m=float(resolution_m), floor_z_m=float(floor_z_m))
