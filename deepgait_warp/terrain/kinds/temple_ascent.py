"""Temple-Ascent: a composite course along +x (paper Sec. IV.A).

Sections, in order, each spanning the full course width ``width_m`` (y centred on 0)
unless noted; landings between sections are flat and at the current course level:

    start landing (z = 0) | stairs up | landing | gap field | landing |
    stepping stones over a pit | landing | narrow bridge over a pit | landing |
    stairs down | goal landing (z = 0)

Stairs: ``count`` treads of ``tread_m``, each ``riser_m`` above (below) the previous; the
last tread is level with the landing that follows. Gaps: full-width slots of widths
``gaps.widths_m`` (each jittered by +-``gaps.jitter_m`` about its nominal centre) between
beams of ``gaps.beam_length_m``. Stepping stones: square stones of ``stone_size_m`` on a
grid of pitch ``spacing_m`` over a pit of ``length_m``, each jittered by +-``jitter_m`` in x
and y and +-``height_jitter_m`` in height. Bridge: ``width_m`` wide, centred on y = 0, pit
on both sides.

No ground in gaps and pits: a floor slab (the first box) has its top at
``floor_z_m = -pit_depth_m``, i.e. ``pit_depth_m`` below the lowest course level (z = 0)
and ``pit_depth_m + stairs rise`` below the gaps, stones and bridge. It extends
``apron_m`` beyond the course on every side, so a robot falling off lands on it.
Seeded variation: gap widths, stone positions and stone heights.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from deepgait_warp.config import bounds
from deepgait_warp.errors import UserInputError
from deepgait_warp.terrain.boxes import BoxList, merge_boxes
from deepgait_warp.terrain.terrain import terrain_mesh


@dataclass
class StairsConfig:
    riser_m: float = field(default=0.12, metadata=bounds(0.02, 0.25))
    tread_m: float = field(default=0.30, metadata=bounds(0.2, 1.0))
    count: int = field(default=6, metadata=bounds(1, 20))


@dataclass
class GapsConfig:
    widths_m: list[float] = field(default_factory=lambda: [0.15, 0.20, 0.25, 0.30],
                                  metadata=bounds(0.05, 0.6))
    jitter_m: float = field(default=0.02, metadata=bounds(0.0, 0.1))
    beam_length_m: float = field(default=0.6, metadata=bounds(0.2, 3.0))

    def check(self, where: str) -> None:
        if not 1 <= len(self.widths_m) <= 20:
            raise UserInputError(f"{where}.widths_m: {len(self.widths_m)} gaps; expected 1 to 20 widths")
        if min(self.widths_m) - self.jitter_m < 0.02:
            raise UserInputError(f"{where}.jitter_m: {self.jitter_m} would close a gap of "
                                 f"{min(self.widths_m)} m; expected a value <= {min(self.widths_m) - 0.02:.3f}")


@dataclass
class SteppingStonesConfig:
    length_m: float = field(default=3.0, metadata=bounds(0.5, 20.0))
    stone_size_m: float = field(default=0.30, metadata=bounds(0.1, 1.0))
    spacing_m: float = field(default=0.50, metadata=bounds(0.15, 2.0))
    jitter_m: float = field(default=0.04, metadata=bounds(0.0, 0.2))
    height_jitter_m: float = field(default=0.02, metadata=bounds(0.0, 0.1))

    def check(self, where: str) -> None:
        # Stones must stay apart (>= 2 cm) even when two neighbours jitter towards each other.
        need = self.stone_size_m + 2 * self.jitter_m + 0.02
        if self.spacing_m < need:
            raise UserInputError(f"{where}.spacing_m: {self.spacing_m} lets stones touch; "
                                 f"expected a value >= stone_size_m + 2 * jitter_m + 0.02 = {need:.3f}")
        if self.length_m < self.stone_size_m + 2 * self.jitter_m:
            raise UserInputError(f"{where}.length_m: {self.length_m} is shorter than one stone; "
                                 f"expected a value >= {self.stone_size_m + 2 * self.jitter_m:.3f}")


@dataclass
class BridgeConfig:
    length_m: float = field(default=3.0, metadata=bounds(0.5, 20.0))
    width_m: float = field(default=0.70, metadata=bounds(0.2, 5.0))


@dataclass
class TempleAscentConfig:
    width_m: float = field(default=4.0, metadata=bounds(1.0, 20.0))
    start_length_m: float = field(default=3.0, metadata=bounds(1.0, 20.0))
    landing_length_m: float = field(default=2.0, metadata=bounds(0.5, 10.0))
    goal_length_m: float = field(default=3.0, metadata=bounds(1.0, 20.0))
    pit_depth_m: float = field(default=1.0, metadata=bounds(0.3, 10.0))
    apron_m: float = field(default=1.0, metadata=bounds(0.0, 10.0))
    stairs_up: StairsConfig = field(default_factory=StairsConfig)
    gaps: GapsConfig = field(default_factory=GapsConfig)
    stepping_stones: SteppingStonesConfig = field(default_factory=SteppingStonesConfig)
    bridge: BridgeConfig = field(default_factory=BridgeConfig)
    stairs_down: StairsConfig = field(default_factory=StairsConfig)

    def check(self, where: str) -> None:
        if self.bridge.width_m > self.width_m:
            raise UserInputError(f"{where}.bridge.width_m: {self.bridge.width_m} is wider than the course; "
                                 f"expected a value <= width_m = {self.width_m}")
        if self.stepping_stones.stone_size_m + 2 * self.stepping_stones.jitter_m > self.width_m:
            raise UserInputError(f"{where}.stepping_stones.stone_size_m: stones wider than the course; "
                                 f"expected a value <= {self.width_m - 2 * self.stepping_stones.jitter_m:.3f}")
        rise_up = self.stairs_up.riser_m * self.stairs_up.count
        drop = self.stairs_down.riser_m * self.stairs_down.count
        if drop > rise_up + 1e-9:
            raise UserInputError(f"{where}.stairs_down: drops {drop:.3f} m but the stairs up rise only "
                                 f"{rise_up:.3f} m; expected riser_m * count <= {rise_up:.3f}")


def _grid_centres(length_m: float, size_m: float, pitch_m: float) -> np.ndarray:
    """Centres of as many size_m items at pitch_m as fit in [0, length_m], centred."""
    count = int(np.floor((length_m - size_m) / pitch_m + 1e-9)) + 1
    span = (count - 1) * pitch_m
    return (length_m - span) / 2 + np.arange(count) * pitch_m


def generate_temple_ascent(config: TempleAscentConfig, rng: np.random.Generator) -> trimesh.Trimesh:
    c = config
    y0, y1 = -c.width_m / 2, c.width_m / 2
    floor_z_m = -c.pit_depth_m
    boxes = BoxList()
    regions: dict[str, list[tuple[float, float, float, float]]] = {
        "start": [], "goal": [], "flat": [], "stairs": [], "gaps": [], "stepping_stones": [], "bridge": []}
    x = 0.0
    z = 0.0

    def slab(x0: float, x1: float, top_z: float, ya: float = y0, yb: float = y1) -> None:
        boxes.add(x0, x1, ya, yb, floor_z_m, top_z)

    def landing(length_m: float, *names: str, end_x: float | None = None) -> None:
        """Flat slab from x; ``end_x`` overrides the end (landings that meet a jittered gap)."""
        nonlocal x
        x1 = x + length_m if end_x is None else end_x
        slab(x, x1, z)
        for name in ("flat",) + names:
            regions[name].append((x, y0, x1, y1))
        x = x + length_m

    def stairs(cfg: StairsConfig, sign: float) -> None:
        nonlocal x, z
        x_start = x
        for _ in range(cfg.count):
            z += sign * cfg.riser_m
            slab(x, x + cfg.tread_m, z)
            x += cfg.tread_m
        regions["stairs"].append((x_start, y0, x, y1))

    landing(c.start_length_m, "start")
    stairs(c.stairs_up, +1.0)

    # Gap field: every gap's width jitters about its nominal centre, so the section's
    # length (and everything after it) does not depend on the seed.
    g = c.gaps
    nominal_w = np.asarray(g.widths_m, dtype=np.float64)
    x_field = x + c.landing_length_m
    nominal_lo = x_field + np.concatenate([[0.0], np.cumsum(nominal_w[:-1] + g.beam_length_m)])
    widths = nominal_w + rng.uniform(-g.jitter_m, g.jitter_m, size=len(nominal_w))
    centres = nominal_lo + nominal_w / 2
    gap_lo, gap_hi = centres - widths / 2, centres + widths / 2
    x_field_end = x_field + nominal_w.sum() + (len(nominal_w) - 1) * g.beam_length_m
    landing(c.landing_length_m, end_x=float(gap_lo[0]))
    for k in range(len(widths) - 1):  # beams between gaps
        slab(float(gap_hi[k]), float(gap_lo[k + 1]), z)
    regions["gaps"].append((float(gap_lo[0]), y0, float(gap_hi[-1]), y1))
    # The landing after the field starts at the last gap's jittered edge.
    x = float(gap_hi[-1])
    landing(x_field_end + c.landing_length_m - x)

    # Stepping stones over a pit.
    s = c.stepping_stones
    cx = x + _grid_centres(s.length_m, s.stone_size_m + 2 * s.jitter_m, s.spacing_m)
    cy = y0 + _grid_centres(c.width_m, s.stone_size_m + 2 * s.jitter_m, s.spacing_m)
    gx, gy = np.meshgrid(cx, cy, indexing="ij")
    jx = rng.uniform(-s.jitter_m, s.jitter_m, size=gx.shape)
    jy = rng.uniform(-s.jitter_m, s.jitter_m, size=gx.shape)
    jz = rng.uniform(-s.height_jitter_m, s.height_jitter_m, size=gx.shape)
    half = s.stone_size_m / 2
    for sx, sy, sz in zip((gx + jx).ravel(), (gy + jy).ravel(), jz.ravel()):
        boxes.add(sx - half, sx + half, sy - half, sy + half, floor_z_m, z + sz)
    regions["stepping_stones"].append((x, y0, x + s.length_m, y1))
    x += s.length_m
    landing(c.landing_length_m)

    # Narrow bridge over a pit.
    b = c.bridge
    slab(x, x + b.length_m, z, -b.width_m / 2, b.width_m / 2)
    regions["bridge"].append((x, -b.width_m / 2, x + b.length_m, b.width_m / 2))
    x += b.length_m
    landing(c.landing_length_m)

    stairs(c.stairs_down, -1.0)
    landing(c.goal_length_m, "goal")

    course = boxes.array()
    a = c.apron_m
    floor = np.array([[x / 2, 0.0, floor_z_m - 0.05, x / 2 + a, c.width_m / 2 + a, 0.05]])
    all_boxes = np.concatenate([floor, merge_boxes(course)], axis=0)
    return terrain_mesh(all_boxes, floor_z_m=floor_z_m, bounds_xy=(0.0, y0, x, y1), regions=regions)
