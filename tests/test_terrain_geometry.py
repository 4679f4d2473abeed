"""Geometry of the terrain kinds: flat world, random stairs, temple ascent."""

import math

import numpy as np
import pytest

from deepgait_warp.config import from_dict
from deepgait_warp.errors import UserInputError
from deepgait_warp.terrain import TERRAIN_KINDS, Terrain, load_terrain, make_terrain
from deepgait_warp.terrain.boxes import box_bounds, merge_boxes, mesh_from_boxes
from deepgait_warp.terrain.kinds.random_stairs import RandomStairsConfig
from deepgait_warp.terrain.scenario import build_terrain, scenario_names, Scenario

TOL = 1e-9


def _terrain(kind, seed=0, **params):
    cls = TERRAIN_KINDS[kind].config_cls
    return build_terrain(Scenario(kind, kind, seed, "", from_dict(cls, params)))


def _course_boxes(t):
    """Boxes except the pit-floor slab (top at floor_z_m)."""
    lo, hi = box_bounds(t.boxes)
    return lo[hi[:, 2] > t.floor_z_m + TOL], hi[hi[:, 2] > t.floor_z_m + TOL]


def _top_box_at(t, x, y):
    lo, hi = box_bounds(t.boxes)
    cover = (lo[:, 0] <= x) & (x <= hi[:, 0]) & (lo[:, 1] <= y) & (y <= hi[:, 1])
    k = np.flatnonzero(cover)[np.argmax(hi[cover, 2])]
    return lo[k], hi[k]


# ---------------------------------------------------------------- common to all kinds


@pytest.mark.parametrize("name", scenario_names())
def test_terrain_api_and_mesh(name):
    t = load_terrain(name)
    assert isinstance(t, Terrain) and t.name == name and t.kind == name and t.seed == 0
    assert t.boxes.dtype == np.float64 and t.boxes.ndim == 2 and t.boxes.shape[1] == 6
    assert (t.boxes[:, 3:] > 0).all()
    assert len(t.bounds_xy) == 4 and all(isinstance(r, tuple) and len(r) == 4 for rs in t.regions.values() for r in rs)
    np.testing.assert_array_equal(t.mesh.metadata["boxes"], t.boxes)
    assert t.mesh.metadata["regions"] == t.regions and t.mesh.metadata["floor_z_m"] == t.floor_z_m
    assert len(t.mesh.faces) == 12 * len(t.boxes)
    n = t.mesh.face_normals
    # Every face is axis-aligned: vertical walls (n_z = 0) or flat treads / bottoms (n = +-z).
    axis = np.isclose(np.abs(n), 1.0, atol=1e-9).sum(axis=1)
    assert (axis == 1).all()
    assert (np.isclose(n[:, 2], 1.0).sum()) == 2 * len(t.boxes)
    # Treads: every upward face lies at the top of its box.
    top_faces = t.mesh.triangles[np.isclose(n[:, 2], 1.0)]
    assert np.allclose(top_faces[:, :, 2], np.repeat(t.boxes[:, 2] + t.boxes[:, 5], 2)[:, None])
    # The raster is exact on treads and floor_z_m elsewhere; it covers bounds_xy.
    r = t.raster()
    assert r.heights.shape == (math.ceil((t.bounds_xy[2] - t.bounds_xy[0]) / 0.04 - 1e-9),
                               math.ceil((t.bounds_xy[3] - t.bounds_xy[1]) / 0.04 - 1e-9))
    assert r.heights.min() >= t.floor_z_m
    assert t.raster() is r  # cached


def test_merge_boxes_joins_flat_neighbours_only():
    a = np.array([[0.5, 0.5, -0.5, 0.5, 0.5, 0.5], [1.5, 0.5, -0.5, 0.5, 0.5, 0.5],
                  [2.5, 0.5, -0.4, 0.5, 0.5, 0.6], [0.5, 1.5, -0.5, 0.5, 0.5, 0.5]])
    m = merge_boxes(a)
    lo, hi = box_bounds(m)
    assert len(m) == 3  # first two join along x, the third is taller, the fourth has another y
    assert any(np.allclose([*lo[k], *hi[k]], [0, 0, -1, 2, 1, 0]) for k in range(3))
    assert len(mesh_from_boxes(m).faces) == 36


