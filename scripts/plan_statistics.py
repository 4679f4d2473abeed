#!/usr/bin/env python
"""How a planner's plans look in its own MDP: what a quasi-static controller has to execute.

    python scripts/plan_statistics.py --terrain flat_world [--policy P ...] [--section S]
                                      [--envs 128] [--phases 40] [--seed 11] [--search]

Rolls each policy out (deterministic actions) from the same starts and reports, over the
accepted phases of the episodes still running, the 10th / 50th / 90th percentiles of:

* ``three_foot_margin_m``: how far the planned base lies inside the support triangle of a
  three-foot phase (negative: outside it), and the share of those phases below 3 cm;
* ``stance_width_m`` / ``stance_length_m``: left-right and front-hind distance of the feet in the
  heading frame;
* ``phase_s``: the planned phase duration (t_elapsed + t_switch);
* ``step_m``: horizontal length of each landing foot's step.

The planners decode with the metadata of each policy (``planner.evaluate.env_config_for``);
``--search`` adds the LP-search crawl (``planner/search.py``) in its own env config. Prints one
JSON object per planner.
"""

import argparse
import dataclasses
import json

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.frames import rotate_xy_by_yaw
from deepgait_warp.learning.shipped import resolve_policy
from deepgait_warp.planner.config import load_env_terrain
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import env_config_for
from deepgait_warp.planner.policy import load_planner_policy
from deepgait_warp.planner.search import SEARCH_NAME, search_crawl_for, search_env_config
from deepgait_warp.planner.sections import select_sections
from deepgait_warp.planner.support import support_margin_m
from deepgait_warp.terrain.scenario import scenario_names

# A three-foot base this close to its triangle's edge tips over under the controller's tracking error.
SHALLOW_M = 0.03


def quantiles(values: list[torch.Tensor]) -> dict | None:
    x = torch.cat(values).float() if values else torch.zeros(0)
    if x.numel() == 0:
        return None
    q = torch.quantile(x, torch.tensor([0.1, 0.5, 0.9]))
    return {"n": int(x.numel()), "p10": round(float(q[0]), 4), "median": round(float(q[1]), 4), "p90": round(float(q[2]), 4)}


@torch.no_grad()
def plan_statistics(policy, terrain: str, section: str | None, envs: int, phases: int, seed: int,
                    three_foot_margin_m: float | None = None, search: bool = False) -> dict:
    """The statistics of ``policy``'s plans; ``search``: of the LP-search crawl's, in the env
    config ``policy`` would run in."""
    cfg = env_config_for(policy.meta, terrain, envs, seed)
    if search:
        cfg = search_env_config(cfg)
    if three_foot_margin_m is not None:
        cfg = dataclasses.replace(cfg, action=dataclasses.replace(cfg.action, three_foot_margin_m=three_foot_margin_m))
    chosen = select_sections(load_env_terrain(cfg), section)[0] if section else None
    env = PlannerEnv(cfg, section=chosen)
    if search:
        policy = search_crawl_for(cfg, env.max_episode_length).bind(env)
    obs = env.get_observations()
    running = torch.ones(envs, dtype=torch.bool)
    shallow = []
    parts = {"three_foot_margin_m": [], "stance_width_m": [], "stance_length_m": [], "phase_s": [], "step_m": []}
    for _ in range(phases):
        before = env.phase.clone()
        obs, _, dones, _ = env.step(policy(obs))
        ok = running & ~dones.bool().cpu()
        ph = env.phase
        contacts, feet = ph.contacts.cpu()[ok], ph.feet.cpu()[ok].float()
        base = ph.position.cpu()[ok].float()
        three = contacts.sum(1) == 3
        if bool(three.any()):
            margin = support_margin_m(base[three, :2], feet[three, :, :2], contacts[three])
            parts["three_foot_margin_m"].append(margin)
            shallow.append(margin < SHALLOW_M)
        rel = rotate_xy_by_yaw(feet[..., :2] - base[:, None, :2], -ph.yaw.cpu()[ok].float().unsqueeze(1))
        parts["stance_width_m"].append((rel[:, [0, 2], 1] - rel[:, [1, 3], 1]).mean(1))
        parts["stance_length_m"].append((rel[:, [0, 1], 0] - rel[:, [2, 3], 0]).mean(1))
        parts["phase_s"].append((ph.t_elapsed + ph.t_switch).cpu()[ok].float())
        moved = (feet[..., :2] - before.feet.cpu()[ok][..., :2].float()).norm(dim=-1)
        parts["step_m"].append(moved[moved > 0.01])
        running &= ~dones.bool().cpu()
        if not bool(running.any()):
            break
    return {"terrain": terrain, "section": section, "seed": seed, "envs": envs,
            "three_foot_margin_setting_m": cfg.action.three_foot_margin_m,
            "three_foot_share_below_3cm": round(float(torch.cat(shallow).float().mean()), 4) if shallow else None,
            **{name: quantiles(v) for name, v in parts.items()}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--terrain", required=True, help=f"one of {', '.join(scenario_names())}")
    parser.add_argument("--policy", action="append", help="a planner .pt or .onnx (repeatable; default: the shipped one)")
    parser.add_argument("--section", default=None, help="episodes that cross this section")
    parser.add_argument("--envs", type=int_at_least(1), default=128)
    parser.add_argument("--phases", type=int_at_least(1), default=40)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--three-foot-margin", type=float, default=None, metavar="M",
                        help="decode with this ActionConfig.three_foot_margin_m (m) instead of the policy's")
    parser.add_argument("--search", action="store_true", help="the LP-search crawl too (in the first policy's env config)")
    args = parser.parse_args(argv)
    try:
        if args.three_foot_margin is not None and not 0.0 <= args.three_foot_margin <= 0.2:
            raise UserInputError(f"--three-foot-margin: {args.three_foot_margin:g} is out of range; expected 0 to 0.2 m")
        if args.terrain not in scenario_names():
            raise UserInputError(f"--terrain: {args.terrain!r} is not a terrain; expected one of {', '.join(scenario_names())}")
        for given in args.policy or [None]:
            with quiet_stdout(True):
                path = resolve_policy(given, "planner", args.terrain)
                stats = plan_statistics(load_planner_policy(path), args.terrain, args.section, args.envs, args.phases,
                                        args.seed, args.three_foot_margin)
            print(json.dumps({"policy": str(path), **stats}))
        if args.search:
            with quiet_stdout(True):
                path = resolve_policy((args.policy or [None])[0], "planner", args.terrain)
                stats = plan_statistics(load_planner_policy(path), args.terrain, args.section, args.envs, args.phases,
                                        args.seed, args.three_foot_margin, search=True)
            print(json.dumps({"policy": SEARCH_NAME, **stats}))
    except UserInputError as exc:
        parser.exit(2, f"{parser.prog}: {exc}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
