"""Transition feasibility: verdicts that physics decides, invariances, certificate checks."""

import math

import numpy as np
import pytest
import torch
from scipy.optimize import nnls

from deepgait_warp.feasibility import (FEASIBLE, INFEASIBLE, SOLVER_FAILED, FeasibilityConfig,
                                       check_transitions)
from deepgait_warp.feasibility import bezier
from deepgait_warp.feasibility.bench import random_crawl_steps
from deepgait_warp.phases import SupportPhase

FEET = [[0.34, 0.2, 0.0], [0.34, -0.2, 0.0], [-0.34, 0.2, 0.0], [-0.34, -0.2, 0.0]]
ALL, NO_LF = [1, 1, 1, 1], [0, 1, 1, 1]
MASS = FeasibilityConfig().mass_kg


def phase(pos, contacts, t_elapsed, t_switch, vel=(0, 0, 0), feet=FEET, yaw=0.0):
    return SupportPhase.from_rpy([0, 0, yaw], pos, vel, feet, contacts, t_elapsed, t_switch)


def verdict(prev, nxt, mu=0.7, **cfg):
    return check_transitions(prev, nxt, mu, FeasibilityConfig(**cfg))


CASES = {
    # name: (prev, nxt, mu, expected status)
    "static_4_feet": (phase([0, 0, 0.5], ALL, 0.5, 0.5), phase([0, 0, 0.5], ALL, 0.5, 0.5), 0.7, FEASIBLE),
    "lift_com_outside_triangle": (phase([0.05, 0.05, 0.5], ALL, 0.5, 0.3),
                                  phase([0.05, 0.05, 0.5], NO_LF, 0.3, 0.5), 0.7, INFEASIBLE),
    "slow_crawl_shift_first": (phase([0, 0, 0.5], ALL, 0.5, 1.0),
                               phase([-0.06, -0.06, 0.5], NO_LF, 0.5, 0.5), 0.7, FEASIBLE),
    "fast_shift_mu_0.2": (phase([-0.06, 0, 0.5], ALL, 0.5, 0.25), phase([0.06, 0, 0.5], ALL, 0.25, 0.5),
                          0.2, INFEASIBLE),
    "fast_shift_mu_1.0": (phase([-0.06, 0, 0.5], ALL, 0.5, 0.25), phase([0.06, 0, 0.5], ALL, 0.25, 0.5),
                          1.0, FEASIBLE),
}


@pytest.mark.parametrize("mode", ["discrete", "continuous"])
def test_verdicts(mode):
    prev = SupportPhase.cat([c[0] for c in CASES.values()])
    nxt = SupportPhase.cat([c[1] for c in CASES.values()])
    mu = torch.tensor([c[2] for c in CASES.values()], dtype=torch.float64)
    res = verdict(prev, nxt, mu, mode=mode)
    expected = [c[3] for c in CASES.values()]
    assert res.status.tolist() == expected, dict(zip(CASES, res.status.tolist()))
    assert torch.equal(res.feasible, res.status == FEASIBLE)
    assert torch.isfinite(res.com_control_point[res.feasible]).all()
    assert torch.isnan(res.com_control_point[~res.feasible]).all()
    assert res.counts["solver_failed"] == 0 and res.counts["total"] == len(expected)


def test_com_far_outside_support_is_infeasible():
    # 0.5 m outside the support polygon: rejected (here already by the kinematic pre-filter) ...
    res = verdict(phase([0.85, 0, 0.5], ALL, 0.5, 0.5), phase([0.85, 0, 0.5], ALL, 0.5, 0.5))
    assert res.status.tolist() == [INFEASIBLE]
    # ... and by the LP alone, with the kinematic limits out of the way
    res = verdict(phase([0.85, 0, 0.5], ALL, 0.5, 0.5), phase([0.85, 0, 0.5], ALL, 0.5, 0.5), check_reach=False)
    assert res.status.tolist() == [INFEASIBLE]


