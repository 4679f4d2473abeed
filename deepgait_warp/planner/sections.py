"""Planner episodes by terrain section: a success *is* a crossing (the paper's Table III).

A ``Section`` is one kind of obstacle of a terrain, e.g. Temple-Ascent's ``stairs_up`` or
Random-Stairs' ``step_down``. It holds one or more ``Crossing``s: a strip of the terrain
between an entry edge and an exit edge along a world axis (x or y), walked in one direction.
An episode of the section starts on the *approach*, ``approach_m`` before the entry edge, and
its goal lies ``beyond_m`` past the exit edge. ``beyond_m`` starts above the success radius
(``episode.success_radius_m``, 0.5 m) plus a margin, so a robot can only reach the goal with its
base past the exit edge.

The table is derived from the terrain itself, never from a hand-written list of names:

* ``course`` terrains (a ``course_axis`` in ``planner.config.TERRAIN_DEFAULTS``, Temple-Ascent):
  every named region except the landings (``start``, ``goal``, ``flat``) is a section; a region
  with several rectangles (Temple-Ascent's two stairs) gets one section per rectangle, named by
  its height change along the course (``_up``, ``_down``);
* Random-Stairs: every boundary between two edge-sharing cells, walked both ways, is a crossing;
  its riser (the height change, from the raster at the cell centres) sorts it into ``step_up``,
  ``step_down`` or ``step_level`` (thresholds: a fraction of the generator's ``max_step_m``);
* Flat-World: one section ``flat``, a zero-length "crossing" of the line x = 0, so its episodes
  have the same length as every other section's approach plus beyond.

``SectionSampler`` is the env's ``EpisodeSampler`` with its start/goal pools replaced by
(start, goal) pairs of the section: attitude, feet, the feet's validity checks (no gap, no edge)
and the stand check (the LP must accept standing still) are the episode sampler's own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.planner.episodes import EpisodeSampler

# Regions that are landings, not obstacles: never a section of their own.
LANDING_REGIONS = ("start", "goal", "flat")
# Start base this far before the entry edge (m): far enough that the feet (at most ~0.45 m from
# the base along the course, for any start yaw within ±pi/4) stand on the approach.
APPROACH_M = (0.5, 0.8)
# Goal this far past the exit edge (m): with the 0.5 m success radius the base ends >= 0.4 m past
# the exit edge, i.e. with the front feet and most of the body across.
BEYOND_M = (0.9, 1.1)
# A goal's offset across the course from its start (m): the crossing runs along the axis.
MAX_LATERAL_OFFSET_M = 0.5
# Starts and goals keep this distance from a crossing's side edges (m), inside its lateral span.
LATERAL_MARGIN_M = 0.3
# Candidate poses per pool: about 2 * MAX_POOL_PAIRS over all crossings of a section, at least
# MIN_CANDIDATES_PER_CROSSING each (the standing check keeps the valid ones).
MAX_POOL_PAIRS = 8192
MIN_CANDIDATES_PER_CROSSING = 16


@dataclass(frozen=True)
class Crossing:
    """A strip crossed along world ``axis`` (0 = x, 1 = y) in ``direction`` (+1 or -1)."""

    axis: int
    direction: int
    entry_m: float                      # coordinate along the axis of the edge walked in over
    exit_m: float                       # ... and of the edge walked out over
    lateral_m: tuple[float, float]      # span across the axis (m)

    @property
    def length_m(self) -> float:
        return abs(self.exit_m - self.entry_m)

    @property
    def episode_lateral_m(self) -> tuple[float, float]:
        """Span across the axis (m) where its episodes start and end: ``lateral_m`` less
        ``LATERAL_MARGIN_M`` each side; for a strip narrower than that (a bridge), its middle line."""
        lo, hi = self.lateral_m[0] + LATERAL_MARGIN_M, self.lateral_m[1] - LATERAL_MARGIN_M
        if hi <= lo:
            lo = hi = 0.5 * (self.lateral_m[0] + self.lateral_m[1])
        return lo, hi


@dataclass(frozen=True)
class Section:
    name: str
    region: str                         # the Terrain.regions key the crossings come from
    crossings: tuple[Crossing, ...]
    approach_m: tuple[float, float] = APPROACH_M
    beyond_m: tuple[float, float] = BEYOND_M

    def episode_span_m(self, c: Crossing) -> tuple[float, float]:
        """(from, to) along ``c``'s axis (m, from < to) from its episodes' farthest start before the
        entry edge to their farthest goal past the exit edge."""
        start = c.entry_m - c.direction * self.approach_m[1]
        goal = c.exit_m + c.direction * self.beyond_m[1]
        return min(start, goal), max(start, goal)

    def longest_episode_m(self) -> float:
        """Upper bound of a start-to-goal distance (m): sets the section's phase budget."""
        along = self.approach_m[1] + max(c.length_m for c in self.crossings) + self.beyond_m[1]
        return math.hypot(along, MAX_LATERAL_OFFSET_M)


