#!/usr/bin/env python
"""Why a planner's proposals are refused on a terrain section: leg reach, CoM box, or dynamics.

    python scripts/diagnose_section_rejections.py --terrain temple_ascent --section stairs_down
                                                  [--envs 128] [--steps 30] [--seed 7]
                                                  [--policy P | --baseline "heightmap crawl"]

Rolls the policy out (deterministic actions) in the section's episodes (planner/sections.py;
finished episodes restart) and classifies every proposal the LP refuses:

* reach_ball: a stance foot of either phase lies beyond its leg's reach (robot/reach.py);
* box_decided: feasible once the CoM box is lifted and the reach check is off, i.e. the
  kinematic rows alone refused it;
* dynamics_decided: still infeasible without box and reach check (cones, timing).

reach_ball overlaps the other two. ``--baseline`` rolls out one of the section table's baselines
(planner/baselines.py) on the same episodes instead. Prints one JSON object.
"""

import argparse
import json

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.feasibility import FeasibilityConfig, check_transitions
from deepgait_warp.feasibility.bench import unbounded_com_box
from deepgait_warp.planner.actions import decode_actions
from deepgait_warp.planner.baselines import baseline_policies
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED, env_config_for
from deepgait_warp.learning.shipped import resolve_policy
from deepgait_warp.planner.policy import load_planner_policy
from deepgait_warp.planner.sections import select_sections
from deepgait_warp.robot.reach import feet_within_reach
from deepgait_warp.terrain import load_terrain


def _beyond_reach(phase) -> torch.Tensor:
    return ~feet_within_reach(phase.base_rotation, phase.base_position, phase.feet, phase.contacts)


@torch.no_grad()
def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--terrain", default="temple_ascent")
    parser.add_argument("--section", required=True)
    parser.add_argument("--envs", type=int_at_least(1), default=128)
    parser.add_argument("--steps", type=int_at_least(1), default=30)
    parser.add_argument("--seed", type=int_at_least(0), default=SECTION_EVAL_SEED)
    parser.add_argument("--policy", default=None)
    parser.add_argument("--baseline", default=None, help="a baseline of the section table instead of the policy")
    args = parser.parse_args()
    if args.section == "all":
        parser.error("--section: one section at a time (its name), not 'all'")
    try:
        with quiet_stdout(True):
            policy = load_planner_policy(resolve_policy(args.policy, "planner", args.terrain))
            cfg = env_config_for(policy.meta, args.terrain, args.envs, args.seed)
            (section,) = select_sections(load_terrain(cfg.terrain, cfg.terrain_seed), args.section)
            env = PlannerEnv(cfg, section=section)
            if args.baseline is not None:
                baselines = baseline_policies(cfg.action, env.max_episode_length, cfg.episode.gap_depth_m)
                if args.baseline not in baselines:
                    raise UserInputError(f"--baseline: {args.baseline!r} is not a baseline; expected one of "
                                         + ", ".join(repr(b) for b in baselines))
                policy = baselines[args.baseline]
    except UserInputError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    counts = {"proposals": 0, "refused": 0, "reach_ball": 0, "box_decided": 0, "dynamics_decided": 0}
    obs = env.get_observations()
    for _ in range(args.steps):
        actions = policy(obs)
        proposal, _ = decode_actions(actions.to(torch.float32), env.phase, env.view.height_at, env.cfg.action)
        prev, nxt = env.phase.to_support_phase(), proposal.to_support_phase()
        refused = torch.nonzero(~check_transitions(prev, nxt, cfg.friction).feasible).flatten()
        counts["proposals"] += len(prev)
        if len(refused):
            p, n = prev.select(refused), nxt.select(refused)
            with unbounded_com_box():
                free = check_transitions(p, n, cfg.friction, FeasibilityConfig(check_reach=False)).feasible
            ball = _beyond_reach(p) | _beyond_reach(n)
            counts["refused"] += len(refused)
            counts["reach_ball"] += int(ball.sum())
            counts["box_decided"] += int((free & ~ball).sum())
            counts["dynamics_decided"] += int((~free).sum())
        obs, _, _, _ = env.step(actions)
    print(json.dumps({"terrain": args.terrain, "section": args.section, "seed": args.seed,
                      "policy": args.baseline or "policy", **counts}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
