"""Cross-check against the reference implementation, hpp-bezier-com-traj (CROC's own code).

Optional: ``pip install -c requirements-lock.txt -c requirements-reference-lock.txt -e ".[reference]"``.
Nothing here imports the reference when the package is imported.

How the reference is loaded. Its Python modules live under ``site-packages/cmeel.prefix`` and
link to native libraries in ``cmeel.prefix/lib``, which the dynamic loader only searches when
``LD_LIBRARY_PATH`` names that folder *at process start* (setting os.environ later does not
help). So the reference runs in a child Python process (``python -m
deepgait_warp.feasibility.reference``) started with that variable; the parent sends the posed
problems as one .npz file and gets verdicts back. The child times only its own loop (one
``computeCOMTraj`` call per transition, problem set-up included, as the library is used), so
the process start does not enter the rate.

How a transition is posed (docs/feasibility.md, "Cross-check against hpp-bezier-com-traj"):

* two contact phases, the old stance for prev.t_switch, then the new stance for nxt.t_elapsed
  (a lift or a landing: the feet common to both are one of the two stances, so our zero-length
  switch phase is the shared end point of the two pieces, constrained by both; 3->3 swaps are
  not posed here);
* ``ConstraintFlag`` INIT_POS|INIT_VEL|END_VEL|END_POS: the same degree-4 curve as ours
  (P1 = c0 + dc0 T/4, P2 free, P3 = c1 - dc1 T/4);
* the continuous formulation (timeStep = -1, double description): every control point of the
  wrench curve split at the switch, like our "continuous" mode;
* no kinematic constraints (a ContactData without ``setKinematicConstraints`` has zero rows),
  no angular momentum, and the acceleration rows that the continuous formulation always adds
  set to ±``NO_ACC_BOUND_M_S2`` so that they do not bind: the reference decides on dynamics only;
* contacts with normal +z, μ and ``num_generators`` generators per contact. The library builds
  its tangents from the normal (t1 = n × y, t2 = n × t1), ours follow the phase's heading, so
  the problem is posed in the heading frame of prev (rotated by -yaw about z, translated to c0;
  gravity is along z, so this is an exact symmetry): for an even number of generators the two
  pyramids are then the same set of edges. Both phases must share one heading for that.
"""

from __future__ import annotations

import functools
import importlib.metadata as metadata
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.frames import heading_axes, wrap_angle
from deepgait_warp.phases import SupportPhase
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, SOLVER_FAILED

DISTRIBUTION = "hpp-bezier-com-traj"
INSTALL_HINT = ('the reference library hpp-bezier-com-traj is not installed: pip install -c requirements-lock.txt '
                '-c requirements-reference-lock.txt -e ".[reference]"')
# The continuous formulation always bounds |c̈| per axis (default 10 m/s²); this bound is far beyond
# anything a 0.4-1.6 s crawl step asks for, so only the wrench cone decides.
NO_ACC_BOUND_M_S2 = 1e3
GRAVITY_M_S2 = 9.81
# Retries with perturbed inputs when cddlib cannot convert a cone (the library's max_num_cdd_trials).
CDD_PERTURBED_TRIALS = 10
# Same-heading test for posing both phases in one frame (rad).
HEADING_TOL_RAD = 1e-6


class ReferenceUnavailable(RuntimeError):
    """The reference library was asked for but cannot be loaded."""


def _cmeel_lib_dir() -> Path | None:
    """The reference's native library folder (site-packages/cmeel.prefix/lib), or None."""
    try:
        dist = metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return None
    lib = Path(dist.locate_file("cmeel.prefix/lib"))
    return lib if lib.is_dir() else None


def _child_env(lib_dir: Path) -> dict:
    env = dict(os.environ)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(lib_dir), env.get("LD_LIBRARY_PATH", "")) if p)
    # one thread: the reference is single-threaded per call, and the child must not compete with
    # the parent's own threads on a small machine
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