# --- the table -----------------------------------------------------------------------------
def _rect_crossing(rect, axis: int) -> Crossing:
    lo, hi = (rect[0], rect[2]) if axis == 0 else (rect[1], rect[3])
    lat = (rect[1], rect[3]) if axis == 0 else (rect[0], rect[2])
    return Crossing(axis=axis, direction=+1, entry_m=float(lo), exit_m=float(hi), lateral_m=(float(lat[0]), float(lat[1])))


# Ground probes this far outside a section's edges (m) tell a way up from a way down: on the
# landings, clear of the first and last tread.
PROBE_OFFSET_M = 0.3
# A height change below this (m) is level ground.
LEVEL_TOLERANCE_M = 0.01


def _height_change_m(terrain, c: Crossing) -> float:
    """Ground height just past the exit minus just before the entry, at the middle of the span."""
    mid = 0.5 * (c.lateral_m[0] + c.lateral_m[1])
    pts = []
    for along in (c.entry_m - c.direction * PROBE_OFFSET_M, c.exit_m + c.direction * PROBE_OFFSET_M):
        pts.append((along, mid) if c.axis == 0 else (mid, along))
    z = terrain.raster(0.04).height_at(np.asarray(pts))
    return float(z[1] - z[0])


def course_sections(terrain, course_axis: str) -> list[Section]:
    axis = "xy".index(course_axis)
    out = []
    for region, rects in terrain.regions.items():
        if region in LANDING_REGIONS or not rects:
            continue
        crossings = sorted((_rect_crossing(r, axis) for r in rects), key=lambda c: c.entry_m)
        for k, c in enumerate(crossings):
            name = region
            if len(crossings) > 1:
                rise = _height_change_m(terrain, c)
                name = f"{region}_{'up' if rise > LEVEL_TOLERANCE_M else 'down' if rise < -LEVEL_TOLERANCE_M else k}"
            out.append(Section(name=name, region=region, crossings=(c,)))
    return out


# Random-Stairs risers: a "step" rises or falls by at least half the generator's largest step; a
# "level" crossing changes by at most a quarter of it (the risers in between belong to neither).
STEP_SHARE_OF_MAX = 0.5
LEVEL_SHARE_OF_MAX = 0.25


def random_stairs_sections(terrain) -> list[Section]:
    from deepgait_warp.terrain.kinds.random_stairs import cell_heights

    cfg = terrain.config
    size, n = cfg.cell_size_m, cfg.cells_per_side
    h = cell_heights(terrain, cfg)                                  # [ix, iy]
    region = "stairs"
    x0, y0 = terrain.regions[region][0][:2]
    groups: dict[str, list[Crossing]] = {"step_up": [], "step_down": [], "step_level": []}
    for axis in (0, 1):
        for i in range(n - 1):               # boundary between cell i and i+1 along the axis
            boundary = (x0 if axis == 0 else y0) + (i + 1) * size
            for j in range(n):               # the cell row across the axis
                lat0 = (y0 if axis == 0 else x0) + j * size
                a, b = ((i, j), (i + 1, j)) if axis == 0 else ((j, i), (j, i + 1))
                for direction, (src, dst) in ((+1, (a, b)), (-1, (b, a))):
                    riser = float(h[dst] - h[src])
                    if riser >= STEP_SHARE_OF_MAX * cfg.max_step_m:
                        kind = "step_up"
                    elif riser <= -STEP_SHARE_OF_MAX * cfg.max_step_m:
                        kind = "step_down"
                    elif abs(riser) <= LEVEL_SHARE_OF_MAX * cfg.max_step_m:
                        kind = "step_level"
                    else:
                        continue
                    groups[kind].append(Crossing(axis, direction, boundary, boundary, (lat0, lat0 + size)))
    # Goals stay on the cell past the boundary (beyond_m below one cell) and starts on the one before it.
    beyond = (min(BEYOND_M[0], 0.8 * size), min(BEYOND_M[1], 0.95 * size))
    return [Section(name, region, tuple(c), beyond_m=beyond) for name, c in groups.items() if c]


