"""Same scenario + seed -> byte-identical mesh; another seed -> a different one."""

import numpy as np
import pytest

from deepgait_warp.terrain import load_terrain


def _obj_bytes(t):
    return t.mesh.export(file_type="obj", include_normals=False, include_texture=False).encode()


@pytest.mark.parametrize("name", ["random_stairs", "temple_ascent"])
def test_same_seed_same_bytes_other_seed_differs(name):
    a, b, c = load_terrain(name, seed=7), load_terrain(name, seed=7), load_terrain(name, seed=8)
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    assert a.mesh.faces.tobytes() == b.mesh.faces.tobytes()
    assert _obj_bytes(a) == _obj_bytes(b)
    assert a.boxes.tobytes() == b.boxes.tobytes() and a.regions == b.regions
    assert a.mesh.vertices.tobytes() != c.mesh.vertices.tobytes()
    assert _obj_bytes(a) != _obj_bytes(c)
    np.testing.assert_array_equal(a.raster().heights, b.raster().heights)


def test_default_seed_comes_from_the_file():
    assert load_terrain("temple_ascent").seed == 0
    assert load_terrain("temple_ascent", seed=3).seed == 3


def test_flat_world_ignores_seed():
    assert load_terrain("flat_world", seed=1).boxes.tobytes() == load_terrain("flat_world", seed=2).boxes.tobytes()
