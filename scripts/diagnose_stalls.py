#!/usr/bin/env python
"""Where a planner's section episodes stall: landings that gain nothing, and the stance they end in.

    python scripts/diagnose_stalls.py --terrain temple_ascent --section stepping_stones
        [--policy P | --search [--search-step-x-max 0.45] [--search-step-y 0.1] [--search-no-escape]]
        [--episodes 32] [--seed 10] [--min-gain 0.05] [--json]

Rolls the policy (deterministic actions) or the LP-search crawl (``planner/search.py``, in the
policy's env config) out on crossings of the section, with the section's phase budget, and
follows every episode to its first end. Per episode: its ending (reached, infeasible, solver
failed, time out), phases, landings, *stalled* landings (the landing foot moved less than
``--min-gain`` towards the goal: a foot set down on the stone it stood on), the stalled landings
among its last 20, and the stance width at its end (left-right distance of the feet in the heading
frame; the default stance's is 0.49 m). A time-out whose last landings all stall is a dead end, not
a slow gait. ``--search-step-x-max`` / ``--search-step-y`` set the search's foot step ranges
(along x up to M; across ±M) for a side run; ``--search-no-escape`` turns off its random choice
where nothing gains (``SearchCrawl``'s ``escape_seed``; on, it is the run's ``--seed``). Prints a
summary and one line per episode, or JSON.
"""

import argparse
import json

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import float_in_range, int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.frames import rotate_xy_by_yaw
from deepgait_warp.learning.shipped import resolve_policy
from deepgait_warp.planner.config import load_env_terrain
from deepgait_warp.planner.course import ENDINGS
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import env_config_for
from deepgait_warp.planner.policy import load_planner_policy
from deepgait_warp.planner.search import (SEARCH_STEP_X_RANGE_M, SEARCH_STEP_Y_RANGE_M, goal_direction, search_crawl_for,
                                          search_env_config)
from deepgait_warp.planner.sections import select_sections, with_phase_budget
from deepgait_warp.terrain.scenario import scenario_names
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, SOLVER_FAILED

# The last landings looked at to call an ending a dead end.
LAST_LANDINGS = 20


def ending_name(reached: bool, status: int, time_out: bool) -> str:
    """"reached", or the planner evaluation's name of a failure (``planner.course.ENDINGS``)."""
    if reached:
        return "reached"
    infeasible, solver_failed, timed_out = ENDINGS
    if status == INFEASIBLE:
        return infeasible
    if status == SOLVER_FAILED:
        return solver_failed
    return timed_out if time_out else "other"