def flat_sections(terrain) -> list[Section]:
    region = "flat"
    xmin, ymin, xmax, ymax = terrain.regions[region][0]
    mid_x, mid_y = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    # Across the middle of the plane, laterally over the central 10 m.
    return [Section("flat", region, (Crossing(0, +1, mid_x, mid_x, (mid_y - 5.0, mid_y + 5.0)),))]


def terrain_sections(terrain) -> dict[str, Section]:
    """Section name -> Section for a Terrain (chosen by its kind)."""
    from deepgait_warp.planner.config import TERRAIN_DEFAULTS

    axis = TERRAIN_DEFAULTS.get(terrain.kind, {}).get("episode", {}).get("course_axis", "")
    if axis:
        sections = course_sections(terrain, axis)
    elif terrain.kind == "random_stairs":
        sections = random_stairs_sections(terrain)
    else:
        sections = flat_sections(terrain)
    return {s.name: s for s in sections}


def select_sections(terrain, choice: str) -> list[Section]:
    """``choice`` = a section name or "all"; an unknown name raises a one-line UserInputError."""
    table = terrain_sections(terrain)
    if choice == "all":
        return list(table.values())
    if choice not in table:
        raise UserInputError(f"--section: unknown section {choice!r} on {terrain.name}; "
                             f"expected one of {', '.join(table)} or all")
    return [table[choice]]


def phases_for_walk(walk_m, max_phases: int, goal_distance_range_m, success_radius_m: float):
    """Phases allowed for a walk of ``walk_m``: the training episodes' allowance per metre to walk
    (``max_phases`` for the longest training goal, less the success radius), never below ``max_phases``.
    ``walk_m`` a float (an int back) or a tensor of walks (a long tensor back)."""
    train_walk_m = max(goal_distance_range_m[1] - success_radius_m, 0.1)
    if isinstance(walk_m, torch.Tensor):
        # in float64, as the scalar rule computes
        return torch.ceil(max_phases * walk_m.double() / train_walk_m).long().clamp_min(max_phases)
    return max(max_phases, math.ceil(max_phases * walk_m / train_walk_m))


def phase_budget(section: Section, max_phases: int, goal_distance_range_m, success_radius_m: float) -> int:
    """Phases allowed for the section's episodes: ``phases_for_walk`` of the section's longest
    episode, less the success radius."""
    return phases_for_walk(section.longest_episode_m() - success_radius_m, max_phases, goal_distance_range_m,
                           success_radius_m)


def with_phase_budget(cfg, section: Section):
    """The env config ``cfg`` (a PlannerEnvConfig) with the section's phase budget as its
    episodes' ``max_phases``."""
    import dataclasses

    ep = cfg.episode
    budget = phase_budget(section, ep.max_phases, ep.goal_distance_range_m, ep.success_radius_m)
    return dataclasses.replace(cfg, episode=dataclasses.replace(ep, max_phases=budget))


# --- sampling ------------------------------------------------------------------------------
def _strip_rects(c: Crossing, near_far_m, before: bool) -> np.ndarray:
    """(4,) xy rect (xmin, ymin, xmax, ymax) of base positions ``near_far_m`` before the entry / past the exit edge."""
    near, far = near_far_m
    if before:
        a, b = c.entry_m - c.direction * far, c.entry_m - c.direction * near
    else:
        a, b = c.exit_m + c.direction * near, c.exit_m + c.direction * far
    lo, hi = min(a, b), max(a, b)
    l0, l1 = c.episode_lateral_m
    return np.array([lo, l0, hi, l1] if c.axis == 0 else [l0, lo, l1, hi], dtype=np.float64)


