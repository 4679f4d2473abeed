"""Transitions at the robot's real stance that only the reach model decided wrongly before:
CoM shifts into the remaining support triangle, and a foot landing ahead while the CoM moves.
Feet at (±0.34, ±0.24, 0), base 0.5 m high, 0.6 s per phase, μ = 0.7; each case also mirrored
(left ↔ right), translated and turned, where it must keep its verdict."""

from __future__ import annotations

import itertools
import math

import pytest
import torch

from deepgait_warp.feasibility import FEASIBLE, INFEASIBLE, FeasibilityConfig, check_transitions
from deepgait_warp.phases import SupportPhase

FEET_M = torch.tensor([[0.34, 0.24, 0.0], [0.34, -0.24, 0.0], [-0.34, 0.24, 0.0], [-0.34, -0.24, 0.0]],
                      dtype=torch.float64)
MIRROR_LEG = (1, 0, 3, 2)  # LF <-> RF, LH <-> RH
HEIGHT_M, PHASE_S, MU = 0.5, 0.6, 0.7


def _crawl_cases():
    """(lifted foot, CoM shift xy, expected): 4 feet -> 3, CoM shifted 5 cm diagonally.

    Feasible exactly when the shift moves the CoM into the triangle of the remaining feet."""
    cases = []
    for lift, (sx, sy) in itertools.product(range(4), itertools.product((1, -1), (1, -1))):
        shift = torch.tensor([0.05 * sx, 0.05 * sy], dtype=torch.float64)
        a, b = [FEET_M[f, :2] for f in range(4) if f != lift and f != 3 - lift]  # the diagonal's feet
        side = lambda p: float((b - a)[0] * (p - a)[1] - (b - a)[1] * (p - a)[0])  # noqa: E731
        into = side(shift) * side(FEET_M[lift, :2]) < 0  # opposite side of the diagonal from the lifted foot
        cases.append((lift, shift, FEASIBLE if into else INFEASIBLE))
    return cases


def _transform(points: torch.Tensor, yaw: float, offset: tuple[float, float, float], mirror: bool) -> torch.Tensor:
    p = points.clone()
    if mirror:
        p[..., 1] = -p[..., 1]
    c, s = math.cos(yaw), math.sin(yaw)
    rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    return p @ rot.T + torch.tensor(offset, dtype=torch.float64)


def _phases(base0, base1, feet0, feet1, contacts0, contacts1, yaw, offset, mirror):
    n = base0.shape[0]
    legs = list(MIRROR_LEG) if mirror else [0, 1, 2, 3]
    tf = lambda p: _transform(p, yaw, offset, mirror)  # noqa: E731
    rpy = torch.zeros(n, 3, dtype=torch.float64)
    rpy[:, 2] = yaw
    still = torch.zeros(n, 3, dtype=torch.float64)
    dur = torch.full((n,), PHASE_S, dtype=torch.float64)
    # Mirroring relabels the legs: the foot that was LF is now RF, and so on.
    prev = SupportPhase.from_rpy(rpy, tf(base0), still, tf(feet0)[:, legs], contacts0[:, legs], dur, dur)
    nxt = SupportPhase.from_rpy(rpy, tf(base1), still, tf(feet1)[:, legs], contacts1[:, legs], dur, dur)
    return prev, nxt


def _landing_case(yaw, offset, mirror):
    """3 -> 4 feet: LF lands 0.15 m ahead while the CoM moves 5 cm forward over the hind feet."""
    feet0 = FEET_M.clone()[None]
    feet1 = feet0.clone()
    feet1[0, 0, 0] += 0.15
    base0 = torch.tensor([[-0.05, -0.05, HEIGHT_M]], dtype=torch.float64)
    base1 = torch.tensor([[0.0, -0.05, HEIGHT_M]], dtype=torch.float64)
    return _phases(base0, base1, feet0, feet1, torch.tensor([[False, True, True, True]]),
                   torch.ones(1, 4, dtype=torch.bool), yaw, offset, mirror)


TRANSFORMS = [(0.0, (0.0, 0.0, 0.0), False), (0.0, (0.0, 0.0, 0.0), True), (0.9, (2.5, -1.3, 0.4), False),
              (-2.4, (-4.0, 3.0, -0.2), True), (math.pi, (0.7, 0.7, 1.1), False)]


