"""Batched certificate fast path: FEASIBLE without an LP where a certificate is easy to find.

The LP of a case (assembly.py) is, per wrench point k,  G_k λ_k = W_k x + w0_k  (6 rows),
λ ≥ 0 (bounded), plus kinematic/acceleration rows on x. We look for a point z = [x, λ]
by weighted minimum-norm solves of the equalities alone, all cases at once:

    minimise ρ|x − x_ref|² + Σ_k |λ_k|²_{D_k⁻¹}  subject to the equalities,  D_k = diag(0/1 weights)

which, with B_k = G_k D_k G_kᵀ (6×6) and δ = x − x_ref, is

    (ρI₃ + Σ_k W_kᵀ B_k⁻¹ W_k) δ = −Σ_k W_kᵀ B_k⁻¹ (w0_k + W_k x_ref),
    λ_k = D_k G_kᵀ B_k⁻¹ (W_k x + w0_k)

(the elimination of λ from the joint minimum-norm problem: per case one 3×3 solve and one 6×6
inverse per distinct B_k, batched in torch).

    round 0   D = 1 on every column with a positive upper bound (0 on the columns fixed to
              zero: inactive feet): the minimum-norm solution. All points of one stance then
              share B_k, inverted once per stance;
    round r   columns whose weight came out ≤ 0 are dropped (D = 0 there) and the rest
              solved for again — a cheap active-set heuristic.

``CERTIFY_PASSES`` runs these rounds from more than one (x_ref, ρ): first near the start CoM,
then, for the cases still open, held closer to it (ρ = 10), then pulled towards the chord
midpoint (c0 + c1)/2 (LPBlocks.x_chord). The later passes find the points of motions whose
feasible free points lie far from the minimum-norm one, which continuous mode's control-point
rows make common; each pass certifies cases the others miss.

It works on the LP's block form (assembly.LPBlocks): the dense matrices are laid out only for
the cases it does not certify. A case is certified FEASIBLE as soon as its point passes
``LPBlocks.residual`` — exactly the re-verification a proxsuite answer must pass
(solve.verify: point clipped to its bounds, equality residual and kinematic/acceleration
rows within ``verify_tol``). So a certificate is a genuine feasible point of the same LP by
the same rule. A case not certified by any pass (or whose factorisation fails, or whose
dropped set stops changing) is left to proxsuite, which remains the judge of every
INFEASIBLE and SOLVER_FAILED verdict: the fast path never answers INFEASIBLE.
"""

from __future__ import annotations

import torch

from deepgait_warp.feasibility.assembly import LPBlocks

CERTIFY_ROUNDS = 5
# (share of the chord midpoint in x_ref, ρ: weight of |x − x_ref|² against the weights' norm)
CERTIFY_PASSES = ((0.0, 1.0), (0.0, 10.0), (1.0, 30.0))
_REG = 1e-10


def _min_norm_round(W: torch.Tensor, rhs: torch.Tensor, G: torch.Tensor, weight: torch.Tensor,
                    x_ref: torch.Tensor, x_weight: float, shared: dict | None):
    """One weighted minimum-norm solve (module doc): x (M,3), λ (M,K,c) and whether every
    inverse of a case succeeded (M,).

    W (M,K,6,3), rhs = [W, w0 + W x_ref] (M,K,6,4), G (M,K,6,c), weight (M,K,c) bool, x_ref (M,3).
    ``shared``: runs of wrench points (slices) whose points carry the same G_k and weights
    (round 0: one run per stance), so B_k is inverted once per run instead of once per point.
    """
    M, K = W.shape[:2]
    eye6 = torch.eye(6, dtype=W.dtype)
    # + ε I: a block whose kept columns no longer span 6-D stays invertible (a penalty on
    # G_k λ_k − r_k of weight 1/ε); the residual check decides whether the result holds.
    if shared is None:
        Gd = G * weight.to(G.dtype)[:, :, None, :]
        B_inv, info = torch.linalg.inv_ex(Gd @ Gd.transpose(-1, -2) + _REG * eye6)  # (M,K,6,6)
        good = (info == 0).all(1)
        BWw = B_inv @ rhs  # B⁻¹[W, w0 + W x_ref]
        groups = [(slice(None), Gd)]
    else:
        BWw = torch.empty_like(rhs)
        good = torch.ones(M, dtype=torch.bool)
        groups = []
        for points in shared:
            Gd = G[:, points.start] * weight[:, points.start].to(G.dtype)[:, None, :]  # (M,6,c)
            B_inv, info = torch.linalg.inv_ex(Gd @ Gd.transpose(-1, -2) + _REG * eye6)  # (M,6,6)
            good &= info == 0
            # the run's right sides side by side: one (6×6)(6×4·run) product per case
            n = points.stop - points.start
            side = rhs[:, points].transpose(1, 2).reshape(M, 6, 4 * n)
            BWw[:, points] = (B_inv @ side).reshape(M, 6, n, 4).transpose(1, 2)
            groups.append((points, Gd))
    # Σ_k W_kᵀ B_k⁻¹ [W_k, w0_k + W_k x_ref] as one product over the stacked rows
    WBWw = W.reshape(M, 6 * K, 3).transpose(1, 2) @ BWw.reshape(M, 6 * K, 4)  # (M,3,4)
    delta = torch.linalg.solve_ex(x_weight * torch.eye(3, dtype=W.dtype) + WBWw[..., :3], -WBWw[..., 3:])[0]
    r = (BWw[..., :3].reshape(M, 6 * K, 3) @ delta).reshape(M, K, 6) + BWw[..., 3]  # B⁻¹(W x + w0)
    if shared is None:
        lam = (groups[0][1].transpose(-1, -2) @ r[..., None])[..., 0]  # (M,K,c)
    else:
        lam = torch.empty(*weight.shape, dtype=W.dtype)
        for points, Gd in groups:
            lam[:, points] = (Gd.transpose(1, 2) @ r[:, points].transpose(1, 2)).transpose(1, 2)
    return x_ref + delta[..., 0], lam, good