def test_foothold_beyond_reach_is_infeasible():
    far = [list(f) for f in FEET]
    far[0] = [1.2, 0.2, 0.0]
    res = verdict(phase([0, 0, 0.5], NO_LF, 0.5, 0.5), phase([-0.02, -0.02, 0.5], ALL, 0.5, 0.5, feet=far))
    assert res.status.tolist() == [INFEASIBLE] and res.counts["prefiltered"] == 1


def test_two_contact_stance_runs():
    # a trot-like lift of the LF-RH diagonal pair; verdicts near the boundary are fragile, we only ask
    # that it is decided (no solver failure) and that a feasible answer comes with a point
    res = verdict(phase([0, 0, 0.5], ALL, 0.5, 0.3), phase([0, 0, 0.5], [0, 1, 1, 0], 0.3, 0.3))
    assert res.counts["solver_failed"] == 0
    assert res.status.tolist() == [FEASIBLE]


def test_two_contact_margin_is_the_documented_moment_slack():
    # CoM 2.7 mm off the diagonal support line at rest: 0.8 N·m about the line, inside the
    # default 1.5 N·m slack; 13 mm (4 N·m) is outside it; with no slack both are infeasible
    def case(off):
        return phase([off, off, 0.5], ALL, 0.5, 0.3), phase([off, off, 0.5], [0, 1, 1, 0], 0.3, 0.3)
    prev = SupportPhase.cat([case(0.002)[0], case(0.01)[0]])
    nxt = SupportPhase.cat([case(0.002)[1], case(0.01)[1]])
    assert verdict(prev, nxt).status.tolist() == [FEASIBLE, INFEASIBLE]
    assert verdict(prev, nxt, two_contact_slack_nm=0.0).status.tolist() == [INFEASIBLE, INFEASIBLE]


def test_bad_api_input_raises():
    from deepgait_warp.errors import UserInputError
    a, b = CASES["static_4_feet"][:2]
    with pytest.raises(UserInputError, match="mu"):
        check_transitions(a, b, mu=-1.0)
    bad = b.clone()
    bad.feet[0, 1, 2] = float("nan")
    with pytest.raises(UserInputError, match="nxt.feet"):
        check_transitions(a, bad)


