"""Cross-check of the feasibility LP against hpp-bezier-com-traj (the `reference` extra).

The slow test compares verdicts on random lifts and landings that dynamics, not reach, decide
(bench.dynamics_decided_steps). Without the reference installed it skips, unless
DEEPGAIT_REQUIRE_REFERENCE=1 (CI sets it), where a reference that does not load is a failure.
"""

from __future__ import annotations

import dataclasses
import math
import os

import pytest
import torch

from deepgait_warp.feasibility import FEASIBLE, INFEASIBLE, FeasibilityConfig, check_transitions
from deepgait_warp.feasibility import reference
from deepgait_warp.feasibility.bench import cross_check_reference, random_lift_land_steps, unbounded_com_box
from deepgait_warp.phases import SupportPhase

MIN_AGREEMENT = 0.95  # the criterion


def _require_reference() -> None:
    reason = reference.unavailable_reason()
    if reason is None:
        return
    if os.environ.get("DEEPGAIT_REQUIRE_REFERENCE") == "1":
        pytest.fail(f"DEEPGAIT_REQUIRE_REFERENCE=1 but {reason}")
    pytest.skip(reason)


def _rotated(phase: SupportPhase, angle: float, shift) -> SupportPhase:
    """The same phase turned by ``angle`` about the world z axis and shifted by ``shift`` (m)."""
    c, s = math.cos(angle), math.sin(angle)
    rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    shift = torch.as_tensor(shift, dtype=torch.float64)
    return dataclasses.replace(
        phase, base_rotation=rot @ phase.base_rotation, base_position=phase.base_position @ rot.T + shift,
        base_velocity=phase.base_velocity @ rot.T, feet=phase.feet @ rot.T + shift)


def test_the_posed_problem_is_the_same_in_any_heading_and_place():
    """The reference's tangents are fixed in the world: we pose every case in its heading frame."""
    prev, nxt, mu = random_lift_land_steps(20, seed=5)
    a = reference.pose_problems(prev, nxt, mu)
    b = reference.pose_problems(_rotated(prev, 1.1, [3.0, -2.0, 0.5]), _rotated(nxt, 1.1, [3.0, -2.0, 0.5]), mu)
    for key in a:
        assert a[key].shape == b[key].shape
        assert abs(a[key].astype(float) - b[key].astype(float)).max() < 1e-12, key


def test_unposable_transitions_are_refused():
    prev, nxt, mu = random_lift_land_steps(4, seed=1)
    turned = _rotated(nxt, 0.3, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="heading"):
        reference.pose_problems(prev, turned, mu)
    swap = prev.clone()
    swap.contacts[:] = torch.tensor([True, True, True, False])
    swapped_next = nxt.clone()
    swapped_next.contacts[:] = torch.tensor([False, True, True, True])
    with pytest.raises(ValueError, match="swaps"):
        reference.pose_problems(swap, swapped_next, mu)


def test_the_reference_module_loads_without_the_reference(monkeypatch):
    """Importing the package and reference.py never loads the library; asking for it names the fix."""
    monkeypatch.setattr(reference, "_cmeel_lib_dir", lambda: None)
    reference._probe.cache_clear()
    try:
        assert not reference.reference_available()
        prev, nxt, mu = random_lift_land_steps(2, seed=0)
        with pytest.raises(reference.ReferenceUnavailable, match=r"\.\[reference\]"):
            reference.check_transitions_reference(prev, nxt, mu)
    finally:
        reference._probe.cache_clear()


def test_the_unbounded_box_takes_effect():
    """dynamics_decided_steps relies on it: a CoM above every foot's box is refused with the box only."""
    prev, nxt, mu = random_lift_land_steps(6, seed=2)
    lifted = [dataclasses.replace(p, base_position=p.base_position + torch.tensor([0.0, 0.0, 0.3]),
                                  base_velocity=torch.zeros_like(p.base_velocity)) for p in (prev, nxt)]
    cfg = FeasibilityConfig(check_reach=False)
    with_box = check_transitions(*lifted, torch.full_like(mu, 1.0), cfg).status
    with unbounded_com_box():
        without = check_transitions(*lifted, torch.full_like(mu, 1.0), cfg).status
    assert (with_box == INFEASIBLE).all()
    assert (without == FEASIBLE).any()


@pytest.mark.slow
def test_verdicts_agree_with_hpp_bezier_com_traj():
    _require_reference()
    out = cross_check_reference(num=300, seed=0)
    assert sum(out["reference_verdicts"].values()) == 300
    # both verdicts occur, or agreement would say little
    assert out["reference_verdicts"]["FEASIBLE"] > 0 and out["reference_verdicts"]["INFEASIBLE"] > 0
    default_mode = FeasibilityConfig().mode
    for mode in {default_mode, "continuous"}:
        m = out["modes"][mode]
        assert m["agreement"] >= MIN_AGREEMENT, (mode, m["agreement"], m["disagreements"])
        unexplained = [row for row in m["disagreements"] if not row["explained_by"]]
        assert not unexplained, (mode, unexplained)