@functools.lru_cache(maxsize=1)
def _probe() -> str | None:
    """None if the reference imports in a child process; otherwise the reason (one line)."""
    lib_dir = _cmeel_lib_dir()
    if lib_dir is None:
        return INSTALL_HINT
    proc = subprocess.run([sys.executable, "-m", "deepgait_warp.feasibility.reference", "--probe"],
                          env=_child_env(lib_dir), capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return f"hpp-bezier-com-traj is installed but does not load ({last})"
    return None


def reference_available() -> bool:
    """True if hpp-bezier-com-traj is installed and loads (checked once per process, ~1 s)."""
    return _probe() is None


def unavailable_reason() -> str | None:
    """Why the reference cannot be used (one line), or None if it can."""
    return _probe()


def pose_problems(prev: SupportPhase, nxt: SupportPhase, mu) -> dict[str, np.ndarray]:
    """The reference's inputs for N lifts/landings, in prev's heading frame relative to c0.

    Returns arrays: c0, dc0, c1, dc1 (N,3); durations_s (N,2); contacts (N,2,4) bool and
    feet (N,2,4,3) for the two phases; mu (N,). Raises ValueError for a transition the
    two-phase problem cannot express (a 3->3 swap, different headings).
    """
    n = len(prev)
    if len(nxt) != n:
        raise ValueError(f"prev has {n} cases, nxt {len(nxt)}")
    prev, nxt = prev.to(dtype=torch.float64), nxt.to(dtype=torch.float64)
    common = prev.contacts & nxt.contacts
    lift_or_land = (common == prev.contacts).all(-1) | (common == nxt.contacts).all(-1)
    if not bool(lift_or_land.all()):
        raise ValueError("the reference cross-check poses lifts and landings only (no 3->3 swaps)")
    yaw0, yaw1 = prev.yaw(), nxt.yaw()
    dyaw = wrap_angle(yaw1 - yaw0)
    if bool((dyaw.abs() > HEADING_TOL_RAD).any()):
        raise ValueError("the reference cross-check needs both phases at one heading (its cone tangents are fixed)")
    rot_t = heading_axes(yaw0)  # world -> heading frame
    origin = prev.base_position  # our CoM is the base origin (zero com_offset_base_m)

    def to_local(p):  # (N,...,3) world points -> heading frame, relative to c0
        shape = p.shape
        q = (p - origin.view(n, *([1] * (len(shape) - 2)), 3)).reshape(n, -1, 3)
        return torch.einsum("nij,nkj->nki", rot_t, q).reshape(shape)

    def vec_local(v):
        return torch.einsum("nij,nj->ni", rot_t, v)

    mu_t = torch.as_tensor(mu, dtype=torch.float64).expand(n) if not torch.is_tensor(mu) or mu.dim() == 0 \
        else mu.to(torch.float64).reshape(n)
    return {
        "c0": np.zeros((n, 3)),
        "dc0": vec_local(prev.base_velocity).numpy(),
        "c1": to_local(nxt.base_position).numpy(),
        "dc1": vec_local(nxt.base_velocity).numpy(),
        "durations_s": torch.stack([prev.t_switch, nxt.t_elapsed], -1).numpy(),
        "contacts": torch.stack([prev.contacts, nxt.contacts], 1).numpy(),
        "feet": torch.stack([to_local(prev.feet), to_local(nxt.feet)], 1).numpy(),
        "mu": mu_t.numpy().copy(),
    }


@dataclass
class ReferenceResult:
    status: torch.Tensor  # (N,) int64 transition_status codes (the library's failures: SOLVER_FAILED)
    seconds: float  # wall time of the N computeCOMTraj calls (problem set-up included), child process
    cdd_perturbed: torch.Tensor  # (N,) bool: cddlib needed the perturbed retry for one of the cones
    errors: dict[int, str]  # case -> the library's error, for the SOLVER_FAILED ones

    @property
    def checks_per_s(self) -> float:
        return len(self.status) / max(self.seconds, 1e-12)


def check_transitions_reference(prev: SupportPhase, nxt: SupportPhase, mu,
                                config: FeasibilityConfig | None = None) -> ReferenceResult:
    """Verdicts of hpp-bezier-com-traj on N transitions, one ``computeCOMTraj`` call each.

    Returns a ReferenceResult: status (N,) with transition_status codes and the seconds the N
    calls took in the child process (``checks_per_s``). ``config`` supplies mass_kg, num_generators and min_duration_s; the rest
    of the formulation is the module doc's. Raises ReferenceUnavailable (one line) if the
    reference is not installed or does not load.
    """
    cfg = config or FeasibilityConfig()
    reason = _probe()
    if reason is not None:
        raise ReferenceUnavailable(reason)
    problems = pose_problems(prev, nxt, mu)
    with tempfile.TemporaryDirectory(prefix="deepgait_reference_") as tmp:
        path_in, path_out = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(path_in, **problems, mass_kg=np.float64(cfg.mass_kg),
                 num_generators=np.int64(cfg.num_generators), min_duration_s=np.float64(cfg.min_duration_s))
        proc = subprocess.run([sys.executable, "-m", "deepgait_warp.feasibility.reference", str(path_in),
                               str(path_out)], env=_child_env(_cmeel_lib_dir()), capture_output=True, text=True)
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"hpp-bezier-com-traj run failed: {last}")
        with np.load(path_out) as out:
            return ReferenceResult(torch.as_tensor(out["status"], dtype=torch.int64), float(out["seconds"]),
                                   torch.as_tensor(out["perturbed"]),
                                   {int(k): v for k, v in json.loads(str(out["errors"])).items()})