def _transform(ph: SupportPhase, yaw: float, shift) -> SupportPhase:
    c, s = math.cos(yaw), math.sin(yaw)
    Rz = torch.tensor([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=torch.float64)
    shift = torch.tensor(shift, dtype=torch.float64)
    return SupportPhase(Rz @ ph.base_rotation, ph.base_position @ Rz.T + shift, ph.base_velocity @ Rz.T,
                        ph.feet @ Rz.T + shift, ph.contacts.clone(), ph.t_elapsed.clone(), ph.t_switch.clone())


def test_translation_and_yaw_invariance():
    rp, rn = random_crawl_steps(40, seed=3)
    prev = SupportPhase.cat([c[0] for c in CASES.values()] + [rp])
    nxt = SupportPhase.cat([c[1] for c in CASES.values()] + [rn])
    mu = torch.tensor([c[2] for c in CASES.values()] + [0.7] * 40, dtype=torch.float64)
    base = verdict(prev, nxt, mu)
    assert base.counts["feasible"] > 0 and base.counts["infeasible"] > 0  # a mix
    for yaw, shift in [(0.0, [3.0, -2.0, 0.7]), (1.1, [0.0, 0.0, 0.0]), (-2.5, [-5.0, 1.0, -0.3])]:
        moved = verdict(_transform(prev, yaw, shift), _transform(nxt, yaw, shift), mu)
        assert moved.status.tolist() == base.status.tolist()


def _stance_generators(feet, contacts, mu, yaw):
    th = math.pi / 4 + 2 * math.pi * np.arange(4) / 4
    local = np.stack([mu * np.sin(th), mu * np.cos(th), np.ones(4)], 1)
    c, s = math.cos(yaw), math.sin(yaw)
    g = local @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    cols = [np.r_[gj, np.cross(p, gj)] for p, on in zip(feet, contacts) if on for gj in g]
    return np.array(cols).T


def _max_cone_violation(prev, nxt, point, mu, num=200):
    """Largest nnls residual (N) of the wrench along the curve, against the friction cones directly."""
    T = float(prev.t_switch[0] + nxt.t_elapsed[0])
    c0, c1 = prev.base_position, nxt.base_position
    pts = bezier.control_points(c0, prev.base_velocity, c1, nxt.base_velocity, torch.tensor([T], dtype=torch.float64))
    t = torch.linspace(0, T, num, dtype=torch.float64)
    com, acc = bezier.evaluate(pts, point, torch.tensor([T], dtype=torch.float64), (t / T)[None])
    gvec = np.array([0, 0, -9.81])
    yaw_old, yaw_new = float(prev.yaw()[0]), float(nxt.yaw()[0])
    worst = 0.0
    t_s = float(prev.t_switch[0])
    for k in range(num):
        c, a = com[0, k].numpy(), acc[0, k].numpy()
        w = np.r_[MASS * (a - gvec), MASS * np.cross(c, a - gvec)]
        if t[k] < t_s - 1e-12:
            G = _stance_generators(prev.feet[0].numpy(), prev.contacts[0].numpy(), mu, yaw_old)
        elif t[k] > t_s + 1e-12:
            G = _stance_generators(nxt.feet[0].numpy(), nxt.contacts[0].numpy(), mu, yaw_new)
        else:
            common = (prev.contacts[0] & nxt.contacts[0]).numpy()
            G = _stance_generators(prev.feet[0].numpy(), common, mu, yaw_old)
        _, resid = nnls(G, w)
        worst = max(worst, resid)
    return worst


def test_feasible_curves_keep_the_wrench_in_the_cone():
    weight = MASS * 9.81
    names = ["static_4_feet", "slow_crawl_shift_first", "fast_shift_mu_1.0"]
    for name in names:
        prev, nxt, mu, _ = CASES[name]
        res = verdict(prev, nxt, mu, mode="continuous")
        assert bool(res.feasible[0])
        # continuous mode: the convex-hull property makes it hold at every instant
        assert _max_cone_violation(prev, nxt, res.com_control_point, mu) < 1e-3 * weight, name
    prev, nxt = random_crawl_steps(12, seed=5)
    res = verdict(prev, nxt, mode="continuous")
    for i in torch.nonzero(res.feasible).squeeze(-1).tolist():
        assert _max_cone_violation(prev.select(i), nxt.select(i), res.com_control_point[i:i + 1], 0.7) < 1e-3 * weight


def test_solver_failures_are_counted_not_feasible():
    prev, nxt = random_crawl_steps(30, seed=7)
    res = verdict(prev, nxt, max_iter=1)  # far too few iterations for most cases
    assert res.counts["solver_failed"] > 0
    failed = res.status == SOLVER_FAILED
    assert not res.feasible[failed].any() and torch.isnan(res.com_control_point[failed]).all()
    assert sum(res.counts[k] for k in ("feasible", "infeasible", "solver_failed")) == 30


def test_batched_matches_one_by_one():
    prev, nxt = random_crawl_steps(20, seed=11)
    res = verdict(prev, nxt)
    for i in range(20):
        assert int(verdict(prev.select(i), nxt.select(i)).status[0]) == int(res.status[i])


@pytest.mark.parametrize("mode", ["discrete", "continuous"])
def test_proxsuite_verdicts_match_highs(mode):
    """The same assembled LPs, solved by scipy's HiGHS: same verdicts as proxsuite."""
    from scipy.optimize import linprog

    from deepgait_warp.feasibility import assembly
    from deepgait_warp.feasibility.check import _prefilter
    from deepgait_warp.feasibility.solve import solve_batch

    cfg = FeasibilityConfig(mode=mode)
    prev, nxt = random_crawl_steps(60 if mode == "discrete" else 20, seed=13)
    mu = torch.full((len(prev),), 0.7, dtype=torch.float64)
    tr = assembly.make_transition(prev, nxt, mu, cfg)
    # What check_transitions hands to the solver: the cases its pre-filter and kinematic screen do
    # not answer (kinematic rows no x can satisfy, where proxsuite may not converge).
    keep = torch.nonzero(~_prefilter(prev, nxt, cfg)).squeeze(-1)
    keep = keep[~assembly.build_blocks(tr.select(keep), cfg).kinematics_empty()]
    assert len(keep) >= len(prev) // 3
    lp = assembly.assemble(tr.select(keep), cfg)
    status, _, _ = solve_batch(lp, cfg)
    for i in range(len(keep)):
        A, b, C, lo, up, zl, zu = (t[i].numpy() for t in (lp.A, lp.b, lp.C, lp.l, lp.u, lp.z_lower, lp.z_upper))
        assert int(status[i]) != SOLVER_FAILED, i
        res = linprog(np.zeros(A.shape[1]), A_ub=np.vstack([C, -C]), b_ub=np.r_[np.minimum(up, 1e9), np.minimum(-lo, 1e9)],
                      A_eq=A, b_eq=b, bounds=list(zip(zl, zu)), method="highs")
        assert res.status in (0, 2)
        assert int(status[i]) == (FEASIBLE if res.status == 0 else INFEASIBLE), i


def test_solver_paths_agree():
    prev, nxt = random_crawl_steps(48, seed=17)
    box = verdict(prev, nxt, solver="box")
    batch = verdict(prev, nxt, solver="batchqp")
    assert box.status.tolist() == batch.status.tolist()
    assert box.counts["solver_failed"] == 0


def _tiny_lp(total: float):
    """z1 + z2 = total with 0 <= z <= 1 and one row 0 <= z1 - z2 <= 0.5 (float64 LPBatch, N=1)."""
    from deepgait_warp.feasibility.assembly import LPBatch

    t = lambda v: torch.tensor([v], dtype=torch.float64)  # noqa: E731
    return LPBatch(A=t([[1.0, 1.0]]), b=t([total]), C=t([[1.0, -1.0]]), l=t([0.0]), u=t([0.5]),
                   z_lower=t([0.0, 0.0]), z_upper=t([1.0, 1.0]))


def test_farkas_margin_proves_infeasibility_and_nothing_else():
    from deepgait_warp.feasibility.solve import farkas_margin

    y = torch.tensor([[-1.0]], dtype=torch.float64)
    w = torch.zeros(1, 1, dtype=torch.float64)
    # z1 + z2 = 3 cannot hold with z <= 1: y = -1 is a certificate (either sign of the ray counts).
    assert float(farkas_margin(_tiny_lp(3.0), y, w)) > 0.1
    assert float(farkas_margin(_tiny_lp(3.0), -y, w)) > 0.1
    # A feasible LP (z = (0.75, 0.75)) has no certificate: no ray may pass.
    gen = torch.Generator().manual_seed(0)
    for _ in range(200):
        yy = torch.randn(1, 1, generator=gen, dtype=torch.float64)
        ww = torch.randn(1, 1, generator=gen, dtype=torch.float64)
        assert float(farkas_margin(_tiny_lp(1.5), yy, ww)) <= 1e-12


def test_every_infeasible_verdict_of_the_solver_is_proven_or_counted():
    """On random crawl steps the solver's INFEASIBLE answers that no certificate backs are counted,
    and rare (the pre-filter's answers need none: they are structural)."""
    prev, nxt = random_crawl_steps(200, seed=21)
    res = check_transitions(prev, nxt, mu=0.7, config=FeasibilityConfig(certificate_fast_path=False))
    assert res.counts["unproven_infeasible"] <= res.counts["infeasible"]
    assert res.counts["unproven_infeasible"] <= 0.02 * res.counts["total"]
