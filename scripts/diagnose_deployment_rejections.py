"""Why the LP refuses deployed proposals: for every proposal refused from a robot's measured phase,
what the measured phase got wrong against the phase as planned.

    python scripts/diagnose_deployment_rejections.py --terrain temple_ascent --section stairs_up --episodes 32 --seed 11

Runs one ``deepgait run`` row (the planner deployed on the terrain over the planned-base controller)
and logs every proposal the LP refuses from the measured phase (before the check on the plan, the
retries and the fallback): the phase change (4->3: a lift, 3->4: a landing), whether the phase as
planned allows it, and which measured quantity, put back to its planned value alone (base position,
base height, velocity, attitude, stance feet), makes it feasible. Then the medians and 10th/90th
percentiles of the measured-minus-planned base position (heading frame: x forward) and pitch.
Tuning seeds only: the held-out seed 7 stays for the figures in docs/results.md.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses

import torch

from deepgait_warp.deployment.config import deployed_planner_path
from deepgait_warp.deployment.evaluate import evaluate_deployment
from deepgait_warp.errors import UserInputError
from deepgait_warp.deployment.hierarchy import Hierarchy
from deepgait_warp.frames import rotate_xy_by_yaw
from deepgait_warp.planner.policy import load_planner_policy
from deepgait_warp.transition_status import FEASIBLE

FIXES = ("position", "height", "velocity", "euler", "feet")


def _swap(measured, planned, name: str):
    """``measured`` with one quantity put back to its planned value."""
    if name == "height":
        position = measured.position.clone()
        position[:, 2] = planned.position[:, 2].to(position)
        return dataclasses.replace(measured, position=position)
    return dataclasses.replace(measured, **{name: getattr(planned, name).to(getattr(measured, name))})


def log_rejections(log: list[dict]):
    """Wraps ``Hierarchy._check`` (the LP check of each replan's proposals) so that every proposal
    refused from the measured phase lands in ``log``; returns the original to restore."""
    original = Hierarchy._check

    def check(self, planned, timed, proposal, rows):
        refused = (self.transition(timed, proposal) != FEASIBLE).nonzero().squeeze(1)
        if refused.numel() > 0:
            p, m, q = planned.select(refused), timed.select(refused), proposal.select(refused)
            on_plan = dataclasses.replace(p, t_elapsed=m.t_elapsed, t_switch=m.t_switch)
            from_plan = self.transition(on_plan, q) == FEASIBLE
            fixed = {name: self.transition(_swap(m, on_plan, name), q) == FEASIBLE for name in FIXES}
            offset = (m.position - p.position.to(m.position)).float()
            offset_h = rotate_xy_by_yaw(offset[:, :2], -p.yaw.float())
            for j in range(refused.numel()):
                log.append({"change": f"{int(p.contacts[j].sum())}->{int(q.contacts[j].sum())}",
                            "feasible_from_plan": bool(from_plan[j]),
                            "fixed_by": [name for name in FIXES if bool(fixed[name][j])],
                            "dx_m": float(offset_h[j, 0]), "dy_m": float(offset_h[j, 1]), "dz_m": float(offset[j, 2]),
                            "planned_pitch_deg": float(p.euler[j, 1]) * 57.2958,
                            "measured_pitch_deg": float(m.euler[j, 1]) * 57.2958})
        return original(self, planned, timed, proposal, rows)

    Hierarchy._check = check
    return original


def _spread(values: list[float]) -> str:
    v = torch.tensor(values)
    return f"median {float(v.median()):+.3f}, p10 {float(v.quantile(0.1)):+.3f}, p90 {float(v.quantile(0.9)):+.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrain", default="temple_ascent")
    ap.add_argument("--section", default="stairs_up")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--planner-policy")
    args = ap.parse_args()
    log: list[dict] = []
    original = log_rejections(log)
    try:
        planner = load_planner_policy(deployed_planner_path(args.planner_policy, args.terrain))
        row = evaluate_deployment(planner, args.terrain, args.section, args.episodes, args.seed)["rows"][0]
    except UserInputError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    finally:
        Hierarchy._check = original
    print(f"{args.terrain} {args.section} seed {args.seed}: ESR {100 * row['esr']:.1f} %, fell "
          f"{100 * row['fell_rate']:.1f} %, infeasible {100 * row['infeasible_rate']:.1f} %, time-out "
          f"{100 * row['time_out_rate']:.1f} %; {len(log)} proposals refused from the measured phase")
    if not log:
        return
    tally = collections.Counter((e["change"], e["feasible_from_plan"]) for e in log)
    for (change, from_plan), count in sorted(tally.items()):
        print(f"  {change}: {count} refused, {'feasible' if from_plan else 'infeasible'} from the phase as planned")
    for name in FIXES:
        print(f"  made feasible by the planned {name}: {sum(name in e['fixed_by'] for e in log)} of {len(log)}")
    for key in ("dx_m", "dy_m", "dz_m", "planned_pitch_deg", "measured_pitch_deg"):
        print(f"  measured - planned {key}: {_spread([e[key] for e in log])}" if key.startswith("d")
              else f"  {key}: {_spread([e[key] for e in log])}")


if __name__ == "__main__":
    main()
