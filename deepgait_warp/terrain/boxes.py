"""Axis-aligned boxes: the one geometric primitive every terrain is built from.

Why boxes: the physics side uses them directly as MuJoCo box geoms, which are exact at
step edges (heightfields let feet fall through or overflowed the collision buffers).
The mesh, the height raster and the preview are all derived from the same box list, so
what the robot collides with is exactly what the planner sees.

A box is one row ``[cx, cy, cz, hx, hy, hz]`` (world frame, metres, half-extents).
"""

from __future__ import annotations

import numpy as np
import trimesh

BOX_COLUMNS = ("cx", "cy", "cz", "hx", "hy", "hz")

# Corner signs of a unit box and its 12 outward-facing triangles (counter-clockwise seen
# from outside), written out once so that mesh vertex order is fixed and reproducible.
_CORNER_SIGNS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
     [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=np.float64)
_BOX_FACES = np.array(
    [[0, 2, 1], [0, 3, 2],   # bottom (-z)
     [4, 5, 6], [4, 6, 7],   # top (+z)
     [0, 1, 5], [0, 5, 4],   # front (-y)
     [2, 3, 7], [2, 7, 6],   # back (+y)
     [1, 2, 6], [1, 6, 5],   # right (+x)
     [3, 0, 4], [3, 4, 7]],  # left (-x)
    dtype=np.int64)


class BoxList:
    """Collects boxes given by their bounds; ``array()`` returns the (K, 6) rows."""

    def __init__(self) -> None:
        self._rows: list[tuple[float, ...]] = []

    def add(self, xmin: float, xmax: float, ymin: float, ymax: float, zmin: float, zmax: float) -> None:
        if not (xmax > xmin and ymax > ymin and zmax > zmin):
            raise ValueError(f"empty box x[{xmin}, {xmax}] y[{ymin}, {ymax}] z[{zmin}, {zmax}]")
        self._rows.append(((xmin + xmax) / 2, (ymin + ymax) / 2, (zmin + zmax) / 2,
                           (xmax - xmin) / 2, (ymax - ymin) / 2, (zmax - zmin) / 2))

    def __len__(self) -> int:
        return len(self._rows)

    def array(self) -> np.ndarray:
        return np.asarray(self._rows, dtype=np.float64).reshape(-1, 6)


def box_bounds(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners, each (K, 3)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    return boxes[:, :3] - boxes[:, 3:], boxes[:, :3] + boxes[:, 3:]


def _from_bounds(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.concatenate([(lo + hi) / 2, (hi - lo) / 2], axis=1)


def _merge_along(boxes: np.ndarray, axis: int, tol: float) -> np.ndarray:
    """Merge boxes that touch along ``axis`` and share the other two extents exactly.

    Merging keeps the union identical (same top surface, same vertical faces) while
    cutting the geom count the physics broadphase has to handle.
    """
    if len(boxes) < 2:
        return boxes
    lo, hi = box_bounds(boxes)
    others = [a for a in range(3) if a != axis]
    # Group by the extents on the other axes (rounded to the tolerance), then sweep.
    key = np.round(np.concatenate([lo[:, others], hi[:, others]], axis=1) / tol).astype(np.int64)
    order = np.lexsort((lo[:, axis],) + tuple(key[:, c] for c in range(key.shape[1] - 1, -1, -1)))
    out_lo: list[np.ndarray] = []
    out_hi: list[np.ndarray] = []
    cur_lo, cur_hi, cur_key = lo[order[0]].copy(), hi[order[0]].copy(), key[order[0]]
    for k in order[1:]:
        if np.array_equal(key[k], cur_key) and abs(lo[k, axis] - cur_hi[axis]) <= tol:
            cur_hi[axis] = max(cur_hi[axis], hi[k, axis])
            continue
        out_lo.append(cur_lo)
        out_hi.append(cur_hi)
        cur_lo, cur_hi, cur_key = lo[k].copy(), hi[k].copy(), key[k]
    out_lo.append(cur_lo)
    out_hi.append(cur_hi)
    return _from_bounds(np.array(out_lo), np.array(out_hi))


def merge_boxes(boxes: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Merge flat neighbours: first along x, then along y (cheap, deterministic)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    return _merge_along(_merge_along(boxes, 0, tol), 1, tol)


def mesh_from_boxes(boxes: np.ndarray) -> trimesh.Trimesh:
    """One triangle mesh holding every box (12 triangles each, outward normals).

    The boxes are concatenated, not boolean-unioned: overlapping boxes leave interior
    faces, which is harmless for ray casts from above, rendering and export, and keeps
    the mesh an exact, reproducible function of the box rows.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 6)
    k = len(boxes)
    vertices = (boxes[:, None, :3] + _CORNER_SIGNS[None] * boxes[:, None, 3:]).reshape(-1, 3)
    faces = (_BOX_FACES[None] + 8 * np.arange(k)[:, None, None]).reshape(-1, 3)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
