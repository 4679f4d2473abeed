"""Batched certificate fast path: FEASIBLE without an LP where a certificate is easy to find.

The LP of a case (assembly.py) is, per wrench point k,  G_k λ_k = W_k x + w0_k  (6 rows),
λ ≥ 0 (bounded), plus kinematic/acceleration rows on x. We look for a point z = [x, λ]
by weighted minimum-norm solves of the equalities alone, all cases at once:

    minimise |x|² + Σ_k |λ_k|²_{D_k⁻¹}  subject to the equalities,  D_k = diag(0/1 weights)

which, with B_k = G_k D_k G_kᵀ (6×6, Cholesky), is

    (I₃ + Σ_k W_kᵀ B_k⁻¹ W_k) x = −Σ_k W_kᵀ B_k⁻¹ w0_k,     λ_k = D_k G_kᵀ B_k⁻¹ (W_k x + w0_k)

(the elimination of λ from the joint minimum-norm problem: per case one 3×3 and K 6×6
factorisations, batched in torch).

    round 0   D = 1 on every column with a positive upper bound (0 on the columns fixed to
              zero: inactive feet): the minimum-norm solution;
    round r   columns whose weight came out ≤ 0 are dropped (D = 0 there) and the rest
              solved for again — a cheap active-set heuristic.

It works on the LP's block form (assembly.LPBlocks): the dense matrices are laid out only for
the cases it does not certify. A case is certified FEASIBLE as soon as its point passes
``LPBlocks.residual`` — exactly the re-verification a proxsuite answer must pass
(solve.verify: point clipped to its bounds, equality residual and kinematic/acceleration
rows within ``verify_tol``). So a certificate
is a genuine feasible point of the same LP by the same rule. A case not certified after
``CERTIFY_ROUNDS`` rounds (or whose factorisation fails, or whose dropped set stops
changing) is left to proxsuite, which remains the judge of every INFEASIBLE and
SOLVER_FAILED verdict: the fast path never answers INFEASIBLE.
"""

from __future__ import annotations

import torch

from deepgait_warp.feasibility.assembly import LPBlocks

CERTIFY_ROUNDS = 5
_REG = 1e-10


def certify(blocks: LPBlocks, verify_tol: float, rounds: int = CERTIFY_ROUNDS):
    """Returns ok (N,) bool and the certified free point x (N,3) (clipped; NaN where not ok)."""
    N = len(blocks)
    dtype = blocks.W.dtype
    ok = torch.zeros(N, dtype=torch.bool)
    x_out = torch.full((N, 3), float("nan"), dtype=dtype)
    if N == 0 or not blocks.widths:
        return ok, x_out
    W, w0, G = blocks.W, blocks.w0, blocks.G
    weight = blocks.lam_upper > 0  # (N,K,c): columns that may carry weight
    eye = torch.eye(3, dtype=dtype)
    eye6 = torch.eye(6, dtype=dtype)
    todo = None  # all cases
    for _ in range(rounds):
        pick = (lambda t: t) if todo is None else (lambda t: t[todo])  # noqa: E731
        Wt, w0t, Gt, d = pick(W), pick(w0), pick(G), pick(weight)
        Gd = Gt * d[:, :, None, :]
        # + ε I: a block whose kept columns no longer span 6-D stays factorable (a penalty on
        # G_k λ_k − r_k of weight 1/ε); the residual check decides whether the result holds.
        L, info = torch.linalg.cholesky_ex(Gd @ Gt.transpose(-1, -2) + _REG * eye6)  # (M,K,6,6)
        good = (info == 0).all(1)
        L = torch.where(good[:, None, None, None], L, eye6)
        BWw = torch.cholesky_solve(torch.cat([Wt, w0t[..., None]], -1), L)  # B⁻¹[W, w0]: (M,K,6,4)
        BW, Bw = BWw[..., :3], BWw[..., 3:]
        WBWw = (Wt.transpose(-1, -2) @ BWw).sum(1)  # (M,3,4)
        x = torch.linalg.solve_ex(eye + WBWw[..., :3], -WBWw[..., 3:])[0][..., 0]  # (M,3)
        r = BW @ x[:, None, :, None] + Bw  # B⁻¹(W x + w0)
        lam = (Gd.transpose(-1, -2) @ r)[..., 0]  # (M,K,c)
        idx = torch.arange(N) if todo is None else todo
        resid, xc, _ = (blocks if todo is None else blocks.select(todo)).residual(x, lam)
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
