"""Solve a batch of assembled LPs with proxsuite's dense solver.

The objective is zero (a pure feasibility LP): any feasible point is a certificate. The
verdict comes from proxsuite's status:

    PROXQP_SOLVED              -> FEASIBLE, if the answer re-verifies (residual check)
    PROXQP_PRIMAL_INFEASIBLE   -> INFEASIBLE, if its dual ray proves it (Farkas check)
    anything else              -> SOLVER_FAILED (iteration limit, numerical trouble)

A SOLVED answer whose equality residual or bound violation exceeds ``verify_tol`` is
counted as SOLVER_FAILED, never as feasible. The rule is ``verify``, which the certificate
fast path (certify.py) applies to its own points too.

Both verdicts must prove themselves. proxsuite's infeasibility test on these zero-objective
LPs fires early (often after one iteration, at its default tolerance) on some feasible
problems; ``farkas_margin`` checks the dual vectors it returns as a Farkas certificate. A claim
that does not pass is solved once more with a small proximal objective (H = ε·I, which does
not change the feasible set, ``resolve_regularization``): SOLVED (re-verified) becomes
FEASIBLE, a proven claim INFEASIBLE; a claim still unproven stays INFEASIBLE (the safe side
for a planner) and is counted as ``unproven_infeasible``.

Two solver paths (``FeasibilityConfig.solver``), same LP, same verdicts:

* ``"box"`` (default): ``proxqp.dense.solve_no_gil`` per case with proxsuite's native box
  constraints for the bounds on z, over a pool of ``num_threads`` Python threads (the
  call releases the GIL). Faster than the BatchQP path (docs/benchmarks.md), because the
  71 bound rows do not enter the dense factorisations as general inequalities.
* ``"batchqp"``: ``BatchQP.init_qp_in_place`` + ``solve_in_parallel``. ``init_qp_in_place``
  cannot enable box constraints, so the bounds on z become identity rows of C.
"""

from __future__ import annotations

import functools
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import proxsuite
import torch

from deepgait_warp.feasibility.assembly import LPBatch
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, SOLVER_FAILED

_dense = proxsuite.proxqp.dense
_OUT = proxsuite.proxqp.QPSolverOutput
# Cases per thread below which another thread costs more than it saves.
PARALLEL_MIN_BATCH = 16


@functools.cache
def _pool(threads: int) -> ThreadPoolExecutor:
    """One thread team per size, kept for the process: starting threads per call costs more than small solves."""
    return ThreadPoolExecutor(threads, thread_name_prefix="proxsuite")


def _verdict(status_enum) -> int:
    if status_enum == _OUT.PROXQP_SOLVED:
        return FEASIBLE
    if status_enum == _OUT.PROXQP_PRIMAL_INFEASIBLE:
        return INFEASIBLE
    return SOLVER_FAILED


def _solve_box(A, b, C, lo, up, zl, zu, cfg, regularization: float = 0.0):
    N, n_eq, n = A.shape
    n_in = C.shape[1]
    g = np.zeros(n)
    H = regularization * np.eye(n)

    def run(indices):
        out = []
        for i in indices:
            res = _dense.solve_no_gil(H=H, g=g, A=A[i], b=b[i], C=C[i], l=lo[i], u=up[i], l_box=zl[i], u_box=zu[i],
                                      eps_abs=cfg.eps_abs, eps_rel=0.0, max_iter=cfg.max_iter, rho=cfg.rho,
                                      compute_preconditioner=False)  # rows are scaled by hand
            out.append((_verdict(res.info.status), res.x, res.y, res.z[:n_in]))
        return out

    threads = min(cfg.num_threads, math.ceil(N / PARALLEL_MIN_BATCH))
    if threads <= 1:
        results = run(range(N))
    else:
        chunks = np.array_split(np.arange(N), threads)
        results = [r for part in _pool(threads).map(run, chunks) for r in part]
    status = np.array([r[0] for r in results], dtype=np.int64)
    stack = lambda k, width: np.stack([r[k] for r in results]) if N else np.zeros((0, width))  # noqa: E731
    return status, stack(1, n), stack(2, n_eq), stack(3, n_in)


def _solve_batchqp(A, b, C, lo, up, zl, zu, cfg):
    N, n_eq, n = A.shape
    n_in = C.shape[1]
    H = np.zeros((n, n))
    g = np.zeros(n)
    C_all = np.empty((N, n_in + n, n))
    C_all[:, :n_in] = C
    C_all[:, n_in:] = np.eye(n)
    l_all = np.concatenate([lo, zl], 1)
    u_all = np.concatenate([up, zu], 1)
    parallel = N >= PARALLEL_MIN_BATCH and cfg.num_threads > 1
    batch = _dense.BatchQP(N) if parallel else None
    qps = []
    for i in range(N):  # proxsuite has no batched init: one call per case (data already assembled)
        qp = batch.init_qp_in_place(n, n_eq, n_in + n) if parallel else _dense.QP(n, n_eq, n_in + n)
        s = qp.settings
        s.eps_abs = cfg.eps_abs
        s.eps_rel = 0.0
        s.max_iter = cfg.max_iter
        s.default_rho = cfg.rho
        qp.init(H, g, A[i], b[i], C_all[i], l_all[i], u_all[i], compute_preconditioner=False)
        if not parallel:
            qp.solve()
            qps.append(qp)
    if parallel:
        _dense.solve_in_parallel(batch, cfg.num_threads)
    status = np.full(N, SOLVER_FAILED, dtype=np.int64)
    z = np.full((N, n), np.nan)
    y = np.zeros((N, n_eq))
    w = np.zeros((N, n_in))
    for i in range(N):
        res = batch.get(i).results if parallel else qps[i].results
        status[i] = _verdict(res.info.status)
        z[i], y[i], w[i] = res.x, res.y, res.z[:n_in]  # the bound rows' duals are recomputed by farkas_margin
    return status, z, y, w


