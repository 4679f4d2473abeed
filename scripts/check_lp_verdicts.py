"""LP verdicts against an independent solver: proxsuite as it answers at its own defaults, the project's verdicts
(INFEASIBLE claims proven by a Farkas certificate or solved again), and scipy's HiGHS on the
same assembled LPs.

    python scripts/check_lp_verdicts.py [--cases 400] [--seed 5] [--mode discrete|continuous] [--stance hfe|default]

Cases: ``feasibility.bench.random_crawl_steps``; those the structural pre-filter answers are left
out (the LP never sees them). ``--stance default`` draws the feet around the robot's default
stance instead of under the HFE joints. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import proxsuite
import torch
from scipy.optimize import linprog

from deepgait_warp.cli_types import int_at_least
from deepgait_warp.feasibility import FeasibilityConfig, assembly, bench
from deepgait_warp.feasibility.check import _prefilter
from deepgait_warp.feasibility.solve import solve_batch
from deepgait_warp.robot import reach
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE

_OUT = proxsuite.proxqp.QPSolverOutput


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int_at_least(1), default=400)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--mode", choices=("discrete", "continuous"), default="discrete")
    parser.add_argument("--stance", choices=("hfe", "default"), default="hfe")
    args = parser.parse_args()
    cfg = FeasibilityConfig(mode=args.mode)
    stance = reach.default_stance_feet_base_m()[:, :2] if args.stance == "default" else None
    prev, nxt = bench.random_crawl_steps(args.cases, seed=args.seed, stance_xy_m=stance)
    mu = torch.full((args.cases,), 0.7, dtype=torch.float64)
    tr = assembly.make_transition(prev, nxt, mu, cfg)
    keep = torch.nonzero(~_prefilter(prev, nxt, cfg)).squeeze(-1)
    keep = keep[~assembly.build_blocks(tr.select(keep), cfg).kinematics_empty()]  # as check_transitions
    lp = assembly.assemble(tr.select(keep), cfg)
    project, _, unproven = solve_batch(lp, cfg)

    counts = {"cases": args.cases, "to_the_lp": int(len(keep)), "highs_feasible": 0,
              "raw_proxsuite_false_infeasible": 0, "raw_proxsuite_false_feasible": 0, "raw_proxsuite_failed": 0,
              "project_false_infeasible": 0, "project_false_feasible": 0, "project_failed": 0,
              "project_unproven_infeasible": int(unproven.sum())}
    for i in range(len(keep)):
        A, b, C, lo, up, zl, zu = (t[i].numpy() for t in (lp.A, lp.b, lp.C, lp.l, lp.u, lp.z_lower, lp.z_upper))
        n = A.shape[1]
        raw = proxsuite.proxqp.dense.solve_no_gil(H=np.zeros((n, n)), g=np.zeros(n), A=A, b=b, C=C, l=lo, u=up,
                                                  l_box=zl, u_box=zu, eps_abs=cfg.eps_abs, eps_rel=0.0,
                                                  max_iter=cfg.max_iter, compute_preconditioner=False).info.status
        highs = linprog(np.zeros(n), A_ub=np.vstack([C, -C]), b_ub=np.r_[np.minimum(up, 1e9), np.minimum(-lo, 1e9)],
                        A_eq=A, b_eq=b, bounds=list(zip(zl, zu)), method="highs")
        truly_feasible = highs.status == 0
        counts["highs_feasible"] += int(truly_feasible)
        if raw not in (_OUT.PROXQP_SOLVED, _OUT.PROXQP_PRIMAL_INFEASIBLE):
            counts["raw_proxsuite_failed"] += 1
        elif truly_feasible != (raw == _OUT.PROXQP_SOLVED):
            counts["raw_proxsuite_false_infeasible" if truly_feasible else "raw_proxsuite_false_feasible"] += 1
        if project[i] not in (FEASIBLE, INFEASIBLE):
            counts["project_failed"] += 1
        elif truly_feasible != (project[i] == FEASIBLE):
            counts["project_false_infeasible" if truly_feasible else "project_false_feasible"] += 1
    print(json.dumps({"mode": args.mode, "seed": args.seed, "stance": args.stance, **counts}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
