"""Footholds on the height raster: how close a foothold is to an edge, and moving it off one.

``edge_spread``: the largest height difference between a point and a ring of points around it;
zero on a flat patch, large at a step's edge, on a slope or at a gap's rim (the planner's
foothold reward penalises it, ``rewards.foothold_terms``).

``move_off_edges``: a landing foothold whose ring is not flat moves to the nearest point within
``max_shift_m`` whose ring is flat and whose ground lies at the same level, so the foot lands on
the tread the planner chose, clear of its edge (a foot sphere centred on a foothold a few
centimetres from a riser catches the riser's edge). Candidates lie on rings of 2 cm steps, 8
directions each; a foothold with no such candidate stays where it is.
"""

from __future__ import annotations

import math
from typing import Callable

import torch

RING_POINTS = 8
# Spacing of the candidate rings of ``move_off_edges``.
CANDIDATE_STEP_M = 0.02
# A ring this flat (m) counts as flat for the decoder's ``move_off_edges``.
FOOTHOLD_FLAT_TOLERANCE_M = 0.01


def _ring(radius_m: float, device, dtype, phase: float = 0.0) -> torch.Tensor:
    ang = torch.arange(RING_POINTS, dtype=dtype, device=device) * (2 * math.pi / RING_POINTS) + phase
    return torch.stack([ang.cos(), ang.sin()], -1) * radius_m                      # (8, 2)


def edge_spread(xy: torch.Tensor, centre_z: torch.Tensor, height_at: Callable, radius_m: float) -> torch.Tensor:
    """max over the ring at ``radius_m`` around each point of |h(ring) - centre_z| (m), shape of
    ``centre_z``; ``xy`` (..., 2), ``height_at`` world xy (M, 2) -> ground z (M,)."""
    pts = xy.unsqueeze(-2) + _ring(radius_m, xy.device, xy.dtype)
    h = height_at(pts.reshape(-1, 2)).view(*xy.shape[:-1], RING_POINTS)
    return (h - centre_z.unsqueeze(-1)).abs().amax(-1)


def move_off_edges(xy: torch.Tensor, moving: torch.Tensor, height_at: Callable, radius_m: float,
                   tolerance_m: float, max_shift_m: float) -> torch.Tensor:
    """(N, 4, 2) footholds with every ``moving`` (N, 4) one whose edge spread exceeds
    ``tolerance_m`` moved to the nearest flat candidate of its level (module doc)."""
    n = xy.shape[0]
    level = height_at(xy.reshape(-1, 2)).view(n, 4)
    near_edge = moving & (edge_spread(xy, level, height_at, radius_m) > tolerance_m)
    rings = int(max_shift_m / CANDIDATE_STEP_M + 1e-9)
    if not bool(near_edge.any()) or rings < 1:
        return xy
    offsets = torch.cat([_ring(CANDIDATE_STEP_M * (k + 1), xy.device, xy.dtype, phase=0.0) for k in range(rings)])
    rows = near_edge.nonzero(as_tuple=True)
    cand = xy[rows].unsqueeze(1) + offsets                                           # (M, K, 2), nearest first
    cand_z = height_at(cand.reshape(-1, 2)).view(cand.shape[:2])
    flat = (edge_spread(cand, cand_z, height_at, radius_m) <= tolerance_m)
    flat &= (cand_z - level[rows].unsqueeze(1)).abs() <= tolerance_m
    found = flat.any(1)
    first = flat.float().argmax(1)                                                  # the nearest flat one
    out = xy.clone()
    picked = cand[torch.arange(cand.shape[0], device=xy.device), first]
    out[rows] = torch.where(found.unsqueeze(-1), picked, xy[rows])
    return out