@torch.no_grad()
def diagnose(policy, terrain: str, section_name: str, episodes: int, seed: int, min_gain_m: float,
             search: bool = False, step_x_max_m: float | None = None, step_y_m: float | None = None,
             escape: bool = True) -> dict:
    cfg = env_config_for(policy.meta, terrain, episodes, seed)
    (section,) = select_sections(load_env_terrain(cfg), section_name)
    cfg = with_phase_budget(cfg, section)
    if search:
        x_range = SEARCH_STEP_X_RANGE_M if step_x_max_m is None else (SEARCH_STEP_X_RANGE_M[0], step_x_max_m)
        y_range = SEARCH_STEP_Y_RANGE_M if step_y_m is None else (-step_y_m, step_y_m)
        cfg = search_env_config(cfg, x_range, y_range)
    env = PlannerEnv(cfg, section=section)
    if search:
        policy = search_crawl_for(cfg, env.max_episode_length, escape).bind(env)
    n = env.num_envs
    running = torch.ones(n, dtype=torch.bool)
    landed, stalled = [], []                       # per phase: (N,) bool, episodes still on their first run
    ending, phases, width = [""] * n, torch.zeros(n, dtype=torch.long), torch.zeros(n)
    obs = env.get_observations()
    for _ in range(env.max_episode_length + 1):
        before = env.phase.clone()
        direction = goal_direction(before.position, env.goal).cpu()
        obs, _, dones, _ = env.step(policy(obs))
        info = env.last_info
        accepted = info["status"].cpu() == FEASIBLE
        landing = (env.phase.contacts & ~before.contacts).cpu() & accepted[:, None]
        moved = ((env.phase.feet[..., :2] - before.feet[..., :2]).cpu() * direction[:, None]).sum(-1)
        landed.append(running & landing.any(1))
        stalled.append(landed[-1] & ((moved * landing).sum(1) < min_gain_m))
        ended = dones.bool().cpu() & running
        rel = rotate_xy_by_yaw(before.feet[..., :2] - before.position[:, None, :2], -before.yaw[:, None]).cpu()
        width = torch.where(ended, (rel[:, [0, 2], 1] - rel[:, [1, 3], 1]).mean(1), width)
        phases = torch.where(ended, info["episode_length"].cpu(), phases)
        for i in torch.nonzero(ended).flatten().tolist():
            ending[i] = ending_name(bool(info["reached"][i]), int(info["status"][i]), bool(info["time_outs"][i]))
        running &= ~ended
        if not bool(running.any()):
            break
    landed, stalled = torch.stack(landed), torch.stack(stalled)            # (T, N)
    from_end = landed.flip(0).cumsum(0).flip(0)                            # landings from each phase on
    stalled_of_last = (stalled & (from_end <= LAST_LANDINGS)).sum(0)
    rows = [{"episode": i, "ending": ending[i], "phases": int(phases[i]), "landings": int(landed[:, i].sum()),
             "stalled_landings": int(stalled[:, i].sum()), "stalled_of_last": int(stalled_of_last[i]),
             "end_stance_width_m": round(float(width[i]), 3)} for i in range(n)]
    endings = [r["ending"] for r in rows]
    return {"terrain": terrain, "section": section_name, "seed": seed, "episodes": n, "search": search,
            "foot_step_x_range_m": list(cfg.action.foot_step_x_range_m),
            "foot_step_y_range_m": list(cfg.action.foot_step_y_range_m), "min_gain_m": min_gain_m,
            "search_escape": escape if search else None,
            "esr": endings.count("reached") / n, "endings": {e: endings.count(e) for e in sorted(set(endings))},
            "episodes_detail": rows}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--terrain", required=True, help=f"one of {', '.join(scenario_names())}")
    parser.add_argument("--section", required=True, help="episodes that cross this section")
    parser.add_argument("--policy", default=None, help="a planner .pt or .onnx (default: the shipped one)")
    parser.add_argument("--search", action="store_true", help="the LP-search crawl instead, in the policy's env config")
    parser.add_argument("--search-step-x-max", type=float_in_range(0.1, 1.0), default=None, metavar="M",
                        help=f"with --search: its foot steps along x up to M (m; default {SEARCH_STEP_X_RANGE_M[1]})")
    parser.add_argument("--search-step-y", type=float_in_range(0.01, 0.5), default=None, metavar="M",
                        help=f"with --search: its foot steps across within ±M (m; default {SEARCH_STEP_Y_RANGE_M[1]})")
    parser.add_argument("--search-no-escape", action="store_true",
                        help="with --search: where nothing gains, the first feasible candidate, not a random one")
    parser.add_argument("--episodes", type=int_at_least(1), default=32)
    parser.add_argument("--seed", type=int_at_least(0), default=10)
    parser.add_argument("--min-gain", type=float_in_range(0.0, 0.5), default=0.05,
                        help="a landing moving its foot less than this towards the goal stalls (m)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    try:
        if args.terrain not in scenario_names():
            raise UserInputError(f"--terrain: {args.terrain!r} is not a terrain; expected one of {', '.join(scenario_names())}")
        if (args.search_step_x_max is not None or args.search_step_y is not None or args.search_no_escape) \
                and not args.search:
            raise UserInputError("--search-step-x-max/--search-step-y/--search-no-escape: only with --search")
        with quiet_stdout(True):
            path = resolve_policy(args.policy, "planner", args.terrain)
            result = diagnose(load_planner_policy(path), args.terrain, args.section, args.episodes, args.seed,
                              args.min_gain, args.search, args.search_step_x_max, args.search_step_y,
                              not args.search_no_escape)
    except UserInputError as exc:
        parser.exit(2, f"{parser.prog}: {exc}\n")
    result["policy"] = str(path)
    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    who = "LP-search crawl" if args.search else str(path)
    print(f"{who} on {args.terrain} {args.section}, seed {args.seed}, {result['episodes']} episodes: "
          f"ESR {100 * result['esr']:.1f} %, endings {result['endings']}; steps x {result['foot_step_x_range_m']}, "
          f"y {result['foot_step_y_range_m']} m")
    print("episode ending         phases landings stalled stalled_of_last_20 end_width_m")
    for r in result["episodes_detail"]:
        print(f"{r['episode']:7d} {r['ending']:14s} {r['phases']:6d} {r['landings']:8d} {r['stalled_landings']:7d} "
              f"{r['stalled_of_last']:18d} {r['end_stance_width_m']:11.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