# ---------------------------------------------------------------- flat world


def test_flat_world_is_a_big_plane():
    t = load_terrain("flat_world")
    assert t.is_plane and len(t.boxes) == 1
    xmin, ymin, xmax, ymax = t.bounds_xy
    assert xmax - xmin >= 40 and ymax - ymin >= 40
    assert t.boxes[0, 2] + t.boxes[0, 5] == 0.0
    assert (t.raster().heights == 0.0).all()
    with pytest.raises(UserInputError, match="size_x_m"):
        _terrain("flat_world", size_x_m=10.0)


# ---------------------------------------------------------------- random stairs


def _cell_grid(t, cfg):
    lo, hi = _course_boxes(t)
    n = cfg.cells_per_side
    h = np.full((n, n), np.nan)
    for l, u in zip(lo, hi):
        for ix in range(int(round(l[0] / cfg.cell_size_m)), int(round(u[0] / cfg.cell_size_m))):
            for iy in range(int(round(l[1] / cfg.cell_size_m)), int(round(u[1] / cfg.cell_size_m))):
                h[ix, iy] = u[2]
    return h, lo, hi


def test_random_stairs_cells_steps_and_trend():
    t = load_terrain("random_stairs")
    cfg = t.config
    assert not t.is_plane
    assert t.bounds_xy == (0.0, 0.0, 20.0, 20.0)
    h, lo, hi = _cell_grid(t, cfg)
    assert not np.isnan(h).any()
    # Cells are 1 x 1 m (boxes only merge whole cells), on a 1 m grid, each reaching the floor.
    assert np.allclose(np.round(lo[:, :2]), lo[:, :2]) and np.allclose(np.round(hi[:, :2]), hi[:, :2])
    assert np.allclose(lo[:, 2], t.floor_z_m)
    assert np.isclose(h.min(), 0.0)
    # Step limit between edge neighbours.
    steps = np.concatenate([np.abs(np.diff(h, axis=0)).ravel(), np.abs(np.diff(h, axis=1)).ravel()])
    assert steps.max() <= cfg.max_step_m + 1e-9
    assert steps.max() > 0.5 * cfg.max_step_m  # not trivially flat
    # Diagonal trend: least-squares plane slope along x and y ~ rise / sqrt(2).
    c = np.arange(20) + 0.5
    xx, yy = np.meshgrid(c, c, indexing="ij")
    A = np.stack([np.ones(400), xx.ravel(), yy.ravel()], axis=1)
    _, bx, by = np.linalg.lstsq(A, h.ravel(), rcond=None)[0]
    expect = cfg.diagonal_rise_per_m / math.sqrt(2)
    assert 0.7 * expect < bx < 1.3 * expect and 0.7 * expect < by < 1.3 * expect
    # Cell tread flatness in the raster: every 4 cm cell of a 1 m cell has the same height.
    r = t.raster()
    blocks = r.heights.reshape(20, 25, 20, 25)
    assert (blocks.max(axis=(1, 3)) - blocks.min(axis=(1, 3)) == 0).all()
    np.testing.assert_allclose(blocks[:, 0, :, 0], h, atol=0)


def test_random_stairs_step_limit_holds_under_heavy_noise():
    t = _terrain("random_stairs", seed=5, cells_per_side=12, noise_m=0.8, max_step_m=0.05,
                 diagonal_rise_per_m=0.05)
    h, _, _ = _cell_grid(t, t.config)
    assert max(np.abs(np.diff(h, axis=0)).max(), np.abs(np.diff(h, axis=1)).max()) <= 0.05 + 1e-9


def test_random_stairs_without_noise_is_the_trend():
    t = _terrain("random_stairs", noise_m=0.0, cells_per_side=6, diagonal_rise_per_m=0.1)
    h, _, _ = _cell_grid(t, t.config)
    c = np.arange(6) + 0.5
    expect = 0.1 * (c[:, None] + c[None, :]) / math.sqrt(2)
    np.testing.assert_allclose(h, expect - expect.min(), atol=1e-9)


