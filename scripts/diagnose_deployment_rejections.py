"""Why the LP refuses deployed proposals: for every proposal refused from a robot's measured phase,
what the measured phase got wrong against the phase as planned.

    python scripts/diagnose_deployment_rejections.py --terrain temple_ascent --section stairs_up --episodes 32 --seed 11
    python scripts/diagnose_deployment_rejections.py --terrain temple_ascent --section gaps --planner search_crawl \
        --measured-only

Runs one ``deepgait run`` row (the planner deployed on the terrain over the planned-base controller)
and logs every proposal the LP refuses from the measured phase (before the check on the plan, the
re-plan under the planned base, the retries and the fallback): the phase change (4->3: a lift,
3->4: a landing), whether the phase as planned allows it, and which measured quantity, put back to
its planned value alone (base position, base height, velocity, attitude, stance feet, the base's
pose and velocity together), makes it feasible. A planner that plans against the LP (``--planner
search_crawl``) plans again from each such phase, after the row, and its new proposal is checked;
any other planner's refused proposal is checked again as it was. Then the medians and 10th/90th
percentiles of the measured-minus-planned base position (heading frame: x forward) and pitch.
``--measured-only`` turns the deployment's re-plan under the planned base off
(``DeploymentConfig.replan_from_reference``). Tuning seeds only: the held-out seed 7 stays for the
figures in docs/results.md.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses

import torch

from deepgait_warp.deployment.config import DeploymentConfig, deployed_planner_path
from deepgait_warp.deployment.evaluate import PLANNERS, evaluate_deployment
from deepgait_warp.errors import UserInputError
from deepgait_warp.deployment.hierarchy import Hierarchy, under_planned_base
from deepgait_warp.frames import rotate_xy_by_yaw
from deepgait_warp.planner.actions import decode_actions
from deepgait_warp.planner.observations import observe_phases
from deepgait_warp.planner.policy import load_planner_policy
from deepgait_warp.planner.search import PlanningContext
from deepgait_warp.transition_status import FEASIBLE

FIXES = ("position", "height", "velocity", "euler", "feet", "base")


def _swap(measured, planned, name: str):
    """``measured`` with one quantity put back to its planned value ("base": the base's pose and
    velocity, the feet as measured)."""
    if name == "base":
        return under_planned_base(measured, planned)
    if name == "height":
        position = measured.position.clone()
        position[:, 2] = planned.position[:, 2].to(position)
        return dataclasses.replace(measured, position=position)
    return dataclasses.replace(measured, **{name: getattr(planned, name).to(getattr(measured, name))})


def log_rejections(log: list[dict]):
    """Wraps ``Hierarchy._check`` (the LP check of each replan's proposals) so that every batch of
    proposals refused from the measured phase lands in ``log`` (the phases as planned and as
    measured (timed), the proposals, the goals and phases used); returns the original to restore."""
    original = Hierarchy._check

    def check(self, planned, timed, proposal, rows):
        refused = (self.transition(timed, proposal) != FEASIBLE).nonzero().squeeze(1)
        if refused.numel() > 0:
            r = rows[refused]
            log.append({"planned": planned.select(refused).clone(), "timed": timed.select(refused).clone(),
                        "proposal": proposal.select(refused).clone(),
                        "goal": self.goal[r].clone(), "used": self.phases_used[r].clone()})
        return original(self, planned, timed, proposal, rows)

    Hierarchy._check = check
    return original


def analyse(hierarchy, batch: dict) -> list[dict]:
    """One entry per refused proposal of a logged batch: whether the phase as planned allows it and
    which quantities put back to their planned values do; a planner bound to the LP plans again from
    each changed phase, any other's proposal is checked again."""
    h = hierarchy
    p, m, q = batch["planned"], batch["timed"], batch["proposal"]
    on_plan = dataclasses.replace(p, t_elapsed=m.t_elapsed, t_switch=m.t_switch)
    planner, pcfg = h.planner_policy, h.planner_cfg

    def feasible_from(start):
        if not hasattr(planner, "bind"):
            return h.transition(start, q) == FEASIBLE
        planner.bind(PlanningContext(start, batch["goal"], batch["used"], h.view, pcfg, h.transition, h.max_phases))
        actions = planner(observe_phases(h.view, pcfg, h.max_phases, start, batch["goal"], batch["used"]))
        replanned, _ = decode_actions(actions.float(), start, h.view.height_at, pcfg.action)
        return h.transition(start, replanned) == FEASIBLE

    from_plan = feasible_from(on_plan)
    fixed = {name: feasible_from(_swap(m, on_plan, name)) for name in FIXES}
    offset = (m.position - p.position.to(m.position)).float()
    offset_h = rotate_xy_by_yaw(offset[:, :2], -p.yaw.float())
    return [{"change": f"{int(p.contacts[j].sum())}->{int(q.contacts[j].sum())}",
             "feasible_from_plan": bool(from_plan[j]),
             "fixed_by": [name for name in FIXES if bool(fixed[name][j])],
             "dx_m": float(offset_h[j, 0]), "dy_m": float(offset_h[j, 1]), "dz_m": float(offset[j, 2]),
             "planned_pitch_deg": float(p.euler[j, 1]) * 57.2958,
             "measured_pitch_deg": float(m.euler[j, 1]) * 57.2958} for j in range(q.num)]


class _Keep:
    """A recorder that only keeps its hierarchy (the planner, LP and terrain the analysis reuses)."""

    def __init__(self, hierarchy):
        self.h = hierarchy

    def capture(self) -> None:
        pass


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
    ap.add_argument("--planner", choices=PLANNERS, default="policy", help="the planner deployed (as deepgait run --planner)")
    ap.add_argument("--measured-only", action="store_true",
                    help="no re-plan under the planned base (DeploymentConfig.replan_from_reference off)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    batches: list[dict] = []
    original = log_rejections(batches)
    try:
        planner = load_planner_policy(deployed_planner_path(args.planner_policy, args.terrain))
        result = evaluate_deployment(planner, args.terrain, args.section, args.episodes, args.seed,
                                     planners=(args.planner,), recorders=[_Keep],
                                     deploy_cfg=DeploymentConfig(replan_from_reference=not args.measured_only))
    except UserInputError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    finally:
        Hierarchy._check = original
    row, hierarchy = result["rows"][0], result["recorders"][0].h
    log = [entry for batch in batches for entry in analyse(hierarchy, batch)]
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
