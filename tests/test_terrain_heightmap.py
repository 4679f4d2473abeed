"""Robocentric heightmap kernel: against mesh ray casts, the numpy reference, and yaw."""

import math

import numpy as np
import pytest
import torch

from deepgait_warp.terrain import load_terrain, make_terrain
from deepgait_warp.terrain.heightmap import HeightmapSampler, sample_heightmaps_numpy
from deepgait_warp.terrain.raycast import cast_down

RES = 0.04


def _world_points(sampler, pos, yaw):
    """(N, 32, 32, 2) world xy of each map cell, by the documented ordering."""
    uv = sampler.cell_offsets_m()
    c, s = np.cos(yaw)[:, None, None], np.sin(yaw)[:, None, None]
    x = pos[:, 0, None, None] + c * uv[..., 0] - s * uv[..., 1]
    y = pos[:, 1, None, None] + s * uv[..., 0] + c * uv[..., 1]
    return np.stack([x, y], axis=-1)


@pytest.fixture(scope="module")
def temple():
    return load_terrain("temple_ascent")


def test_layout_and_shapes(temple):
    s = HeightmapSampler(temple)
    uv = s.cell_offsets_m()
    assert uv.shape == (32, 32, 2)
    np.testing.assert_allclose(uv[0, 0], [-0.62, -0.62])
    np.testing.assert_allclose(uv[31, 0], [0.62, -0.62])   # i runs along base +x
    np.testing.assert_allclose(uv[0, 31], [-0.62, 0.62])   # j runs along base +y
    out = s.sample(torch.tensor([[1.0, 0.0, 0.5]]), torch.tensor([0.0]))
    assert out.shape == (1, 32, 32) and out.dtype == torch.float32
    np.testing.assert_allclose(out.numpy(), -0.5)  # flat start landing at z = 0, base at 0.5


@pytest.mark.parametrize("name", ["temple_ascent", "random_stairs"])
def test_kernel_matches_ray_casts(name):
    t = load_terrain(name)
    rng = np.random.default_rng(1)
    n = 12
    xmin, ymin, xmax, ymax = t.bounds_xy
    pos = np.stack([rng.uniform(xmin + 0.3, xmax - 0.3, n), rng.uniform(ymin + 0.3, ymax - 0.3, n),
                    rng.uniform(0.3, 1.0, n)], axis=1)
    pos[:3, :2] = [[xmin + 0.1, 0.0], [xmax - 0.1, ymin + 0.1], [xmax, ymax]]  # maps leaving the raster
    yaw = rng.uniform(-np.pi, np.pi, n)
    s = HeightmapSampler(t)
    got = s.sample(torch.tensor(pos, dtype=torch.float32), torch.tensor(yaw, dtype=torch.float32)).numpy()
    pts = _world_points(s, pos, yaw).reshape(-1, 2)
    inside = ((pts[:, 0] >= xmin) & (pts[:, 0] < xmax) & (pts[:, 1] >= ymin) & (pts[:, 1] < ymax))
    ray = cast_down(t.mesh, pts, miss_z=t.floor_z_m)
    ray = np.where(inside, np.maximum(ray, t.floor_z_m), t.floor_z_m)  # off the raster: floor
    want = (ray.reshape(n, 32, 32) - pos[:, 2, None, None])
    exact = np.abs(got - want) < 1e-5
    assert exact.mean() > 0.9, exact.mean()
    # Where they differ the point is within one raster cell of an edge: some ray cast
    # within one cell of it sees the kernel's height.
    bad = np.flatnonzero(~exact.ravel())
    near = np.full(len(bad), False)
    for dx in (-RES, 0.0, RES):
        for dy in (-RES, 0.0, RES):
            q = pts[bad] + [dx, dy]
            qin = (q[:, 0] >= xmin) & (q[:, 0] < xmax) & (q[:, 1] >= ymin) & (q[:, 1] < ymax)
            h = np.where(qin, np.maximum(cast_down(t.mesh, q, miss_z=t.floor_z_m), t.floor_z_m), t.floor_z_m)
            near |= np.abs(h - pos[bad // 1024, 2] - got.ravel()[bad]) < 1e-5
    assert near.all()


def test_kernel_equals_numpy_reference(temple):
    rng = np.random.default_rng(2)
    pos = np.stack([rng.uniform(-1, 27, 64), rng.uniform(-3, 3, 64), rng.uniform(0, 1, 64)], axis=1)
    yaw = rng.uniform(-4, 4, 64)
    s = HeightmapSampler(temple)
    got = s.sample(torch.tensor(pos), torch.tensor(yaw)).numpy()  # float64 inputs are converted
    ref = sample_heightmaps_numpy(s.raster, pos, yaw)
    assert (np.abs(got - ref) < 1e-5).mean() > 0.999


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, math.pi, -math.pi / 2, 0.7, -2.4])
def test_yaw_puts_a_feature_in_the_right_cells(yaw):
    """A block 0.4 m ahead and 0.2 m left of the base shows at i ~ 25.5, j ~ 20.5."""
    base = np.array([1.0, -0.5, 0.5])
    u, v = 0.40, 0.20
    c, s = math.cos(yaw), math.sin(yaw)
    fx, fy = base[0] + c * u - s * v, base[1] + s * u + c * v
    boxes = np.array([[0.0, 0.0, -0.5, 5.0, 5.0, 0.5],          # ground, top z = 0
                      [fx, fy, 0.15, 0.06, 0.06, 0.15]])          # 12 cm block, top z = 0.3
    t = make_terrain(boxes, floor_z_m=-1.0, bounds_xy=(-5, -5, 5, 5))
    hm = HeightmapSampler(t).sample(torch.tensor(base[None]), torch.tensor([yaw]))[0].numpy()
    high = np.argwhere(hm > -0.3)
    assert len(high) >= 4
    ui = (high[:, 0] - 15.5) * RES
    vj = (high[:, 1] - 15.5) * RES
    assert (np.abs(ui - u) <= 0.06 + RES).all() and (np.abs(vj - v) <= 0.06 + RES).all()
    assert np.isclose(hm[25, 20], -0.2) and np.isclose(hm[26, 21], -0.2)  # cells around (0.40, 0.20)
    assert np.isclose(hm[5, 10], -0.5)  # behind-right of the base: flat ground