def test_random_stairs_rejects_impossible_step_limit():
    with pytest.raises(UserInputError, match="max_step_m"):
        from_dict(RandomStairsConfig, {"diagonal_rise_per_m": 0.4, "max_step_m": 0.1}, "rs")


# ---------------------------------------------------------------- temple ascent


@pytest.fixture(scope="module")
def temple():
    return load_terrain("temple_ascent")


def test_temple_regions_and_floor(temple):
    t = temple
    for name in ("stairs", "gaps", "stepping_stones", "bridge", "flat", "start", "goal"):
        assert t.regions[name], name
    assert len(t.regions["stairs"]) == 2
    # Sections are ordered along +x and the course starts and ends at z = 0.
    xs = [t.regions[n][0][0] for n in ("start", "gaps", "stepping_stones", "bridge", "goal")]
    assert xs == sorted(xs) and xs[0] == 0.0
    r = t.raster()
    assert np.isclose(r.height_at(np.array([[1.0, 0.0]]))[0], 0.0)
    goal = t.regions["goal"][0]
    assert np.isclose(r.height_at(np.array([[(goal[0] + goal[2]) / 2, 0.0]]))[0], 0.0)
    # The pit floor is pit_depth_m below the lowest course level and far below the gap level.
    assert t.floor_z_m == -t.config.pit_depth_m <= -1.0
    assert len(t.boxes) <= 80  # flat neighbours merged


def test_temple_stairs_riser_and_tread(temple):
    t, c = temple, temple.config
    up, down = t.regions["stairs"]
    for (x0, _, x1, _), cfg, sign, z0 in ((up, c.stairs_up, 1, 0.0),
                                          (down, c.stairs_down, -1, c.stairs_up.riser_m * c.stairs_up.count)):
        assert np.isclose(x1 - x0, cfg.count * cfg.tread_m)
        for k in range(cfg.count):
            xm = x0 + (k + 0.5) * cfg.tread_m
            lo, hi = _top_box_at(t, xm, 0.0)
            assert np.isclose(hi[2], z0 + sign * (k + 1) * cfg.riser_m, atol=TOL)
            # Each tread starts at its riser (vertical face at x0 + k * tread) and is a tread long.
            assert np.isclose(lo[0], x0 + k * cfg.tread_m, atol=TOL) or sign < 0
            assert hi[0] - lo[0] >= cfg.tread_m - TOL
            assert np.isclose(lo[1], -c.width_m / 2) and np.isclose(hi[1], c.width_m / 2)
        # The step before the first tread is exactly one riser.
        _, before = _top_box_at(t, x0 - 0.01, 0.0)
        assert np.isclose(before[2], z0, atol=TOL)


def _free_intervals(t, y, x0, x1):
    """x intervals on the line y where no course box stands (gaps, pits)."""
    lo, hi = _course_boxes(t)
    on = (lo[:, 1] <= y) & (y <= hi[:, 1]) & (hi[:, 0] > x0) & (lo[:, 0] < x1)
    iv = sorted(zip(lo[on, 0], hi[on, 0]))
    free, cur = [], x0
    for a, b in iv:
        if a > cur + TOL:
            free.append((cur, a))
        cur = max(cur, b)
    if cur < x1 - TOL:
        free.append((cur, x1))
    return free


def test_temple_gaps_widths_and_depth(temple):
    t, g = temple, temple.config.gaps
    x0, y0, x1, y1 = t.regions["gaps"][0]
    level = t.config.stairs_up.riser_m * t.config.stairs_up.count
    for y in (y0 + 0.01, 0.0, y1 - 0.01):  # gaps run across the full width
        free = _free_intervals(t, y, x0 - 0.5, x1 + 0.5)
        widths = np.array([b - a for a, b in free])
        assert len(widths) == len(g.widths_m)
        assert (np.abs(widths - np.array(g.widths_m)) <= g.jitter_m + TOL).all()
    # Beams between gaps are at the course level; gap bottoms are the pit floor, >= 1 m below.
    r = t.raster()
    for a, b in free:
        assert r.height_at(np.array([[(a + b) / 2, 0.0]]))[0] == t.floor_z_m
        assert level - t.floor_z_m >= 1.0
    assert np.isclose(r.height_at(np.array([[(free[0][1] + free[1][0]) / 2, 0.0]]))[0], level)


