#!/usr/bin/env python
"""Where a planner departs from the LP-search crawl on a section, and where its episodes end.

    python scripts/diagnose_clone.py --policy CLONED.pt [--terrain temple_ascent] [--section gaps]
                                     [--envs 32] [--steps 140] [--seed 10]

Rolls the policy out (deterministic actions) on the section's crossings (finished episodes
restart) and, at every state it reaches, asks the LP-search crawl (planner/search.py) what it
would propose there. Prints one JSON object: the share of phases whose contact choice agrees
with the search's, the mean squared difference per action number (largest first), and per
ending (success, infeasible, solver failed, time-out) the count and the base's position along x
when it ended; for refused proposals also whether they were lifts or landings and how many
landing feet were set into a gap (below the section's ground by more than the gap depth).
The policy is decoded in its own env config (a clone of the search: 0.45 m steps). The default
seed 10 is a selection seed, not the held-out evaluation seed 7.
"""

from __future__ import annotations

import argparse
import json

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.transition_status import STATUS_NAMES
from deepgait_warp.planner.actions import action_names, num_contact_logits
from deepgait_warp.planner.config import load_env_terrain
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import env_config_for
from deepgait_warp.planner.policy import load_planner_policy
from deepgait_warp.planner.search import search_crawl_for
from deepgait_warp.planner.sections import select_sections, with_phase_budget
from deepgait_warp.planner.terrain_view import TerrainView


@torch.no_grad()
def diagnose(policy, cfg, section, steps: int) -> dict:
    view = TerrainView(load_env_terrain(cfg), device=cfg.device)
    env = PlannerEnv(cfg, view=view, section=section)
    search = search_crawl_for(cfg, env.max_episode_length).bind(env)
    names = action_names(cfg.action)
    k = num_contact_logits(cfg.action)
    obs = env.get_observations()
    square_error = torch.zeros(len(names))
    phases = agree = 0
    endings: dict[str, list[float]] = {}
    refused = {"lift": 0, "landing": 0, "landing feet in a gap": 0}
    for _ in range(steps):
        action = policy(obs)
        label = search(obs).clamp(-1.0, 1.0)
        agree += int((action[:, :k].argmax(1) == label[:, :k].argmax(1)).sum())
        square_error += ((action.clamp(-1.0, 1.0) - label) ** 2).sum(0)
        phases += action.shape[0]
        x_m = env.phase.position[:, 0].clone()
        four = env.phase.contacts.all(1).clone()
        ground_m = env.phase.feet[..., 2].min(1).values.clone()
        obs, _, dones, _ = env.step(action)
        info = env.last_info
        for i in dones.nonzero().flatten().tolist():
            if bool(info["reached"][i]):
                name = "success"
            elif bool(info["time_outs"][i]):
                name = "time_out"
            else:
                name = STATUS_NAMES[int(info["status"][i])].lower()
                refused["lift" if four[i] else "landing"] += 1
                low = info["proposal"].feet[i, :, 2] < ground_m[i] - cfg.episode.gap_depth_m
                refused["landing feet in a gap"] += int((low & info["landing"][i]).sum())
            endings.setdefault(name, []).append(round(float(x_m[i]), 3))
    errors = sorted(zip(names, (square_error / phases).tolist()), key=lambda item: -item[1])
    return {"phases": phases, "contact_agreement": agree / phases,
            "mean_square_difference": {name: round(value, 5) for name, value in errors[:10]},
            "endings": {name: {"count": len(xs), "base_x_m": sorted(xs)} for name, xs in endings.items()},
            "refused": refused}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="a planner .pt checkpoint or .onnx file")
    parser.add_argument("--terrain", default="temple_ascent")
    parser.add_argument("--section", default="gaps")
    parser.add_argument("--envs", type=int_at_least(1), default=32)
    parser.add_argument("--steps", type=int_at_least(1), default=140)
    parser.add_argument("--seed", type=int_at_least(0), default=10)
    args = parser.parse_args()
    try:
        with quiet_stdout(True):
            policy = load_planner_policy(args.policy)
            cfg = env_config_for(policy.meta, args.terrain, args.envs, args.seed)
            section = select_sections(load_env_terrain(cfg), args.section)[0]
            cfg = with_phase_budget(cfg, section)
            result = diagnose(policy, cfg, section, args.steps)
    except UserInputError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    print(json.dumps({"policy": args.policy, "terrain": args.terrain, "section": args.section, "seed": args.seed,
                      "step_x_range_m": list(cfg.action.foot_step_x_range_m), **result}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
