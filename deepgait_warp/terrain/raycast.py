"""Vertical ray casts against a triangle mesh, in plain numpy (no embree/rtree needed).

Used as an independent check of the raster and heightmaps: it reads the *mesh* triangles,
not the box list. A ray from above at (x, y) first hits the highest triangle whose
xy-projection contains the point; vertical faces are parallel to the ray and ignored.
"""

from __future__ import annotations

import numpy as np


def cast_down(mesh, xy: np.ndarray, miss_z: float = -np.inf, chunk: int = 4096) -> np.ndarray:
    """Height (M,) of the first surface hit straight down at points xy (M, 2); miss_z if none."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    normals = np.asarray(mesh.face_normals, dtype=np.float64)
    tri = tri[np.abs(normals[:, 2]) > 1e-9]  # drop vertical faces
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1 = b[:, :2] - a[:, :2], c[:, :2] - a[:, :2]
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    out = np.full(len(xy), miss_z, dtype=np.float64)
    eps = 1e-9
    for s in range(0, len(xy), chunk):
        p = xy[s:s + chunk, None, :] - a[None, :, :2]              # (m, T, 2)
        # Barycentric coordinates of p in each projected triangle.
        l1 = (p[..., 0] * v1[:, 1] - p[..., 1] * v1[:, 0]) / det
        l2 = (v0[:, 0] * p[..., 1] - v0[:, 1] * p[..., 0]) / det
        inside = (l1 >= -eps) & (l2 >= -eps) & (l1 + l2 <= 1 + eps)
        z = a[:, 2] + l1 * (b[:, 2] - a[:, 2]) + l2 * (c[:, 2] - a[:, 2])
        z = np.where(inside, z, -np.inf).max(axis=1)
        out[s:s + chunk] = np.where(np.isfinite(z), z, miss_z)
    return out
