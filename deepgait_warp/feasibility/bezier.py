"""The CoM curve: a degree-4 Bézier with one free control point, written affine in it.

Over the transition's total duration T (s), with s = t/T in [0, 1]::

    P0 = c0,  P1 = c0 + dc0·T/4,  P2 = x (free),  P3 = c1 − dc1·T/4,  P4 = c1

fixes the initial and final CoM position and velocity. Then

    c(t)  = α(t)·x + β(t)         α = B_2(s),       β = Σ_{i≠2} B_i(s)·P_i
    c̈(t)  = α̈(t)·x + β̈(t)         α̈ = B_2''(s)/T²,  β̈ = Σ_{i≠2} B_i''(s)·P_i / T²

with B_i the degree-4 Bernstein polynomials. Everything here is batched: leading
dimension N, instants K.
"""

from __future__ import annotations

import functools
import math

import torch

DEGREE = 4
FREE_INDEX = 2


@functools.lru_cache(maxsize=64)
def _binomials(n: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    return torch.tensor([math.comb(n, k) for k in range(n + 1)], dtype=dtype, device=device)


def bernstein(n: int, s: torch.Tensor) -> torch.Tensor:
    """(..., n+1) Bernstein basis of degree n at s (...)."""
    binom = _binomials(n, s.dtype, s.device)
    s = s[..., None]
    ones = torch.ones_like(s)
    # s^i and (1 − s)^(n − i) as running products, cheaper than a tensor power per call
    s_pow = torch.cat([ones, s.expand(*s.shape[:-1], n)], -1).cumprod(-1)
    t_pow = torch.cat([ones, (1 - s).expand(*s.shape[:-1], n)], -1).cumprod(-1).flip(-1)
    return binom * s_pow * t_pow


def bernstein_dd(n: int, s: torch.Tensor) -> torch.Tensor:
    """(..., n+1) second derivatives d²B_i/ds² of the degree-n basis."""
    low = bernstein(n - 2, s)  # (..., n-1)
    out = torch.zeros(*s.shape, n + 1, dtype=s.dtype, device=s.device)
    # B_i'' = n(n-1)(B_{i-2} - 2 B_{i-1} + B_i) of degree n-2 (out-of-range terms are zero).
    out[..., 2:] += low
    out[..., 1:-1] -= 2 * low
    out[..., :-2] += low
    return n * (n - 1) * out


def control_points(c0, dc0, c1, dc1, duration_s) -> torch.Tensor:
    """(N,5,3) control points with the free one (index 2) set to zero."""
    T = duration_s[:, None]
    p = torch.zeros(c0.shape[0], DEGREE + 1, 3, dtype=c0.dtype, device=c0.device)
    p[:, 0] = c0
    p[:, 1] = c0 + dc0 * T / DEGREE
    p[:, 3] = c1 - dc1 * T / DEGREE
    p[:, 4] = c1
    return p


def affine_terms(points: torch.Tensor, duration_s: torch.Tensor, s: torch.Tensor):
    """α, β, α̈, β̈ at normalised instants s (N,K): shapes (N,K), (N,K,3), (N,K), (N,K,3)."""
    b = bernstein(DEGREE, s)  # (N,K,5)
    bdd = bernstein_dd(DEGREE, s) / duration_s[:, None, None] ** 2
    alpha = b[..., FREE_INDEX]
    alpha_dd = bdd[..., FREE_INDEX]
    b = b.clone()
    bdd = bdd.clone()
    b[..., FREE_INDEX] = 0.0  # the free point is zero in ``points`` anyway; keep β exact
    bdd[..., FREE_INDEX] = 0.0
    beta = torch.bmm(b, points)
    beta_dd = torch.bmm(bdd, points)
    return alpha, beta, alpha_dd, beta_dd


def evaluate(points: torch.Tensor, free_point: torch.Tensor, duration_s: torch.Tensor, s: torch.Tensor):
    """CoM position and acceleration (N,K,3) at s (N,K) for a given free point (N,3)."""
    a, b, add, bdd = affine_terms(points, duration_s, s)
    return a[..., None] * free_point[:, None] + b, add[..., None] * free_point[:, None] + bdd


@functools.lru_cache(maxsize=16)
def bernstein_fit_matrix(n: int, dtype=torch.float64) -> torch.Tensor:
    """(n+1, n+1) M such that control points = M @ values at n+1 evenly spaced nodes in [0, 1].

    Used in continuous mode: a polynomial piece of degree n (the wrench is degree 6) is
    sampled at n+1 nodes and turned into its Bézier control points; the map is linear, so
    it applies to the affine-in-x coefficients directly. Cached: the same tensor for every call
    (read it, do not write it).
    """
    nodes = torch.linspace(0.0, 1.0, n + 1, dtype=dtype)
    return torch.linalg.inv(bernstein(n, nodes))