# --- the child process: the only place that imports the reference ------------------------------

def _child_solve(path_in: str, path_out: str) -> None:
    import ndcurves  # noqa: F401  (registers the Bézier curve type the result holds)
    from hpp_bezier_com_traj import SOLVER_QUADPROG, ContactData, ProblemData, computeCOMTraj
    from hpp_centroidal_dynamics import Equilibrium, EquilibriumAlgorithm, SolverLP

    with np.load(path_in) as npz:  # an NpzFile reads from disk on every access: load once
        data = {key: npz[key] for key in npz.files}
    n = data["c0"].shape[0]
    mass_kg, num_gen = float(data["mass_kg"]), int(data["num_generators"])
    min_duration_s = float(data["min_duration_s"])
    normals = {k: np.tile([0.0, 0.0, 1.0], (k, 1)) for k in range(5)}
    status = np.full(n, SOLVER_FAILED, dtype=np.int64)
    errors: dict[str, str] = {}
    perturbed = np.zeros(n, dtype=bool)

    def _phase_equilibrium(points, normals_k, mu, trials):
        eq = Equilibrium("phase", mass_kg, num_gen, SolverLP.SOLVER_LP_QPOASES, False, trials, False)
        ok = eq.setNewContacts(points, normals_k, mu, EquilibriumAlgorithm.EQUILIBRIUM_ALGORITHM_PP)
        return eq if ok else None

    t0 = time.perf_counter()
    for i in range(n):
        durations = data["durations_s"][i]
        if durations.sum() < min_duration_s:
            status[i] = INFEASIBLE  # as ours: no curve to fit
            continue
        try:
            pd = ProblemData()
            pd.constraints_.maxAcceleration_ = NO_ACC_BOUND_M_S2
            pd.useAngularMomentum_ = False
            ts = []
            for k in range(2):
                if durations[k] <= 0.0:
                    continue  # a zero-length phase: the other one holds from the start / to the end
                stance = data["contacts"][i, k]
                points = np.ascontiguousarray(data["feet"][i, k][stance])
                eq = _phase_equilibrium(points, normals[points.shape[0]], float(data["mu"][i]), 0)
                if eq is None:
                    # cddlib found the cone ill-formed; the library's own remedy is to retry with
                    # randomly perturbed inputs (μ, points, normals by up to 2e-3): count such cases
                    perturbed[i] = True
                    eq = _phase_equilibrium(points, normals[points.shape[0]], float(data["mu"][i]),
                                            CDD_PERTURBED_TRIALS)
                if eq is None:
                    raise RuntimeError("cddlib could not convert the contact cone")
                pd.addContact(ContactData(eq))  # addContact copies the phase
                ts.append(float(durations[k]))
            pd.c0_, pd.dc0_ = data["c0"][i], data["dc0"][i]
            pd.c1_, pd.dc1_ = data["c1"][i], data["dc1"][i]
            res = computeCOMTraj(pd, np.array(ts), -1.0, SOLVER_QUADPROG)
            status[i] = FEASIBLE if res.success else INFEASIBLE
        except Exception as exc:  # noqa: BLE001  (the library failing on one case is its verdict: no answer)
            status[i] = SOLVER_FAILED
            errors[str(i)] = f"{type(exc).__name__}: {exc}"[:300]
    seconds = time.perf_counter() - t0
    np.savez(path_out, status=status, seconds=np.float64(seconds), errors=np.array(json.dumps(errors)),
             perturbed=perturbed)


def _main(argv: list[str]) -> int:
    if argv == ["--probe"]:
        import hpp_bezier_com_traj  # noqa: F401
        import hpp_centroidal_dynamics  # noqa: F401
        print(json.dumps({"ok": True}))
        return 0
    if len(argv) != 2:
        print("usage: python -m deepgait_warp.feasibility.reference IN.npz OUT.npz | --probe", file=sys.stderr)
        return 2
    _child_solve(*argv)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
