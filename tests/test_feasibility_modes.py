"""The LP's block form and the two modes: dense layout = block form, the discrete screen of
continuous mode changes no verdict."""

import torch
from test_feasibility_physics import CASES

from deepgait_warp.feasibility import FEASIBLE, INFEASIBLE, FeasibilityConfig, assembly, check_transitions
from deepgait_warp.feasibility.bench import random_crawl_steps
from deepgait_warp.phases import SupportPhase


def _mixed_cases(num: int, seed: int):
    """Crawl steps at three friction coefficients plus the hand-made cases: some infeasible."""
    prev, nxt = random_crawl_steps(num, seed=seed)
    mu = torch.tensor([0.3, 0.5, 0.7], dtype=torch.float64).repeat(num // 3 + 1)[:num]
    prev = SupportPhase.cat([c[0] for c in CASES.values()] + [prev])
    nxt = SupportPhase.cat([c[1] for c in CASES.values()] + [nxt])
    mu = torch.cat([torch.tensor([c[2] for c in CASES.values()], dtype=torch.float64), mu])
    return prev, nxt, mu


def test_dense_layout_is_the_block_form():
    """For random points z: A z − b and C z of the dense LP equal the block form's rows."""
    for mode in ("discrete", "continuous"):
        cfg = FeasibilityConfig(mode=mode)
        prev, nxt, mu = _mixed_cases(40, seed=3)
        blocks = assembly.build_blocks(assembly.make_transition(prev, nxt, mu, cfg), cfg)
        lp = blocks.dense()
        g = torch.Generator().manual_seed(0)
        z = torch.randn(len(blocks), lp.A.shape[-1], generator=g, dtype=torch.float64)
        x, lam = lp.unpack(z)
        assert torch.equal(lp.pack(x, lam), z)
        eq_dense = (lp.A @ z[..., None])[..., 0] - lp.b
        eq_block = (blocks.W @ x[:, None, :, None])[..., 0] + blocks.w0 - (blocks.G @ lam[..., None])[..., 0]
        assert torch.allclose(eq_dense, eq_block.flatten(1), atol=1e-12)
        assert torch.allclose((lp.C @ z[..., None])[..., 0], (blocks.rows @ x[..., None])[..., 0], atol=1e-12)
        # the bounds of z are those the block form clips to
        _, xc, lc = blocks.residual(x * 100, lam)
        assert torch.equal(lp.pack(xc, lc), torch.minimum(torch.maximum(lp.pack(x * 100, lam), lp.z_lower),
                                                          lp.z_upper))


def test_every_continuous_feasible_motion_is_discrete_feasible():
    """The premise of the screen: the control points bound the curve at the samples too."""
    prev, nxt, mu = _mixed_cases(240, seed=7)
    cont = check_transitions(prev, nxt, mu, FeasibilityConfig(mode="continuous", screen_samples_per_phase=0))
    disc = check_transitions(prev, nxt, mu, FeasibilityConfig(mode="discrete"))
    assert cont.counts["feasible"] > 100 and cont.counts["infeasible"] > 20
    assert bool((disc.status[cont.feasible] == FEASIBLE).all())


def test_the_discrete_screen_changes_no_continuous_verdict():
    """Screened (every batch, ``screen_min_cases`` 1), unscreened (``screen_samples_per_phase`` 0) and
    left below ``screen_min_cases``: the same verdicts."""
    prev, nxt, mu = _mixed_cases(240, seed=11)
    plain = check_transitions(prev, nxt, mu, FeasibilityConfig(mode="continuous", screen_samples_per_phase=0))
    screened = check_transitions(prev, nxt, mu, FeasibilityConfig(mode="continuous", screen_min_cases=1))
    below = check_transitions(prev, nxt, mu, FeasibilityConfig(mode="continuous", screen_min_cases=100_000))
    assert screened.counts["screened"] > 10 and plain.counts["screened"] == 0 and below.counts["screened"] == 0
    assert screened.status.tolist() == plain.status.tolist() == below.status.tolist()
    assert FEASIBLE in screened.status.tolist() and INFEASIBLE in screened.status.tolist()
    # a screened verdict is a proven one: no more unproven claims than without the screen
    assert screened.counts["unproven_infeasible"] <= plain.counts["unproven_infeasible"]


def test_kinematics_empty_is_exactly_the_kinematic_rows_having_no_solution():
    """Against HiGHS on the kinematic rows alone, both modes: empty ⇔ no free point satisfies them."""
    import numpy as np
    from scipy.optimize import linprog

    from deepgait_warp.feasibility.bench import random_lift_land_steps

    prev, nxt, mu = random_lift_land_steps(160, seed=19)
    # half the cases with the base rolled and pitched by up to ±0.15 rad: the boxes turn with it
    g = torch.Generator().manual_seed(4)
    for phase in (prev, nxt):
        angles = (torch.rand(80, 2, generator=g, dtype=torch.float64) * 2 - 1) * 0.15
        phase.base_rotation[:80] = phase.base_rotation[:80] @ _roll_pitch(angles)
    empties = 0
    for mode in ("discrete", "continuous"):
        cfg = FeasibilityConfig(mode=mode)
        # all kinematic rows, the curve's ends (rows that do not depend on x) included
        blocks = assembly.build_blocks(assembly.make_transition(prev, nxt, mu, cfg), cfg)
        empty = blocks.kinematics_empty()
        for i in range(len(blocks)):
            rows, lo, hi = (t[i].numpy() for t in (blocks.rows, blocks.rows_lo, blocks.rows_hi))
            res = linprog(np.zeros(3), A_ub=np.vstack([rows, -rows]), b_ub=np.r_[hi, -lo],
                          bounds=[(None, None)] * 3, method="highs")
            assert res.status in (0, 2)
            assert bool(empty[i]) == (res.status == 2), (mode, i)
        empties += int(empty.sum())
    assert empties > 10  # the draw holds cases the box alone decides


def _roll_pitch(angles: torch.Tensor) -> torch.Tensor:
    """(N,3,3) R_y(pitch) R_x(roll) for angles (N,2) = (roll, pitch)."""
    roll, pitch = angles.unbind(-1)
    one, zero = torch.ones_like(roll), torch.zeros_like(roll)
    rx = torch.stack([torch.stack([one, zero, zero], -1), torch.stack([zero, roll.cos(), -roll.sin()], -1),
                      torch.stack([zero, roll.sin(), roll.cos()], -1)], -2)
    ry = torch.stack([torch.stack([pitch.cos(), zero, pitch.sin()], -1), torch.stack([zero, one, zero], -1),
                      torch.stack([-pitch.sin(), zero, pitch.cos()], -1)], -2)
    return ry @ rx


def test_the_com_box_turns_with_a_pitched_base():
    """Stairs down: the front feet 0.25 m lower than the hind feet. With a level base no height
    suits all four feet's boxes; pitched nose-down by 0.18 rad, as the legs then are, the same
    stance stands."""
    from test_feasibility_physics import ALL, phase

    feet = [[0.45, 0.25, -0.25], [0.45, -0.25, -0.25], [-0.45, 0.25, 0.0], [-0.45, -0.25, 0.0]]
    level = phase([0, 0, 0.35], ALL, 0.5, 0.5, feet=feet)
    pitched = SupportPhase.from_rpy([0, 0.18, 0], [0, 0, 0.35], [0, 0, 0], feet, ALL, 0.5, 0.5)
    for height in (0.35, 0.40, 0.45, 0.50):  # nor does standing taller with the base level
        other = phase([0, 0, height], ALL, 0.5, 0.5, feet=feet)
        assert check_transitions(other, other, 0.7).status.tolist() == [INFEASIBLE]
    assert check_transitions(level, level, 0.7).status.tolist() == [INFEASIBLE]
    assert check_transitions(pitched, pitched, 0.7).status.tolist() == [FEASIBLE]
