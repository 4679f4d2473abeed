"""Flat-World: a plane at z = 0 (paper Sec. IV.A, the baseline terrain).

Physics may replace it by a ground plane (``Terrain.is_plane``); the one box (top at
z = 0, ``thickness_m`` deep) is there for the raster, the preview and box-only users.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from deepgait_warp.config import bounds
from deepgait_warp.terrain.boxes import BoxList
from deepgait_warp.terrain.terrain import terrain_mesh


@dataclass
class FlatWorldConfig:
    size_x_m: float = field(default=40.0, metadata=bounds(40.0, 1000.0))
    size_y_m: float = field(default=40.0, metadata=bounds(40.0, 1000.0))
    thickness_m: float = field(default=1.0, metadata=bounds(0.05, 10.0))


def generate_flat_world(config: FlatWorldConfig, rng: np.random.Generator) -> trimesh.Trimesh:
    del rng  # nothing random on a plane; the signature matches every other kind
    hx, hy = config.size_x_m / 2, config.size_y_m / 2
    boxes = BoxList()
    boxes.add(-hx, hx, -hy, hy, -config.thickness_m, 0.0)
    rect = (-hx, -hy, hx, hy)
    return terrain_mesh(boxes.array(), floor_z_m=-config.thickness_m, bounds_xy=rect,
                        regions={"flat": [rect]}, is_plane=True)
