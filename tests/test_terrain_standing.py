"""Standing-pose sampler: never over a gap or pit, flat feet, inside bounds/regions."""

import numpy as np
import pytest

from deepgait_warp.errors import UserInputError
from deepgait_warp.terrain import load_terrain
from deepgait_warp.terrain.raycast import cast_down
from deepgait_warp.terrain.standing import (BOUNDS_MARGIN_M, FEET_SPREAD_M, FOOT_DISC_RADIUS_M,
                                            nominal_feet_xy_m)


def _feet_world(pos, yaw, offset=(0.0, 0.0)):
    f = nominal_feet_xy_m() + np.asarray(offset)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    return np.stack([pos[:, 0, None] + c * f[:, 0] - s * f[:, 1],
                     pos[:, 1, None] + s * f[:, 0] + c * f[:, 1]], axis=-1)  # (n, 4, 2)


@pytest.fixture(scope="module")
def temple():
    return load_terrain("temple_ascent")


def test_nominal_feet():
    np.testing.assert_allclose(nominal_feet_xy_m(), [[0.44, 0.25], [0.44, -0.25], [-0.44, 0.25], [-0.44, -0.25]])


@pytest.mark.parametrize("region", [None, "gaps", "stepping_stones", "bridge", "stairs"])
def test_feet_never_over_a_gap(temple, region):
    t = temple
    pos, yaw = t.sample_standing_poses(np.random.default_rng(0), 300, region=region)
    assert pos.shape == (300, 3) and yaw.shape == (300,)
    assert (np.abs(yaw) <= np.pi).all()
    xmin, ymin, xmax, ymax = t.bounds_xy
    assert (pos[:, 0] >= xmin + BOUNDS_MARGIN_M).all() and (pos[:, 0] <= xmax - BOUNDS_MARGIN_M).all()
    if region is not None:
        rects = np.array(t.regions[region])
        inside = ((pos[:, None, 0] >= rects[:, 0]) & (pos[:, None, 0] <= rects[:, 2]) &
                  (pos[:, None, 1] >= rects[:, 1]) & (pos[:, None, 1] <= rects[:, 3])).any(axis=1)
        assert inside.all()
    # Independent check against the mesh: ground (not the pit floor) under every foot disc.
    r_in = FOOT_DISC_RADIUS_M * 0.9
    zs = []
    for off in [(0, 0), (r_in, 0), (-r_in, 0), (0, r_in), (0, -r_in)]:
        feet = _feet_world(pos, yaw, off).reshape(-1, 2)
        z = cast_down(t.mesh, feet, miss_z=-np.inf).reshape(-1, 4)
        assert (z > t.floor_z_m + 0.1).all()
        zs.append(z)
    zs = np.stack(zs)
    assert (zs.max(axis=0) - zs.min(axis=0) <= 1e-3 + 1e-9).all()          # each foot flat
    assert (zs[0].max(axis=1) - zs[0].min(axis=1) <= FEET_SPREAD_M + 1e-9).all()
    np.testing.assert_allclose(pos[:, 2], zs[0].mean(axis=1), atol=1e-6)   # z = mean foot ground


def test_random_stairs_and_flat_world():
    for name in ("random_stairs", "flat_world"):
        t = load_terrain(name)
        pos, yaw = t.sample_standing_poses(np.random.default_rng(1), 2000)
        assert pos.shape == (2000, 3)
        z = cast_down(t.mesh, _feet_world(pos, yaw).reshape(-1, 2)).reshape(-1, 4)
        assert (z.max(axis=1) - z.min(axis=1) <= FEET_SPREAD_M + 1e-9).all()


def test_same_rng_same_poses(temple):
    a = temple.sample_standing_poses(np.random.default_rng(5), 50)
    b = temple.sample_standing_poses(np.random.default_rng(5), 50)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_unknown_region(temple):
    with pytest.raises(UserInputError, match="region"):
        temple.sample_standing_poses(np.random.default_rng(0), 5, region="lava")