def verify(lp: LPBatch, z: torch.Tensor, index: torch.Tensor | None = None):
    """The re-verification rule for a proxsuite answer: ``LPBlocks.residual``, the rule the
    certificate fast path (certify.py) applies to its own points.

    z (M, n) for the cases ``index`` of ``lp`` (all when None) is clipped to the bounds; it
    passes if the equality residual and the violation of the geometric rows are both within
    ``tol``. Returns residual (M,) and the clipped z. The solver path rejects ``residual > tol``;
    the certificate path accepts only ``residual <= tol`` (so a NaN never certifies).
    """
    blocks = lp.blocks if index is None else lp.blocks.select(index)
    resid, x, lam = blocks.residual(*lp.unpack(z))
    return resid, lp.pack(x, lam)


def farkas_margin(lp: LPBatch, y: torch.Tensor, w: torch.Tensor, index: torch.Tensor | None = None) -> torch.Tensor:
    """(M,) how well (y, w) proves the cases ``index`` of ``lp`` infeasible; > 0 proves it.

    For A z = b, l <= C z <= u, z_lower <= z <= z_upper: take the bound duals v = −(Aᵀy + Cᵀw),
    so that Aᵀy + Cᵀw + v = 0 holds exactly; every feasible z would then give
    0 = bᵀy + wᵀCz + vᵀz >= bᵀy + Σ(w⁺l − w⁻u) + Σ(v⁺z_lower − v⁻z_upper). A positive right
    side is a contradiction, i.e. a proof. Both signs of the ray are tried; the margin is
    divided by |y|₁ + |w|₁, so it does not depend on the ray's length.
    """
    pick = (lambda t: t) if index is None else (lambda t: t[index])  # noqa: E731
    A, b, C, lo, up = pick(lp.A), pick(lp.b), pick(lp.C), pick(lp.l), pick(lp.u)
    zl, zu = pick(lp.z_lower), pick(lp.z_upper)
    best = torch.full((y.shape[0],), -math.inf, dtype=torch.float64)
    for sign in (1.0, -1.0):
        yy, ww = sign * y, sign * w
        v = -((A.transpose(1, 2) @ yy[..., None])[..., 0] + (C.transpose(1, 2) @ ww[..., None])[..., 0])
        value = ((b * yy).sum(1) + (ww.clamp_min(0) * lo).sum(1) - ((-ww).clamp_min(0) * up).sum(1)
                 + (v.clamp_min(0) * zl).sum(1) - ((-v).clamp_min(0) * zu).sum(1))
        scale = (yy.abs().sum(1) + ww.abs().sum(1)).clamp_min(1e-300)
        best = torch.maximum(best, torch.nan_to_num(value / scale, nan=-math.inf))
    return best


def _accept_solved(lp: LPBatch, cfg: FeasibilityConfig, status: np.ndarray, z: np.ndarray, rows: np.ndarray) -> None:
    """FEASIBLE answers among ``rows`` must re-verify (``verify``), else SOLVER_FAILED."""
    ok = rows[status[rows] == FEASIBLE]
    if ok.size:
        resid, zz = verify(lp, torch.from_numpy(z[ok]), torch.from_numpy(ok))
        z[ok] = zz.numpy()
        bad = ok[(resid > cfg.verify_tol).numpy()]
        status[bad] = SOLVER_FAILED


def _unproven(lp: LPBatch, cfg: FeasibilityConfig, status, y, w, rows: np.ndarray) -> np.ndarray:
    claims = rows[status[rows] == INFEASIBLE]
    if not claims.size:
        return claims
    margin = farkas_margin(lp, torch.from_numpy(y[claims]), torch.from_numpy(w[claims]), torch.from_numpy(claims))
    return claims[(margin <= cfg.farkas_tol).numpy()]


def solve_batch(lp: LPBatch, cfg: FeasibilityConfig):
    """Returns status (N,) int, z (N, n) float64 (NaN rows where not FEASIBLE) and a mask (N,)
    bool of the INFEASIBLE verdicts left unproven (see the module doc)."""
    A, b, C = lp.A.numpy(), lp.b.numpy(), lp.C.numpy()
    lo, up = lp.l.numpy(), lp.u.numpy()
    zl, zu = lp.z_lower.numpy(), lp.z_upper.numpy()
    solver = _solve_box if cfg.solver == "box" else _solve_batchqp
    status, z, y, w = solver(A, b, C, lo, up, zl, zu, cfg)
    every = np.arange(status.shape[0])
    _accept_solved(lp, cfg, status, z, every)
    unproven = _unproven(lp, cfg, status, y, w, every)
    if unproven.size and cfg.resolve_regularization > 0:
        sub = (A[unproven], b[unproven], C[unproven], lo[unproven], up[unproven], zl[unproven], zu[unproven])
        status[unproven], z[unproven], y[unproven], w[unproven] = _solve_box(
            *sub, cfg, regularization=cfg.resolve_regularization)
        _accept_solved(lp, cfg, status, z, unproven)
        # a second solve that fails (outright, or SOLVED without re-verifying) leaves the first,
        # unproven INFEASIBLE in place; its (y, w) prove nothing, so it is counted below
        status[unproven] = np.where(status[unproven] == SOLVER_FAILED, INFEASIBLE, status[unproven])
        unproven = _unproven(lp, cfg, status, y, w, unproven)
    z = np.where((status == FEASIBLE)[:, None], z, np.nan)
    unproven_mask = np.zeros(status.shape[0], dtype=bool)
    unproven_mask[unproven] = True
    return status, z, unproven_mask
