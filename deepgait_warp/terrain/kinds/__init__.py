"""Registry of terrain kinds: name -> (config dataclass, generator).

Each generator is ``(config, rng: np.random.Generator) -> trimesh.Trimesh`` (Isaac Lab
style); the mesh carries ``boxes``, ``regions``, ``floor_z_m``, ``bounds_xy`` and
``is_plane`` in its metadata (see ``deepgait_warp.terrain.terrain.terrain_mesh``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import trimesh

from deepgait_warp.terrain.kinds.flat_world import FlatWorldConfig, generate_flat_world
from deepgait_warp.terrain.kinds.random_stairs import RandomStairsConfig, generate_random_stairs
from deepgait_warp.terrain.kinds.temple_ascent import TempleAscentConfig, generate_temple_ascent


@dataclass(frozen=True)
class TerrainKind:
    name: str
    config_cls: type
    generate: Callable[[object, np.random.Generator], trimesh.Trimesh]
    description: str


TERRAIN_KINDS: dict[str, TerrainKind] = {
    k.name: k for k in (
        TerrainKind("flat_world", FlatWorldConfig, generate_flat_world,
                    "a plane at z = 0, 40 x 40 m"),
        TerrainKind("random_stairs", RandomStairsConfig, generate_random_stairs,
                    "20 x 20 m of 1 x 1 m cells at random heights, rising along the diagonal"),
        TerrainKind("temple_ascent", TempleAscentConfig, generate_temple_ascent,
                    "course along +x: stairs up, gaps, stepping stones, bridge, stairs down"),
    )
}
