"""Random crawl-step transitions and the feasibility benchmark (batched vs one by one).

Used by ``deepgait bench feasibility`` and scripts/bench_feasibility.py. Both rates include
assembly and pre-filters: the batched rate calls check_transitions once on N cases, the
sequential rate calls it once per case (a new problem each, same formulation). With the
certificate fast path on, the plain LP path is also timed batched on the same cases (same
run) and its verdicts compared. When hpp-bezier-com-traj is installed (the ``reference``
extra), it is timed on the same cases too, one problem per call (feasibility/reference.py).

``random_lift_land_steps`` and ``dynamics_decided_steps`` draw the cross-check's cases
(tests/test_feasibility_reference.py): lifts and landings near the nominal stance whose
verdict our CoM box does not decide.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import statistics
import time

import torch

from deepgait_warp.feasibility.check import check_transitions
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.frames import rotate_xy_by_yaw
from deepgait_warp.phases import SupportPhase
from deepgait_warp.robot.kinematics import nominal_stance_height_m
from deepgait_warp.robot.reach import ReachLimits, default_stance_feet_base_m, hfe_positions_base_m

# Timed batched calls; the median is reported (one call varies by ±10 % on a shared machine).
BATCHED_REPEATS = 5
# Cases the reference runs on in the benchmark (one computeCOMTraj call each).
REFERENCE_BENCH_CASES = 500
# Friction coefficients of the cross-check's cases.
CROSS_CHECK_MUS = (0.4, 0.7, 1.0)


def random_crawl_steps(num: int, seed: int = 0, stance_xy_m: torch.Tensor | None = None) -> tuple[SupportPhase, SupportPhase]:
    """N crawl-step transitions (4 feet -> 3 feet) of the nominal robot on flat ground.

    prev: all four feet near a stance under the HFE joints (±5 cm; narrower than the default
    stance, so that the swing foot's 0.1-0.2 m step stays within reach and the cases exercise
    the LP rather than the reach pre-filter), base 0.50 m high (±3 cm), random heading, small velocity, t_S in [0.4, 1.0] s. nxt: one random foot
    lifted; the base moved 0-120 % of the way towards the remaining triangle's centroid (with
    noise, so some cases are infeasible), t_E in [0.3, 0.8] s, near rest. ``stance_xy_m`` (4,2)
    replaces the stance under the HFE joints.
    """
    g = torch.Generator().manual_seed(seed)
    rnd = lambda *shape: torch.rand(*shape, generator=g, dtype=torch.float64)  # noqa: E731
    yaw = (rnd(num) * 2 - 1) * math.pi
    base_xy = (rnd(num, 2) * 2 - 1) * 2.0
    cy, sy = yaw.cos(), yaw.sin()
    nominal = hfe_positions_base_m()[:, :2] if stance_xy_m is None else stance_xy_m  # (4,2)
    feet_local = nominal[None] + (rnd(num, 4, 2) * 2 - 1) * 0.05
    feet_xy = base_xy[:, None] + rotate_xy_by_yaw(feet_local, yaw)
    feet = torch.cat([feet_xy, torch.zeros(num, 4, 1, dtype=torch.float64)], -1)
    height = 0.5 + (rnd(num) * 2 - 1) * 0.03
    base0 = torch.cat([base_xy, height[:, None]], -1)
    vel0 = torch.cat([(rnd(num, 2) * 2 - 1) * 0.05, torch.zeros(num, 1, dtype=torch.float64)], -1)
    lift = torch.randint(0, 4, (num,), generator=g)
    contacts1 = torch.ones(num, 4, dtype=torch.bool)
    contacts1[torch.arange(num), lift] = False
    centroid = (feet_xy * contacts1[..., None]).sum(1) / 3.0
    frac = 1.2 * rnd(num)
    target_xy = base_xy + frac[:, None] * (centroid - base_xy) + (rnd(num, 2) * 2 - 1) * 0.02
    base1 = torch.cat([target_xy, height[:, None]], -1)
    vel1 = torch.cat([(rnd(num, 2) * 2 - 1) * 0.02, torch.zeros(num, 1, dtype=torch.float64)], -1)
    # the swing foot's target: 0.1–0.2 m ahead of where it was
    feet1 = feet.clone()
    step = 0.1 + 0.1 * rnd(num)
    feet1[torch.arange(num), lift, 0] += step * cy
    feet1[torch.arange(num), lift, 1] += step * sy
    rpy = torch.stack([torch.zeros(num, dtype=torch.float64), torch.zeros(num, dtype=torch.float64), yaw], -1)
    prev = SupportPhase.from_rpy(rpy, base0, vel0, feet, torch.ones(num, 4, dtype=torch.bool),
                                 0.3 + 0.3 * rnd(num), 0.4 + 0.6 * rnd(num))
    nxt = SupportPhase.from_rpy(rpy, base1, vel1, feet1, contacts1, 0.3 + 0.5 * rnd(num), 0.3 + 0.3 * rnd(num))
    return prev, nxt


def random_lift_land_steps(num: int, seed: int = 0) -> tuple[SupportPhase, SupportPhase, torch.Tensor]:
    """N lifts (4 -> 3 feet) and landings (3 -> 4), half each, near the nominal stance on flat ground.

    Feet: the default stance ±3 cm, random heading (one heading for both phases) and place. CoM
    (= base origin) at both ends within ±9 cm (forward) × ±6 cm (sideways) of the feet's centre,
    at the nominal stance height ±2 cm; horizontal velocities up to 0.3 m/s in a random
    direction; prev.t_switch and nxt.t_elapsed (the transition's two phases) in [0.2, 0.8] s;
    μ drawn from CROSS_CHECK_MUS. Landing foot: from 0.1-0.2 m behind onto its stance spot;
    lifted foot: the same distance ahead (not a contact in nxt). Returns prev, nxt, mu (N,).
    """
    g = torch.Generator().manual_seed(seed)
    f64 = torch.float64
    rnd = lambda *shape: torch.rand(*shape, generator=g, dtype=f64)  # noqa: E731
    sym = lambda *shape: rnd(*shape) * 2 - 1  # noqa: E731
    yaw = sym(num) * math.pi
    place_xy = sym(num, 2) * 2.0
    feet_local = default_stance_feet_base_m()[None, :, :2] + sym(num, 4, 2) * 0.03  # (N,4,2)
    centre_local = feet_local.mean(1)
    rows = torch.arange(num)
    swing = torch.randint(0, 4, (num,), generator=g)
    landing = rnd(num) < 0.5
    step_m = 0.1 + 0.1 * rnd(num)
    feet_prev_local, feet_next_local = feet_local.clone(), feet_local.clone()
    feet_prev_local[rows, swing, 0] -= torch.where(landing, step_m, torch.zeros_like(step_m))
    feet_next_local[rows, swing, 0] += torch.where(landing, torch.zeros_like(step_m), step_m)
    contacts_prev = torch.ones(num, 4, dtype=torch.bool)
    contacts_next = torch.ones(num, 4, dtype=torch.bool)
    contacts_prev[rows[landing], swing[landing]] = False
    contacts_next[rows[~landing], swing[~landing]] = False

    def world(p_local):  # (N,...,2) heading frame -> world xy
        return place_xy.view(num, *([1] * (p_local.dim() - 2)), 2) + rotate_xy_by_yaw(p_local, yaw)

    def feet3(p_local):
        return torch.cat([world(p_local), torch.zeros(*p_local.shape[:-1], 1, dtype=f64)], -1)

    def com():
        offset = torch.stack([sym(num) * 0.09, sym(num) * 0.06], -1)
        z = nominal_stance_height_m() + sym(num) * 0.02
        return torch.cat([world(centre_local + offset), z[:, None]], -1)

    def velocity():
        angle, speed = sym(num) * math.pi, 0.3 * rnd(num)
        return torch.stack([speed * angle.cos(), speed * angle.sin(), torch.zeros(num, dtype=f64)], -1)

    rpy = torch.stack([torch.zeros(num, dtype=f64), torch.zeros(num, dtype=f64), yaw], -1)
    prev = SupportPhase.from_rpy(rpy, com(), velocity(), feet3(feet_prev_local), contacts_prev,
                                 0.2 + 0.6 * rnd(num), 0.2 + 0.6 * rnd(num))
    nxt = SupportPhase.from_rpy(rpy, com(), velocity(), feet3(feet_next_local), contacts_next,
                                0.2 + 0.6 * rnd(num), 0.2 + 0.6 * rnd(num))
    mu = torch.tensor(CROSS_CHECK_MUS, dtype=f64)[torch.randint(0, len(CROSS_CHECK_MUS), (num,), generator=g)]
    return prev, nxt, mu


# A CoM box no transition near a stance reaches (m): with it, our LP decides on dynamics alone.
UNBOUNDED_BOX_M = 100.0


@contextlib.contextmanager
def unbounded_com_box():
    """Within the block, every ReachLimits' CoM box relative to a foot is ±UNBOUNDED_BOX_M.

    Patches the class's method (not an attribute of assembly.py), so it holds whatever module
    reads the box; tests/test_feasibility_reference.py checks that it takes effect.
    """
    original = ReachLimits.com_box_rel_foot

    def huge(self):
        lower, upper = original(self)
        return torch.full_like(lower, -UNBOUNDED_BOX_M), torch.full_like(upper, UNBOUNDED_BOX_M)

    ReachLimits.com_box_rel_foot = huge
    try:
        yield
    finally:
        ReachLimits.com_box_rel_foot = original


def dynamics_decided_steps(num: int, seed: int = 0, config: FeasibilityConfig | None = None,
                           ) -> tuple[SupportPhase, SupportPhase, torch.Tensor]:
    """``num`` cases of random_lift_land_steps whose verdict our kinematics do not decide.

    A drawn case is kept when, in both modes, check_transitions gives the same verdict with
    our CoM box and reach pre-filter as without them (box ±UNBOUNDED_BOX_M, check_reach off):
    then our LP and the reference (which has no kinematic rows) answer the same question. Draws
    batches of candidates until ``num`` are kept (in draw order).
    """
    cfg = config or FeasibilityConfig()
    kept: list[tuple[SupportPhase, SupportPhase, torch.Tensor]] = []
    total, draw = 0, 0
    while total < num:
        if draw > 20:
            raise RuntimeError(f"dynamics_decided_steps: only {total} of {num} cases after {draw} draws")
        prev, nxt, mu = random_lift_land_steps(2 * num, seed * 1000 + draw)
        keep = torch.ones(len(prev), dtype=torch.bool)
        for mode in ("discrete", "continuous"):
            mode_cfg = dataclasses.replace(cfg, mode=mode)
            with_box = check_transitions(prev, nxt, mu, mode_cfg).status
            with unbounded_com_box():
                without = check_transitions(prev, nxt, mu, dataclasses.replace(mode_cfg, check_reach=False)).status
            keep &= with_box == without
        idx = keep.nonzero().flatten()[: num - total]
        kept.append((prev.select(idx), nxt.select(idx), mu[idx]))
        total += len(idx)
        draw += 1
    return (SupportPhase.cat([k[0] for k in kept]), SupportPhase.cat([k[1] for k in kept]),
            torch.cat([k[2] for k in kept]))


def run_benchmark(num: int = 2000, num_sequential: int | None = None, config: FeasibilityConfig | None = None,
                  seed: int = 0) -> dict:
    """Checks/s batched (one call on ``num`` cases, the median of BATCHED_REPEATS timed calls after
    a warm-up call) and one by one; returns a dict of figures."""
    cfg = config or FeasibilityConfig()
    prev, nxt = random_crawl_steps(num, seed)
    res = check_transitions(prev, nxt, 0.7, cfg)  # warm-up: first-touch allocations, thread start
    batched_times_s = []
    for _ in range(BATCHED_REPEATS):
        t0 = time.perf_counter()
        res = check_transitions(prev, nxt, 0.7, cfg)
        batched_times_s.append(time.perf_counter() - t0)
    batched_s = statistics.median(batched_times_s)
    n_seq = min(num, num_sequential or max(100, num // 10))
    t0 = time.perf_counter()
    seq_status = []
    for i in range(n_seq):
        seq_status.append(int(check_transitions(prev.select(i), nxt.select(i), 0.7, cfg).status[0]))
    seq_s = time.perf_counter() - t0
    agree = sum(int(a == b) for a, b in zip(seq_status, res.status[:n_seq].tolist()))
    batched_rate = num / batched_s
    seq_rate = n_seq / seq_s
    extra = {"certified_share": res.counts.get("certified", 0) / max(num, 1)}
    if cfg.certificate_fast_path:  # the plain LP path on the same cases, same run, for comparison
        lp_cfg = dataclasses.replace(cfg, certificate_fast_path=False)
        t0 = time.perf_counter()
        lp_res = check_transitions(prev, nxt, 0.7, lp_cfg)
        extra["lp_only_batched_checks_per_s"] = num / (time.perf_counter() - t0)
        extra["lp_only_verdict_agreement"] = float((lp_res.status == res.status).double().mean())
    extra.update(_reference_figures(prev, nxt, res.status, cfg))
    return {
        "num_batched": num, "num_sequential": n_seq, "mode": cfg.mode, "threads": cfg.num_threads,
        "batched_checks_per_s": batched_rate, "batched_repeats": BATCHED_REPEATS,
        "batched_checks_per_s_range": [num / max(batched_times_s), num / min(batched_times_s)],
        "sequential_checks_per_s": seq_rate,
        "ratio": batched_rate / seq_rate, "counts": res.counts, "sequential_agreement": agree / n_seq, **extra,
    }


def _reference_figures(prev: SupportPhase, nxt: SupportPhase, status: torch.Tensor, cfg: FeasibilityConfig) -> dict:
    """The reference library's rate and agreement on the benchmark's first cases, if it is installed."""
    from deepgait_warp.feasibility import reference

    reason = reference.unavailable_reason()
    if reason is not None:
        return {"reference": reason}
    n_ref = min(len(prev), REFERENCE_BENCH_CASES)
    ref = reference.check_transitions_reference(prev.select(slice(0, n_ref)), nxt.select(slice(0, n_ref)), 0.7, cfg)
    return {
        "reference": "hpp-bezier-com-traj (continuous, double description, no kinematic rows)",
        "num_reference": n_ref,
        "reference_checks_per_s": ref.checks_per_s,
        "reference_agreement": float((ref.status == status[:n_ref]).double().mean()),
    }


# Relative change of μ within which a verdict counts as decided at a cone edge: covers the
# reference's cone margin (reduce_h_) and cddlib's perturbed retry (μ + up to 2e-3).
CONE_EDGE_MU_MARGIN = 0.02


def cross_check_reference(num: int = 300, seed: int = 0, config: FeasibilityConfig | None = None) -> dict:
    """Our verdicts (both modes) against hpp-bezier-com-traj on ``dynamics_decided_steps(num, seed)``.

    Every disagreement gets the explanations that hold for it, each a re-check computed here:

    * "sampling" (discrete mode only): our continuous mode gives the reference's verdict;
    * "cone edge": our verdict in this mode with μ moved by CONE_EDGE_MU_MARGIN towards the
      reference's verdict (larger if it says FEASIBLE, smaller otherwise) is the reference's;
    * "reach region": our verdict without CoM box and reach pre-filter is the reference's.

    Returns a JSON-ready dict (per mode: agreement, disagreements with their explanations,
    the number left unexplained). Raises reference.ReferenceUnavailable if it is not installed.
    """
    from deepgait_warp.feasibility import reference
    from deepgait_warp.transition_status import STATUS_NAMES

    cfg = config or FeasibilityConfig()
    prev, nxt, mu = dynamics_decided_steps(num, seed, cfg)
    ref = reference.check_transitions_reference(prev, nxt, mu, cfg)
    ours = {mode: check_transitions(prev, nxt, mu, dataclasses.replace(cfg, mode=mode)).status
            for mode in ("discrete", "continuous")}
    out = {
        "num": num, "seed": seed, "default_mode": cfg.mode, "num_generators": cfg.num_generators,
        "reference_checks_per_s": ref.checks_per_s,
        "reference_verdicts": {STATUS_NAMES[k]: int((ref.status == k).sum()) for k in STATUS_NAMES},
        "reference_cdd_perturbed": int(ref.cdd_perturbed.sum()), "reference_errors": ref.errors, "modes": {},
    }
    for mode, status in ours.items():
        mode_cfg = dataclasses.replace(cfg, mode=mode)
        dis = (status != ref.status).nonzero().flatten()
        rows = []
        if len(dis):
            p, n, m, want = prev.select(dis), nxt.select(dis), mu[dis], ref.status[dis]
            toward = torch.where(want == 0, 1.0 + CONE_EDGE_MU_MARGIN, 1.0 - CONE_EDGE_MU_MARGIN)
            checks = {"cone edge": check_transitions(p, n, m * toward, mode_cfg).status == want}
            with unbounded_com_box():
                checks["reach region"] = check_transitions(
                    p, n, m, dataclasses.replace(mode_cfg, check_reach=False)).status == want
            if mode != "continuous":
                checks["sampling"] = ours["continuous"][dis] == want
            for j, case in enumerate(dis.tolist()):
                rows.append({"case": case, "mu": float(mu[case]), "ours": STATUS_NAMES[int(status[case])],
                             "reference": STATUS_NAMES[int(ref.status[case])],
                             "cdd_perturbed": bool(ref.cdd_perturbed[case]),
                             "explained_by": [name for name, ok in checks.items() if bool(ok[j])]})
        out["modes"][mode] = {
            "agreement": float((status == ref.status).double().mean()),
            "disagreements": rows,
            "unexplained": sum(1 for r in rows if not r["explained_by"]),
        }
    return out
