"""Random crawl-step transitions and the feasibility benchmark (batched vs one by one).

Used by ``deepgait bench feasibility`` and scripts/bench_feasibility.py. Both rates include
assembly and pre-filters: the batched rate calls check_transitions once on N cases, the
sequential rate calls it once per case (a new problem each, same formulation). With the
certificate fast path on, the plain LP path is also timed batched on the same cases (same
run) and its verdicts compared.
"""

from __future__ import annotations

import dataclasses
import math
import time

import torch

from deepgait_warp.feasibility.check import check_transitions
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.phases import SupportPhase
from deepgait_warp.robot.reach import hfe_positions_base_m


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
    rot2 = torch.stack([torch.stack([cy, -sy], -1), torch.stack([sy, cy], -1)], -2)  # (N,2,2)
    nominal = hfe_positions_base_m()[:, :2] if stance_xy_m is None else stance_xy_m  # (4,2)
    feet_local = nominal[None] + (rnd(num, 4, 2) * 2 - 1) * 0.05
    feet_xy = base_xy[:, None] + torch.einsum("nij,nfj->nfi", rot2, feet_local)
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


def run_benchmark(num: int = 2000, num_sequential: int | None = None, config: FeasibilityConfig | None = None,
                  seed: int = 0) -> dict:
    """Checks/s batched (one call on ``num`` cases) and one by one; returns a dict of figures."""
    cfg = config or FeasibilityConfig()
    prev, nxt = random_crawl_steps(num, seed)
    check_transitions(prev.select(slice(0, 8)), nxt.select(slice(0, 8)), 0.7, cfg)  # warm-up
    t0 = time.perf_counter()
    res = check_transitions(prev, nxt, 0.7, cfg)
    batched_s = time.perf_counter() - t0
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
    return {
        "num_batched": num, "num_sequential": n_seq, "mode": cfg.mode, "threads": cfg.num_threads,
        "batched_checks_per_s": batched_rate, "sequential_checks_per_s": seq_rate,
        "ratio": batched_rate / seq_rate, "counts": res.counts, "sequential_agreement": agree / n_seq, **extra,
    }