def test_temple_gap_widths_vary_with_seed():
    a = load_terrain("temple_ascent", seed=0)
    b = load_terrain("temple_ascent", seed=1)
    wa = [q - p for p, q in _free_intervals(a, 0.0, *a.regions["gaps"][0][::2])]
    wb = [q - p for p, q in _free_intervals(b, 0.0, *b.regions["gaps"][0][::2])]
    assert not np.allclose(wa, wb)
    assert a.regions["bridge"] == b.regions["bridge"]  # the layout does not move with the seed


def test_temple_stepping_stones_size_spacing(temple):
    t, s = temple, temple.config.stepping_stones
    x0, y0, x1, y1 = t.regions["stepping_stones"][0]
    lo, hi = _course_boxes(t)
    inside = (lo[:, 0] >= x0 - TOL) & (hi[:, 0] <= x1 + TOL)
    slo, shi = lo[inside], hi[inside]
    assert len(slo) >= 20
    size = shi[:, :2] - slo[:, :2]
    assert np.allclose(size, s.stone_size_m)
    level = t.config.stairs_up.riser_m * t.config.stairs_up.count
    assert (np.abs(shi[:, 2] - level) <= s.height_jitter_m + TOL).all()
    centres = (slo[:, :2] + shi[:, :2]) / 2
    d = np.linalg.norm(centres[:, None] - centres[None], axis=-1) + np.eye(len(centres)) * 1e9
    nearest = d.min(axis=1)
    assert (np.abs(nearest - s.spacing_m) <= 2 * math.sqrt(2) * s.jitter_m + TOL).all()
    # Stones never touch: clearance along at least one axis >= 2 cm.
    gap_x = np.abs(centres[:, None, 0] - centres[None, :, 0]) - s.stone_size_m
    gap_y = np.abs(centres[:, None, 1] - centres[None, :, 1]) - s.stone_size_m
    clear = np.maximum(gap_x, gap_y) + np.eye(len(centres)) * 1e9
    assert clear.min() >= 0.02 - TOL
    # Between the stones: the pit floor.
    r = t.raster()
    between = np.array([[c[0] + s.spacing_m / 2, c[1]] for c in centres if c[0] + s.spacing_m / 2 < x1 - 0.3])
    hb = r.height_at(between)
    assert (hb == t.floor_z_m).mean() > 0.9


def test_temple_bridge_is_narrow_with_pits(temple):
    t = temple
    x0, y0, x1, y1 = t.regions["bridge"][0]
    assert np.isclose(y1 - y0, t.config.bridge.width_m)
    r = t.raster()
    xm = (x0 + x1) / 2
    level = t.config.stairs_up.riser_m * t.config.stairs_up.count
    on = r.height_at(np.array([[xm, 0.0], [xm, y0 + 0.03], [xm, y1 - 0.03]]))
    off = r.height_at(np.array([[xm, y0 - 0.05], [xm, y1 + 0.05], [xm, -1.9], [xm, 1.9]]))
    assert np.allclose(on, level) and (off == t.floor_z_m).all()


@pytest.mark.parametrize("params, field", [
    ({"bridge": {"width_m": 9.0}}, "bridge.width_m"),
    ({"stepping_stones": {"spacing_m": 0.31}}, "spacing_m"),
    ({"gaps": {"widths_m": [0.1, 0.9]}}, "widths_m[1]"),
    ({"stairs_down": {"count": 9}}, "stairs_down"),
    ({"stairs_up": {"riser_m": 0.5}}, "riser_m"),
])
def test_temple_config_validation(params, field):
    with pytest.raises(UserInputError, match=field.replace("[", r"\[").replace("]", r"\]")):
        _terrain("temple_ascent", **params)


def test_make_terrain_from_boxes():
    t = make_terrain(np.array([[0, 0, -0.5, 1, 1, 0.5]]), floor_z_m=-1.0, bounds_xy=(-2, -2, 2, 2))
    r = t.raster(0.1)
    assert r.height_at(np.array([[0.0, 0.0], [1.5, 0.0], [5.0, 0.0]])).tolist() == [0.0, -1.0, -1.0]