def _stance_runs(point_stance: tuple) -> list[slice]:
    """Runs of consecutive wrench points of one stance, as slices (the points of a stance are
    consecutive in assembly.constraint_points, so there is one run per stance)."""
    runs, start = [], 0
    for k in range(1, len(point_stance) + 1):
        if k == len(point_stance) or point_stance[k] != point_stance[start]:
            runs.append(slice(start, k))
            start = k
    return runs


def _certify_pass(blocks: LPBlocks, x_ref: torch.Tensor, x_weight: float, verify_tol: float, rounds: int):
    """The rounds of the module doc from one (x_ref, ρ): ok (N,) and the clipped points (N,3)."""
    N = len(blocks)
    ok = torch.zeros(N, dtype=torch.bool)
    x_out = torch.full((N, 3), float("nan"), dtype=blocks.W.dtype)
    W, G = blocks.W, blocks.G
    rhs = torch.cat([W, (blocks.w0 + (W @ x_ref[:, None, :, None])[..., 0])[..., None]], -1)  # (N,K,6,4)
    weight = blocks.lam_upper > 0  # (N,K,c): columns that may carry weight
    shared = _stance_runs(blocks.point_stance) if blocks.point_stance else None
    todo = None  # all cases
    for _ in range(rounds):
        pick = (lambda t: t) if todo is None else (lambda t: t[todo])  # noqa: E731
        d = pick(weight)
        x, lam, good = _min_norm_round(pick(W), pick(rhs), pick(G), d, pick(x_ref), x_weight, shared)
        shared = None  # later rounds drop columns per point
        idx = torch.arange(N) if todo is None else todo
        resid, xc, _ = blocks.residual(x, lam, todo)
        passed = (resid <= verify_tol) & good & torch.isfinite(x).all(1) & torch.isfinite(lam).flatten(1).all(1)
        ok[idx[passed]] = True
        x_out[idx[passed]] = xc[passed]
        # next round: drop the columns that came out non-positive; stop where nothing changes
        drop = (lam <= 0) & d
        changed = drop.any(-1).any(-1) & good & ~passed
        weight[idx] = d & ~drop
        todo = idx[changed]
        if todo.numel() == 0:
            break
    return ok, x_out


def certify(blocks: LPBlocks, verify_tol: float, rounds: int = CERTIFY_ROUNDS, passes=CERTIFY_PASSES):
    """Returns ok (N,) bool and the certified free point x (N,3) (clipped; NaN where not ok)."""
    N = len(blocks)
    ok = torch.zeros(N, dtype=torch.bool)
    x_out = torch.full((N, 3), float("nan"), dtype=blocks.W.dtype)
    if N == 0 or not blocks.widths:
        return ok, x_out
    for chord_share, x_weight in passes:
        rest = torch.nonzero(~ok).squeeze(-1)
        if rest.numel() == 0:
            break
        sub = blocks if rest.numel() == N else blocks.select(rest)
        chord = sub.x_chord if sub.x_chord is not None else torch.zeros(len(sub), 3, dtype=sub.W.dtype)
        passed, x = _certify_pass(sub, chord_share * chord, x_weight, verify_tol, rounds)
        ok[rest[passed]] = True
        x_out[rest[passed]] = x[passed]
    return ok, x_out