def test_forward_offset_shifts_the_window():
    boxes = np.array([[0.0, 0.0, -0.5, 5.0, 5.0, 0.5], [1.0, 0.0, 0.1, 0.05, 0.05, 0.2]])
    t = make_terrain(boxes, floor_z_m=-1.0, bounds_xy=(-5, -5, 5, 5))
    hm = HeightmapSampler(t, forward_offset_m=0.5).sample(torch.zeros(1, 3), torch.zeros(1))[0].numpy()
    i, j = np.argwhere(hm > 0.2)[0]
    assert abs(0.5 + (i - 15.5) * RES - 1.0) <= 0.05 + RES and abs((j - 15.5) * RES) <= 0.05 + RES


def test_outside_the_raster_is_floor(temple):
    hm = HeightmapSampler(temple).sample(torch.tensor([[-50.0, 0.0, 0.0]]), torch.zeros(1))
    assert torch.all(hm == temple.floor_z_m)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu(temple):
    rng = np.random.default_rng(3)
    pos = torch.tensor(np.stack([rng.uniform(0, 26, 256), rng.uniform(-2, 2, 256), rng.uniform(0, 1, 256)], 1),
                       dtype=torch.float32)
    yaw = torch.tensor(rng.uniform(-3, 3, 256), dtype=torch.float32)
    cpu = HeightmapSampler(temple, device="cpu").sample(pos, yaw)
    gpu = HeightmapSampler(temple, device="cuda:0").sample(pos.cuda(), yaw.cuda())
    assert gpu.is_cuda
    assert (torch.abs(gpu.cpu() - cpu) < 1e-5).float().mean() > 0.999


def test_result_outlives_the_sampler(temple):
    import gc

    s = HeightmapSampler(temple)
    pos = torch.tensor([[1.0, 0.0, 0.5]], requires_grad=True)
    out = s.sample(pos, torch.zeros(1))
    del s
    gc.collect()
    _ = [torch.full((64, 32, 32), 7.0) for _ in range(20)]  # reuse freed memory, if any
    assert torch.all(out == -0.5) and not out.requires_grad
