"""Solve a batch of assembled LPs with proxsuite's dense solver.

The objective is zero (a pure feasibility LP): any feasible point is a certificate. The
verdict comes from proxsuite's status:

    PROXQP_SOLVED              -> FEASIBLE, if the answer re-verifies (residual check)
    PROXQP_PRIMAL_INFEASIBLE   -> INFEASIBLE
    anything else              -> SOLVER_FAILED (iteration limit, numerical trouble)

A SOLVED answer whose equality residual or bound violation exceeds ``verify_tol`` is
counted as SOLVER_FAILED, never as feasible. The rule is ``verify``, which the certificate
fast path (certify.py) applies to its own points too.

Two back-ends (``FeasibilityConfig.backend``), same LP, same verdicts:

* ``"box"`` (default): ``proxqp.dense.solve_no_gil`` per case with proxsuite's native box
  constraints for the bounds on z, over a pool of ``num_threads`` Python threads (the
  call releases the GIL). Measured 2–4× faster here than the BatchQP path, because the
  71 bound rows do not enter the dense factorisations as general inequalities.
* ``"batchqp"``: ``BatchQP.init_qp_in_place`` + ``solve_in_parallel``. ``init_qp_in_place``
  cannot enable box constraints, so the bounds on z become identity rows of C.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import proxsuite
import torch

from deepgait_warp.feasibility.assembly import LPBatch
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, SOLVER_FAILED

_dense = proxsuite.proxqp.dense
_OUT = proxsuite.proxqp.QPSolverOutput
# Below this many cases a thread team costs more than it saves: solve in-line.
PARALLEL_MIN_BATCH = 32


def _verdict(status_enum) -> int:
    if status_enum == _OUT.PROXQP_SOLVED:
        return FEASIBLE
    if status_enum == _OUT.PROXQP_PRIMAL_INFEASIBLE:
        return INFEASIBLE
    return SOLVER_FAILED


def _solve_box(A, b, C, lo, up, zl, zu, cfg):
    N, _, n = A.shape
    g = np.zeros(n)
    H = np.zeros((n, n))

    def run(indices):
        out = []
        for i in indices:
            res = _dense.solve_no_gil(H=H, g=g, A=A[i], b=b[i], C=C[i], l=lo[i], u=up[i], l_box=zl[i], u_box=zu[i],
                                      eps_abs=cfg.eps_abs, eps_rel=0.0, max_iter=cfg.max_iter,
                                      compute_preconditioner=False)  # rows are scaled by hand
            out.append((_verdict(res.info.status), res.x))
        return out

    threads = min(cfg.num_threads, max(1, N // PARALLEL_MIN_BATCH))
    if threads <= 1:
        results = run(range(N))
    else:
        chunks = np.array_split(np.arange(N), threads)
        with ThreadPoolExecutor(threads) as pool:
            results = [r for part in pool.map(run, chunks) for r in part]
    status = np.array([r[0] for r in results], dtype=np.int64)
    z = np.stack([r[1] for r in results]) if N else np.zeros((0, n))
    return status, z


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
        qp.init(H, g, A[i], b[i], C_all[i], l_all[i], u_all[i], compute_preconditioner=False)
        if not parallel:
            qp.solve()
            qps.append(qp)
    if parallel:
        _dense.solve_in_parallel(batch, cfg.num_threads)
    status = np.full(N, SOLVER_FAILED, dtype=np.int64)
    z = np.full((N, n), np.nan)
    for i in range(N):
        res = batch.get(i).results if parallel else qps[i].results
        status[i] = _verdict(res.info.status)
        z[i] = res.x
    return status, z


def verify(lp: LPBatch, z: torch.Tensor, index: torch.Tensor | None = None):
    """The re-verification rule every FEASIBLE answer must pass (proxsuite's or a certificate's).

    z (M, n) for the cases ``index`` of ``lp`` (all when None) is clipped to the box bounds;
    it passes if the equality residual and the violation of the inequality rows are both
    within ``tol``. Returns residual (M,) (the larger of the two) and the clipped z. The
    solver path rejects ``residual > tol``; the certificate path accepts only ``residual <= tol``
    (so a NaN never certifies).
    """
    pick = (lambda t: t) if index is None else (lambda t: t[index])  # noqa: E731
    zl, zu = pick(lp.z_lower), pick(lp.z_upper)
    zz = torch.minimum(torch.maximum(z, zl), zu)
    eq_res = ((pick(lp.A) @ zz[..., None])[..., 0] - pick(lp.b)).abs().amax(1)
    if lp.C.shape[1]:
        cz = (pick(lp.C) @ zz[..., None])[..., 0]
        in_res = torch.maximum(pick(lp.l) - cz, cz - pick(lp.u)).amax(1)
    else:
        in_res = torch.zeros_like(eq_res)
    return torch.maximum(eq_res, in_res), zz


def solve_batch(lp: LPBatch, cfg: FeasibilityConfig):
    """Returns status (N,) int and z (N, n) float64 (NaN rows where not FEASIBLE)."""
    A, b, C = lp.A.numpy(), lp.b.numpy(), lp.C.numpy()
    lo, up = lp.l.numpy(), lp.u.numpy()
    zl, zu = lp.z_lower.numpy(), lp.z_upper.numpy()
    solver = _solve_box if cfg.backend == "box" else _solve_batchqp
    status, z = solver(A, b, C, lo, up, zl, zu, cfg)
    z = np.where((status == FEASIBLE)[:, None], z, np.nan)

    ok = status == FEASIBLE
    if ok.any():
        idx = np.nonzero(ok)[0]
        resid, zz = verify(lp, torch.from_numpy(z[ok]), torch.from_numpy(idx))
        z[ok] = zz.numpy()
        bad = idx[(resid > cfg.verify_tol).numpy()]
        status[bad] = SOLVER_FAILED
        z[bad] = np.nan
    return status, z
