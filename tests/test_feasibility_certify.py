"""Certificate fast path (feasibility/certify.py): same verdicts as the plain LP path, genuine certificates."""

import pytest
import torch
from test_feasibility_physics import CASES, MASS, _max_cone_violation

from deepgait_warp.feasibility import FEASIBLE, FeasibilityConfig, check_transitions
from deepgait_warp.feasibility import assembly
from deepgait_warp.feasibility.bench import random_crawl_steps
from deepgait_warp.feasibility.certify import certify
from deepgait_warp.feasibility.solve import solve_batch, verify
from deepgait_warp.phases import SupportPhase


def test_fast_path_verdicts_match_the_lp_path():
    rp, rn = random_crawl_steps(300, seed=23)
    prev = SupportPhase.cat([c[0] for c in CASES.values()] + [rp])
    nxt = SupportPhase.cat([c[1] for c in CASES.values()] + [rn])
    mu = torch.tensor([c[2] for c in CASES.values()] + [0.7] * 300, dtype=torch.float64)
    fast = check_transitions(prev, nxt, mu, FeasibilityConfig(certificate_fast_path=True))
    plain = check_transitions(prev, nxt, mu, FeasibilityConfig(certificate_fast_path=False))
    assert fast.status.tolist() == plain.status.tolist()
    assert plain.counts["certified"] == 0
    assert 0.5 * fast.counts["feasible"] < fast.counts["certified"] <= fast.counts["feasible"]
    assert torch.isfinite(fast.com_control_point[fast.feasible]).all()
    assert torch.isnan(fast.com_control_point[~fast.feasible]).all()


def test_certificates_pass_the_solver_rule_and_never_contradict_it():
    cfg = FeasibilityConfig()
    prev, nxt = random_crawl_steps(200, seed=29)
    mu = torch.full((200,), 0.7, dtype=torch.float64)
    blocks = assembly.build_blocks(assembly.make_transition(prev, nxt, mu, cfg), cfg)
    ok, x = certify(blocks, cfg.verify_tol)
    assert ok.any() and torch.isnan(x[~ok]).all()
    # the certified free point must admit generator weights that pass the solver's own rule on the
    # dense LP: find them by nnls per wrench point, then apply solve.verify
    lp = blocks.dense()
    from scipy.optimize import nnls
    picked = torch.nonzero(ok).squeeze(-1)
    lam = torch.zeros(len(picked), *blocks.lam_upper.shape[1:], dtype=torch.float64)
    for row, i in enumerate(picked.tolist()):
        for k, w in enumerate(blocks.widths):
            rhs = (blocks.W[i, k] @ x[i] + blocks.w0[i, k]).numpy()
            lam[row, k, :w] = torch.from_numpy(nnls(blocks.G[i, k, :, :w].numpy(), rhs)[0])
    z = lp.pack(x[ok], lam)
    resid, zz = verify(lp, z, picked)
    assert (resid <= cfg.verify_tol).all()
    assert (zz >= lp.z_lower[ok]).all() and (zz <= lp.z_upper[ok]).all()
    status, _, _ = solve_batch(lp, cfg)
    assert (torch.from_numpy(status)[ok] == FEASIBLE).all()


def test_certified_curves_keep_the_wrench_in_the_cone():
    """Continuous mode, fast path on: certified control points hold at 200 instants (nnls)."""
    weight = MASS * 9.81
    prev, nxt = random_crawl_steps(12, seed=5)
    res = check_transitions(prev, nxt, 0.7, FeasibilityConfig(mode="continuous"))
    assert res.counts["certified"] > 0
    checked = 0
    for i in torch.nonzero(res.feasible).squeeze(-1).tolist():
        one = check_transitions(prev.select(i), nxt.select(i), 0.7, FeasibilityConfig(mode="continuous"))
        if one.counts["certified"] == 1:  # the point below comes from the fast path
            assert torch.allclose(one.com_control_point[0], res.com_control_point[i])
            worst = _max_cone_violation(prev.select(i), nxt.select(i), res.com_control_point[i:i + 1], 0.7)
            assert worst < 1e-3 * weight
            checked += 1
    assert checked > 0