@pytest.mark.parametrize("mode", ["discrete", "continuous"])
@pytest.mark.parametrize("yaw,offset,mirror", TRANSFORMS)
def test_crawl_lift_with_com_shift_into_the_triangle(mode, yaw, offset, mirror):
    cases = _crawl_cases()
    n = len(cases)
    base0 = torch.tensor([[0.0, 0.0, HEIGHT_M]], dtype=torch.float64).expand(n, 3).clone()
    base1 = base0.clone()
    contacts1 = torch.ones(n, 4, dtype=torch.bool)
    for i, (lift, shift, _) in enumerate(cases):
        base1[i, :2] = shift
        contacts1[i, lift] = False
    feet = FEET_M.expand(n, 4, 3)
    prev, nxt = _phases(base0, base1, feet, feet, torch.ones(n, 4, dtype=torch.bool), contacts1, yaw, offset, mirror)
    result = check_transitions(prev, nxt, mu=MU, config=FeasibilityConfig(mode=mode))
    expected = [e for _, _, e in cases]
    assert result.status.tolist() == expected
    assert expected.count(FEASIBLE) == 8


@pytest.mark.parametrize("mode", ["discrete", "continuous"])
@pytest.mark.parametrize("yaw,offset,mirror", TRANSFORMS)
def test_foot_lands_ahead_while_the_com_moves(mode, yaw, offset, mirror):
    """3 -> 4 feet: LF lands 0.15 m ahead while the CoM moves 5 cm forward over the hind feet."""
    prev, nxt = _landing_case(yaw, offset, mirror)
    assert check_transitions(prev, nxt, mu=MU, config=FeasibilityConfig(mode=mode)).status.tolist() == [FEASIBLE]


def test_a_false_infeasibility_claim_of_proxsuite_is_caught_and_solved_again(monkeypatch):
    """With a tighter box (x, y ±0.177 m, z <= 0.527 m) proxsuite answers PRIMAL_INFEASIBLE after one
    iteration on the mirrored landing case, which HiGHS solves: the claim fails the Farkas check,
    and the second solve finds the feasible point."""
    import numpy as np
    from scipy.optimize import linprog

    from deepgait_warp.feasibility import assembly
    from deepgait_warp.robot.reach import ReachLimits

    tight = ReachLimits(radius_m=0.556, z_max_m=0.5268)
    monkeypatch.setattr(assembly, "DEFAULT_REACH", tight)
    prev, nxt = _landing_case(0.0, (0.0, 0.0, 0.0), True)
    cfg = FeasibilityConfig(mode="discrete", samples_per_phase=3)
    lp = assembly.assemble(assembly.make_transition(prev, nxt, torch.tensor([MU], dtype=torch.float64), cfg), cfg)
    A, b, C, lo, up, zl, zu = (t[0].numpy() for t in (lp.A, lp.b, lp.C, lp.l, lp.u, lp.z_lower, lp.z_upper))
    highs = linprog(np.zeros(A.shape[1]), A_ub=np.vstack([C, -C]), b_ub=np.r_[np.minimum(up, 1e9), np.minimum(-lo, 1e9)],
                    A_eq=A, b_eq=b, bounds=list(zip(zl, zu)), method="highs")
    assert highs.status == 0  # feasible

    # the LP path alone (the certificate's chord pass finds this point without an LP)
    lp_only = dict(mode="discrete", samples_per_phase=3, certificate_fast_path=False)
    kept = check_transitions(prev, nxt, mu=MU, config=FeasibilityConfig(**lp_only, resolve_regularization=0.0))
    assert kept.status.tolist() == [INFEASIBLE] and kept.counts["unproven_infeasible"] == 1
    solved = check_transitions(prev, nxt, mu=MU, config=FeasibilityConfig(**lp_only))
    assert solved.status.tolist() == [FEASIBLE] and solved.counts["unproven_infeasible"] == 0
    certified = check_transitions(prev, nxt, mu=MU, config=cfg)
    assert certified.status.tolist() == [FEASIBLE] and certified.counts["certified"] == 1
