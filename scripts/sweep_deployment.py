"""The deployed hierarchy under different controller and deployment settings, on the same episodes
(tuning: use a seed the figures in docs/results.md do not use).

    python scripts/sweep_deployment.py --terrain temple_ascent --section stairs_down --episodes 64 --seed 11 \\
        - press_m=0.0 support_weight=0.5 kp_nm_per_rad=300,kd_nms_per_rad=12

Each positional argument is one setting: comma-separated ``name=value`` pairs (``-`` for the
defaults), each name a field of ``ModelBasedConfig``, of ``PlannedBaseController``
(``support_weight``, ``lead_s``), of the LP-search crawl's options (``SEARCH_OPTION_FIELDS``, over
``DEPLOYED_SEARCH_OPTIONS``; with ``--planner search_crawl``), of ``DeploymentConfig``, of the planner's ``ActionConfig`` (its
decoding, e.g. ``foothold_edge_radius_m``) or of ``SimConfig`` (the joint PD's gains).
Every setting runs the same episodes (starts, goals, spawn) from the same seed, the shipped planner
deployed on the terrain (``--planner search_crawl``: the LP-search crawl in its env config, as
``deepgait run --planner search_crawl``), the planned-base controller; one line per setting: ESR, falls, infeasible
endings, time-outs, LP rejections per episode.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import int_at_least
from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.model_based import ModelBasedConfig
from deepgait_warp.controller.planned_base import PlannedBaseController
from deepgait_warp.deployment.config import DeploymentConfig, deployed_planner_path
from deepgait_warp.errors import UserInputError
from deepgait_warp.planner.config import ActionConfig
from deepgait_warp.planner.search import SEARCH_OPTION_FIELDS, parse_search_options
from deepgait_warp.sim.world import SimConfig

CONTROLLER_FIELDS = ("support_weight", "lead_s")
TABLES = {"model_based": ModelBasedConfig, "deployment": DeploymentConfig, "action": ActionConfig, "sim": SimConfig}


def parse_setting(text: str) -> dict[str, dict]:
    """``name=value,...`` -> {"model_based": {...}, "controller": {...}, "deployment": {...}, "action": {...},
    "sim": {...}}."""
    out: dict[str, dict] = {"model_based": {}, "controller": {}, "search": {}, "deployment": {}, "action": {}, "sim": {}}
    if text == "-":
        return out
    fields = {table: {f.name: f.type for f in dataclasses.fields(cls)} for table, cls in TABLES.items()}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        if not sep:
            raise UserInputError(f"setting {item!r}: expected name=value")
        if key in SEARCH_OPTION_FIELDS:
            out["search"].update(parse_search_options(item))
            continue
        if key in CONTROLLER_FIELDS:
            out["controller"][key] = float(value)
            continue
        table = next((t for t, names in fields.items() if key in names), None)
        if table is None:
            allowed = sorted({*CONTROLLER_FIELDS, *SEARCH_OPTION_FIELDS, *(n for names in fields.values() for n in names)})
            raise UserInputError(f"setting {key!r} is not a field; expected one of {', '.join(allowed)}")
        kind = fields[table][key]
        out[table][key] = (value if kind in (str, "str") else int(value) if kind in (int, "int")
                           else float(value))
    return out


def build_controller(setting: dict[str, dict]) -> PlannedBaseController:
    """The planned-base controller of a parsed setting: its own defaults (those `deepgait run`
    deploys) with the setting's ModelBasedConfig and controller fields changed."""
    mb = dataclasses.replace(PlannedBaseController().cfg, **setting["model_based"])
    return PlannedBaseController(mb, **setting["controller"])


def run_setting(setting: dict[str, dict], terrain: str, section_name: str, episodes: int, seed: int,
                planner_name: str = "policy") -> dict:
    from deepgait_warp.deployment.evaluate import planner_env_config, planner_for, run_row
    from deepgait_warp.planner.config import load_env_terrain
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.policy import load_planner_policy
    from deepgait_warp.planner.sections import phase_budget, select_sections
    from deepgait_warp.planner.terrain_view import TerrainView

    planner = load_planner_policy(deployed_planner_path(None, terrain))
    cfg = planner_env_config(planner_name, env_config_for(planner.meta, terrain, episodes, seed))
    if setting["action"]:
        cfg = dataclasses.replace(cfg, action=dataclasses.replace(cfg.action, **setting["action"]))
    terr = load_env_terrain(cfg)
    ep = cfg.episode
    if section_name == "none":       # the terrain's own episodes (goals 1-2 m from the start)
        section, budget = None, ep.max_phases
    else:
        (section,) = select_sections(terr, section_name)
        budget = phase_budget(section, ep.max_phases, ep.goal_distance_range_m, ep.success_radius_m)
    if setting["search"] and planner_name != "search_crawl":
        raise UserInputError(f"settings {', '.join(setting['search'])} are the search's: need --planner search_crawl")
    planner = planner_for(planner_name, planner, cfg.action, budget, ep.gap_depth_m, setting["search"])
    controller = build_controller(setting)
    ccfg = ControllerEnvConfig()
    if setting["sim"]:
        ccfg = dataclasses.replace(ccfg, sim=dataclasses.replace(ccfg.sim, **setting["sim"]))
    row = run_row(planner, controller, cfg, TerrainView(terr, device=cfg.device), section, budget, seed,
                  DeploymentConfig(**setting["deployment"]), ccfg, planner_only=False, label=section_name)
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrain", default="temple_ascent")
    ap.add_argument("--section", default="stairs_down", help="a section of the terrain, or none: its own episodes")
    ap.add_argument("--episodes", type=int_at_least(1), default=64)
    ap.add_argument("--seed", type=int_at_least(0), default=11)
    ap.add_argument("--planner", choices=("policy", "search_crawl"), default="policy",
                    help="the shipped planner (policy) or the LP-search crawl")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("settings", nargs="+")
    args = ap.parse_args()
    torch.set_num_threads(1)
    try:
        parsed = [parse_setting(s) for s in args.settings]
        rows = []
        for text, setting in zip(args.settings, parsed):
            with quiet_stdout(True):
                row = run_setting(setting, args.terrain, args.section, args.episodes, args.seed, args.planner)
            rows.append({"setting": text, **row})
            print(f"{text:<50} ESR {100 * row['esr']:5.1f} %  fell {100 * row['fell_rate']:5.1f} %  infeasible "
                  f"{100 * row['infeasible_rate']:5.1f} %  time-out {100 * row['time_out_rate']:5.1f} %  "
                  f"LP rejections/ep {row['lp_rejections_per_episode']:.2f}", file=sys.stderr if args.json else sys.stdout,
                  flush=True)
    except UserInputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