@pytest.mark.parametrize("mode", ["discrete", "continuous"])
def test_round_zero_shares_one_inverse_per_stance(mode):
    """Round 0 inverts B_k once per stance (its points share G_k and the weights); the result must
    be the per-point solve's."""
    from deepgait_warp.feasibility.certify import _min_norm_round, _stance_runs

    cfg = FeasibilityConfig(mode=mode)
    prev, nxt = random_crawl_steps(100, seed=41)
    mu = torch.full((100,), 0.7, dtype=torch.float64)
    blocks = assembly.build_blocks(assembly.make_transition(prev, nxt, mu, cfg), cfg)
    runs = _stance_runs(blocks.point_stance)
    assert len(runs) == 3  # old, common, new: one run each
    weight = blocks.lam_upper > 0
    x_ref = blocks.x_chord
    rhs_ref = torch.cat([blocks.W, (blocks.w0 + (blocks.W @ x_ref[:, None, :, None])[..., 0])[..., None]], -1)
    shared = _min_norm_round(blocks.W, rhs_ref, blocks.G, weight, x_ref, 10.0, runs)
    per_point = _min_norm_round(blocks.W, rhs_ref, blocks.G, weight, x_ref, 10.0, None)
    torch.testing.assert_close(shared[0], per_point[0], rtol=1e-7, atol=1e-9)
    torch.testing.assert_close(shared[1], per_point[1], rtol=1e-7, atol=1e-9)
    assert shared[2].tolist() == per_point[2].tolist()


def test_the_chord_pass_certifies_what_the_first_pass_leaves():
    """Continuous mode's control-point rows put many feasible free points far from the start CoM:
    the pass towards the chord midpoint certifies some the first pass leaves, none that fail."""
    from deepgait_warp.feasibility.certify import CERTIFY_PASSES

    cfg = FeasibilityConfig(mode="continuous")
    prev, nxt = random_crawl_steps(600, seed=43)
    mu = torch.full((600,), 0.7, dtype=torch.float64)
    blocks = assembly.build_blocks(assembly.make_transition(prev, nxt, mu, cfg), cfg)
    first, _ = certify(blocks, cfg.verify_tol, passes=CERTIFY_PASSES[:1])
    both, _ = certify(blocks, cfg.verify_tol)
    assert (first <= both).all() and int(both.sum()) > int(first.sum())
    verdicts = check_transitions(prev, nxt, mu, FeasibilityConfig(mode="continuous", certificate_fast_path=False))
    assert bool(verdicts.feasible[both].all())  # every certificate agrees with the LP


@pytest.mark.parametrize("mode", ["discrete", "continuous"])
def test_the_batch_split_over_workers_gives_the_verdicts_of_one_pass(mode):
    """check_transitions splits a large batch into one chunk per solver thread; every case is decided
    on its own, so the verdicts, points and counts equal one single-threaded pass."""
    from deepgait_warp.feasibility import check

    n = 2 * check.CHUNK_MIN_CASES + 17
    prev, nxt = random_crawl_steps(n, seed=47)
    # every chunk screened (screen_min_cases 1), so that the counts do not depend on the chunks' sizes
    one = check_transitions(prev, nxt, 0.7, FeasibilityConfig(mode=mode, num_threads=1, screen_min_cases=1))
    split = check_transitions(prev, nxt, 0.7, FeasibilityConfig(mode=mode, num_threads=2, screen_min_cases=1))
    assert split.status.tolist() == one.status.tolist()
    assert 0 < one.counts["infeasible"] and 0 < one.counts["feasible"]
    torch.testing.assert_close(split.com_control_point, one.com_control_point, equal_nan=True)
    assert split.counts == one.counts
