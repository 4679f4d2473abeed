"""Terrains: box-built generators, height rasters, robocentric heightmaps.

    from deepgait_warp.terrain import load_terrain
    terrain = load_terrain("temple_ascent", seed=3)
    terrain.boxes                    # (K, 6) [cx, cy, cz, hx, hy, hz] for box geoms
    terrain.raster(0.04).height_at(xy)
    pos, yaw = terrain.sample_standing_poses(np.random.default_rng(0), 64, region="stairs")

See docs/terrain.md for the design, parameters and conventions.
"""

from deepgait_warp.terrain.kinds import TERRAIN_KINDS, TerrainKind
from deepgait_warp.terrain.raster import HeightRaster
from deepgait_warp.terrain.scenario import (Scenario, build_terrain, list_scenarios, load_scenario,
                                            load_terrain, scenario_names)
from deepgait_warp.terrain.terrain import Terrain, make_terrain

__all__ = [
    "TERRAIN_KINDS", "TerrainKind", "HeightRaster", "Scenario", "Terrain", "build_terrain",
    "list_scenarios", "load_scenario", "load_terrain", "make_terrain", "scenario_names",
]