def _standing_in(terrain, rng, rects: np.ndarray, m: int):
    """For each rect (K, 4): m uniform candidates (K*m, 2), their validity and ground z."""
    from deepgait_warp.terrain.standing import check_standing

    k = len(rects)
    u = rng.random((k, m, 2))
    xy = rects[:, None, :2] + u * (rects[:, None, 2:] - rects[:, None, :2])
    xy = xy.reshape(-1, 2)
    valid, z = check_standing(terrain, xy, rng.uniform(-np.pi, np.pi, size=len(xy)))
    return xy, valid, z


def section_pairs(terrain, section: Section, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(start, goal) pools (P, 3) each = (x, y, ground z), row i a pair of the same crossing.

    Starts and goals are valid standing poses (``terrain.standing``) on the approach and beyond
    the exit; a goal is paired with a start of its crossing at most ``MAX_LATERAL_OFFSET_M``
    across the axis from it. Raises a one-line UserInputError when no pair can be drawn."""
    cs = section.crossings
    m = max(MIN_CANDIDATES_PER_CROSSING, (2 * MAX_POOL_PAIRS) // len(cs))
    s_xy, s_ok, s_z = _standing_in(terrain, rng, np.stack([_strip_rects(c, section.approach_m, True) for c in cs]), m)
    g_xy, g_ok, g_z = _standing_in(terrain, rng, np.stack([_strip_rects(c, section.beyond_m, False) for c in cs]), m)
    starts, goals = [], []
    for k, c in enumerate(cs):
        rows = slice(k * m, (k + 1) * m)
        si, gi = np.flatnonzero(s_ok[rows]), np.flatnonzero(g_ok[rows])
        if len(si) == 0 or len(gi) == 0:
            continue
        # Each start gets a goal drawn uniformly among the goals within the lateral offset: goals
        # sorted across the axis, a random index inside each start's window of them.
        lat = 1 - c.axis
        gi = gi[np.argsort(g_xy[rows][gi, lat])]
        g_lat, s_lat = g_xy[rows][gi, lat], s_xy[rows][si, lat]
        lo = np.searchsorted(g_lat, s_lat - MAX_LATERAL_OFFSET_M, side="left")
        hi = np.searchsorted(g_lat, s_lat + MAX_LATERAL_OFFSET_M, side="right")
        offset = (rng.random(len(si)) * (hi - lo)).astype(np.int64)          # in [0, hi - lo)
        keep = hi > lo
        pick, si = gi[(lo + offset)[keep]], si[keep]
        starts.append(np.column_stack([s_xy[rows][si], s_z[rows][si]]))
        goals.append(np.column_stack([g_xy[rows][pick], g_z[rows][pick]]))
    if not starts:
        raise UserInputError(f"section {section.name!r} on {terrain.name}: no valid standing start on its "
                             f"approach (or goal beyond it) could be drawn; expected standing room on both sides")
    start, goal = np.concatenate(starts), np.concatenate(goals)
    if len(start) > MAX_POOL_PAIRS:
        idx = rng.choice(len(start), MAX_POOL_PAIRS, replace=False)
        start, goal = start[idx], goal[idx]
    return start, goal


class SectionSampler(EpisodeSampler):
    """The episode sampler drawing (start, goal) pairs of one section (see module docstring)."""

    def __init__(self, view, cfg, action_cfg, seed: int, section: Section, device="cpu", stand_check=None):
        self.section = section
        super().__init__(view, cfg, action_cfg, seed, device, stand_check)

    def _build_pools(self) -> None:
        # (start, goal) pairs of the section only: no region pools, no training curriculum.
        start, goal = section_pairs(self.view.terrain, self.section, self.rng)
        self.start_pool = torch.as_tensor(start, dtype=torch.float32)
        self.goal_pool = torch.as_tensor(goal, dtype=torch.float32)
        self.focus_pool = None

    def pick_starts_and_goals(self, n: int):
        pick = torch.randint(len(self.start_pool), (n,), generator=self.gen)
        return self.start_pool[pick], self.goal_pool[pick]

    def sample(self, n: int):
        try:
            return super().sample(n)
        except RuntimeError as exc:
            raise UserInputError(f"section {self.section.name!r}: {exc} (starts on its approach)") from None
