"""The ``Terrain`` object: what every other part of the project codes against.

A terrain is a list of axis-aligned boxes (see ``boxes.py``) plus the facts needed to use
it: the pit/gap floor height, the xy extent, and named regions. The mesh, height raster
and standing-pose sampler are all derived from the boxes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from deepgait_warp.terrain.boxes import mesh_from_boxes
from deepgait_warp.terrain.raster import HeightRaster, rasterize_boxes

Rect = tuple[float, float, float, float]  # (xmin, ymin, xmax, ymax), metres


@dataclass
class Terrain:
    name: str
    kind: str
    config: Any                    # the resolved config dataclass of the kind
    seed: int
    mesh: trimesh.Trimesh
    boxes: np.ndarray              # (K, 6) float64 [cx, cy, cz, hx, hy, hz], world frame
    is_plane: bool                 # True: physics may use a ground plane at z = 0 instead
    floor_z_m: float               # pit/gap bottom; raster value where there is no ground
    bounds_xy: Rect                # extent of the course (raster covers exactly this)
    regions: dict[str, list[Rect]]
    _rasters: dict[float, HeightRaster] = field(default_factory=dict, repr=False, compare=False)

    def raster(self, resolution_m: float = 0.04) -> HeightRaster:
        """Height raster over ``bounds_xy`` (cached per resolution)."""
        key = round(float(resolution_m), 9)
        if key not in self._rasters:
            self._rasters[key] = rasterize_boxes(self.boxes, self.bounds_xy, self.floor_z_m, key)
        return self._rasters[key]

    def sample_standing_poses(self, rng: np.random.Generator, n: int, region: str | None = None
                              ) -> tuple[np.ndarray, np.ndarray]:
        """n poses (positions (n, 3) = x, y, ground z; yaws (n,) rad); rules in standing.py."""
        from deepgait_warp.terrain.standing import sample_standing_poses

        return sample_standing_poses(self, rng, n, region=region)


def terrain_mesh(boxes: np.ndarray, *, floor_z_m: float, bounds_xy: Rect,
                 regions: dict[str, list[Rect]], is_plane: bool = False) -> trimesh.Trimesh:
    """What a generator returns: the box mesh with boxes/regions/floor/bounds in metadata."""
    # Rounded to 1e-9 m so float noise from summing section lengths does not leak out.
    boxes = np.round(np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 6), 9)
    mesh = mesh_from_boxes(boxes)
    mesh.metadata.update({
        "boxes": boxes.copy(),
        "regions": {k: [tuple(round(float(v), 9) for v in r) for r in rs] for k, rs in regions.items()},
        "floor_z_m": float(floor_z_m),
        "bounds_xy": tuple(round(float(v), 9) for v in bounds_xy),
        "is_plane": bool(is_plane),
    })
    return mesh


def terrain_from_mesh(mesh: trimesh.Trimesh, *, name: str, kind: str, config: Any, seed: int) -> Terrain:
    """Wrap a generator's mesh (see ``terrain_mesh``) into a Terrain."""
    md = mesh.metadata
    mesh.metadata.update({"name": name, "kind": kind, "seed": int(seed)})
    return Terrain(name=name, kind=kind, config=config, seed=int(seed), mesh=mesh,
                   boxes=np.asarray(md["boxes"], dtype=np.float64), is_plane=md["is_plane"],
                   floor_z_m=md["floor_z_m"], bounds_xy=md["bounds_xy"], regions=md["regions"])


def make_terrain(boxes: np.ndarray, *, floor_z_m: float, bounds_xy: Rect,
                 regions: dict[str, list[Rect]] | None = None, is_plane: bool = False,
                 name: str = "custom", kind: str = "custom", config: Any = None, seed: int = 0) -> Terrain:
    """A Terrain straight from a box array (tests, hand-made courses)."""
    mesh = terrain_mesh(boxes, floor_z_m=floor_z_m, bounds_xy=bounds_xy, regions=regions or {},
                        is_plane=is_plane)
    return terrain_from_mesh(mesh, name=name, kind=kind, config=config, seed=seed)
