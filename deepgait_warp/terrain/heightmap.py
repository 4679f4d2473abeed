"""Robocentric heightmaps (paper: M_R, 32 x 32 at 4 cm), batched in one Warp kernel.

Map layout (the contract the planner codes against):
  * output ``hmap[n, i, j]``, shape (N, size, size), float32, metres, *relative to the
    base*: ground height minus ``base_pos[n, 2]``;
  * the map is yaw-aligned and centred on the base (``forward_offset_m`` = 0 by default):
    ``i`` runs along the base +x (forward), ``j`` along the base +y (left);
  * cell (i, j) samples the base-frame point
    ``u = forward_offset_m + (i - (size - 1) / 2) * resolution_m``,
    ``v = (j - (size - 1) / 2) * resolution_m`` -- for 32 x 32 at 4 cm, ``(k - 15.5) * 0.04``,
    i.e. a 1.28 m square with centres from -0.62 m to +0.62 m;
  * that point, rotated by the base yaw only (roll/pitch ignored, as the map is
    gravity-aligned), is looked up in the terrain raster by nearest cell: exact on treads,
    within one raster cell of an edge; outside the raster the value is ``floor_z_m``.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from deepgait_warp.terrain.raster import HeightRaster


@wp.func
def _frame(base_pos: wp.array2d(dtype=wp.float32), base_yaw: wp.array(dtype=wp.float32), n: int,
           origin_x: float, origin_y: float, inv_raster_res: float,
           map_res: float, centre_index: float, forward_offset: float):
    """Raster-index coordinates of map cell (0, 0) and their steps per i and per j."""
    c = wp.cos(base_yaw[n])
    s = wp.sin(base_yaw[n])
    u0 = forward_offset - centre_index * map_res
    v0 = -centre_index * map_res
    g0 = wp.vec2((base_pos[n, 0] + c * u0 - s * v0 - origin_x) * inv_raster_res,
                 (base_pos[n, 1] + s * u0 + c * v0 - origin_y) * inv_raster_res)
    di = wp.vec2(c * map_res * inv_raster_res, s * map_res * inv_raster_res)
    dj = wp.vec2(-s * map_res * inv_raster_res, c * map_res * inv_raster_res)
    return g0, di, dj


@wp.func
def _lookup(heights: wp.array2d(dtype=wp.float32), g: wp.vec2, floor_z: float):
    """Nearest raster cell at raster-index coordinates g; floor_z off the raster."""
    ix = int(wp.floor(g[0]))
    iy = int(wp.floor(g[1]))
    if ix >= 0 and ix < heights.shape[0] and iy >= 0 and iy < heights.shape[1]:
        return heights[ix, iy]
    return floor_z


@wp.kernel
def _heightmap_per_cell(
    heights: wp.array2d(dtype=wp.float32),
    origin_x: float, origin_y: float, inv_raster_res: float, floor_z: float,
    base_pos: wp.array2d(dtype=wp.float32), base_yaw: wp.array(dtype=wp.float32),
    map_res: float, centre_index: float, forward_offset: float,
    out: wp.array3d(dtype=wp.float32),
):
    """One thread per map cell: the shape a GPU wants (N * 1024 threads)."""
    n, i, j = wp.tid()
    g0, di, dj = _frame(base_pos, base_yaw, n, origin_x, origin_y, inv_raster_res,
                        map_res, centre_index, forward_offset)
    g = g0 + float(i) * di + float(j) * dj
    out[n, i, j] = _lookup(heights, g, floor_z) - base_pos[n, 2]


@wp.kernel
def _heightmap_per_robot(
    heights: wp.array2d(dtype=wp.float32),
    origin_x: float, origin_y: float, inv_raster_res: float, floor_z: float,
    base_pos: wp.array2d(dtype=wp.float32), base_yaw: wp.array(dtype=wp.float32),
    map_res: float, centre_index: float, forward_offset: float,
    out: wp.array3d(dtype=wp.float32),
):
    """One thread per robot looping over its cells: on the CPU device the per-thread
    overhead dominates, and this is several times faster than one thread per cell."""
    n = wp.tid()
    g0, di, dj = _frame(base_pos, base_yaw, n, origin_x, origin_y, inv_raster_res,
                        map_res, centre_index, forward_offset)
    pz = base_pos[n, 2]
    for i in range(out.shape[1]):
        for j in range(out.shape[2]):
            g = g0 + float(i) * di + float(j) * dj
            out[n, i, j] = _lookup(heights, g, floor_z) - pz


class HeightmapSampler:
    """Batched robocentric heightmaps from a Terrain (or HeightRaster) on a Warp device.

    ``sample(base_pos (N, 3), base_yaw (N,)) -> torch.Tensor (N, size, size)``: inputs are
    torch tensors (any float dtype; float32 contiguous ones are used without a copy); the
    result is a Warp array viewed as torch (``wp.to_torch``, no copy) on the same device.
    """

    def __init__(self, terrain_or_raster, device: str = "cpu", size: int = 32,
                 resolution_m: float = 0.04, forward_offset_m: float = 0.0,
                 raster_resolution_m: float = 0.04):
        if isinstance(terrain_or_raster, HeightRaster):
            raster = terrain_or_raster
        else:
            raster = terrain_or_raster.raster(raster_resolution_m)
        self.raster = raster
        self.device = wp.get_device(device)
        self.size = int(size)
        self.resolution_m = float(resolution_m)
        self.forward_offset_m = float(forward_offset_m)
        self._heights = wp.array(raster.heights.astype(np.float32), dtype=wp.float32, device=self.device)

    @property
    def torch_device(self) -> torch.device:
        return wp.device_to_torch(self.device)

    def cell_offsets_m(self) -> np.ndarray:
        """(size, size, 2) base-frame (u, v) sample points of cell [i, j]."""
        k = (np.arange(self.size) - (self.size - 1) / 2) * self.resolution_m
        u, v = np.meshgrid(k + self.forward_offset_m, k, indexing="ij")
        return np.stack([u, v], axis=-1)

    def sample(self, base_pos: torch.Tensor, base_yaw: torch.Tensor) -> torch.Tensor:
        dev = self.torch_device
        # detach: heightmaps are observations, no gradient flows through them.
        pos = base_pos.detach().to(device=dev, dtype=torch.float32).reshape(-1, 3).contiguous()
        yaw = base_yaw.detach().to(device=dev, dtype=torch.float32).reshape(-1).contiguous()
        if len(yaw) != len(pos):
            raise ValueError(f"base_pos has {len(pos)} rows but base_yaw {len(yaw)}")
        n = len(pos)
        r = self.raster
        # Launch on torch's current stream so torch ops before/after are ordered with it.
        stream = wp.stream_from_torch(dev) if self.device.is_cuda else None
        with wp.ScopedStream(stream) if stream is not None else _nullcontext():
            out = wp.empty((n, self.size, self.size), dtype=wp.float32, device=self.device)
            kernel, dim = ((_heightmap_per_cell, (n, self.size, self.size)) if self.device.is_cuda
                           else (_heightmap_per_robot, n))
            wp.launch(
                kernel, dim=dim,
                inputs=[self._heights, float(r.origin_xy[0]), float(r.origin_xy[1]),
                        1.0 / r.resolution_m, float(r.floor_z_m),
                        wp.from_torch(pos), wp.from_torch(yaw),
                        self.resolution_m, (self.size - 1) / 2.0, self.forward_offset_m],
                outputs=[out], device=self.device)
        return wp.to_torch(out)


class _nullcontext:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def sample_heightmaps_numpy(raster: HeightRaster, base_pos: np.ndarray, base_yaw: np.ndarray,
                            size: int = 32, resolution_m: float = 0.04,
                            forward_offset_m: float = 0.0) -> np.ndarray:
    """The same sampling as the kernel in plain numpy (reference and benchmark baseline)."""
    f32 = np.float32
    base_pos = np.asarray(base_pos, dtype=f32).reshape(-1, 3)
    yaw = np.asarray(base_yaw, dtype=f32).reshape(-1)
    c, s = np.cos(yaw), np.sin(yaw)
    inv = f32(1.0 / raster.resolution_m)
    res, centre = f32(resolution_m), f32((size - 1) / 2)
    u0 = f32(forward_offset_m) - centre * res
    v0 = -centre * res
    gx0 = (base_pos[:, 0] + c * u0 - s * v0 - f32(raster.origin_xy[0])) * inv
    gy0 = (base_pos[:, 1] + s * u0 + c * v0 - f32(raster.origin_xy[1])) * inv
    k = np.arange(size, dtype=f32)[None, :]
    # Same operation order as the kernel: g0 + i * di + j * dj.
    gx = (gx0[:, None] + k * (c * res * inv)[:, None])[:, :, None] + (k * (-s * res * inv)[:, None])[:, None, :]
    gy = (gy0[:, None] + k * (s * res * inv)[:, None])[:, :, None] + (k * (c * res * inv)[:, None])[:, None, :]
    ix = np.floor(gx).astype(np.int64)
    iy = np.floor(gy).astype(np.int64)
    nx, ny = raster.heights.shape
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    h = np.where(inside, raster.heights.astype(f32)[ix.clip(0, nx - 1), iy.clip(0, ny - 1)],
                 f32(raster.floor_z_m))
    return (h - base_pos[:, 2, None, None]).astype(f32)
