"""Deployed episodes, measured: physics ESR beside the planner-only ESR of the same episodes.

A *row* is one (planner, controller, section) combination run on ``episodes`` robots at once:

- the starts and goals are the planner env's first draw for the evaluation seed (with a section:
  starts on the approach, goals beyond it, ``planner.sections``), so every row with the same seed
  and section walks the same episodes, and the planner-only ESR (the LP MDP without physics,
  ``planner.evaluate.evaluate_policy``) is measured on exactly those;
- physics ESR: base within the success radius of the goal, no fall, within the phase budget
  (``hierarchy.py``); falls, infeasible endings (LP rejections in a row), time-outs, LP
  rejections per episode, time to goal, and the controller's honest foothold metric over the
  deployed touchdowns.

Planners: the learned policy, or the planner baselines (``planner.baselines``). Controllers: the
model-based controller following the planner's base motion (``planned_base``, the default), the
model-based controller with its own base heuristic (``model_based``), or a controller policy.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

from deepgait_warp.config import to_dict
from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.deployment.config import DeploymentConfig
from deepgait_warp.deployment.hierarchy import Hierarchy
from deepgait_warp.deployment.outcomes import FALL_CAUSE_NAMES, FELL, INFEASIBLE, REACHED, TIME_OUT
from deepgait_warp.errors import UserInputError

# Planners by name ("policy": the learned one) and controllers by name, in table order.
PLANNERS = ("policy", "heightmap_crawl", "scripted_crawl", "search_crawl")
CONTROLLERS = ("planned_base", "model_based", "policy")
# Default evaluation seed: none of the seeds the shipped planners trained or were selected on.
DEPLOY_EVAL_SEED = 7


def planner_for(name: str, policy, action_cfg, budget: int, gap_depth_m: float, search_options: dict | None = None):
    """The planner callable of a --planner name (``action_cfg``: the decoding it runs in,
    ``planner_env_config``'s); the search with ``DEPLOYED_SEARCH_OPTIONS`` updated by ``search_options``."""
    from deepgait_warp.planner.baselines import HeightmapCrawl, ScriptedCrawl
    from deepgait_warp.planner.search import DEPLOYED_SEARCH_OPTIONS, SearchCrawl

    if name == "policy":
        return policy
    if name == "heightmap_crawl":
        return HeightmapCrawl(action_cfg, budget, gap_depth_m)
    if name == "scripted_crawl":
        return ScriptedCrawl(action_cfg, budget)
    if name == "search_crawl":
        return SearchCrawl(action_cfg, budget, gap_depth_m, **{**DEPLOYED_SEARCH_OPTIONS, **(search_options or {})})
    raise UserInputError(f"--planner: unknown planner {name!r}; expected one of {', '.join(PLANNERS)}")


def planner_env_config(name: str, cfg):
    """The planner env config a --planner name runs in: the policy's own ``cfg``; the baselines'
    current decoding (``planner.baselines.baseline_env_config``), the search's with its longer steps."""
    from deepgait_warp.planner.baselines import baseline_env_config
    from deepgait_warp.planner.search import search_env_config

    if name == "policy":
        return cfg
    return search_env_config(cfg) if name == "search_crawl" else baseline_env_config(cfg)


def controller_for(name: str, controller_policy=None):
    """The controller of a --controller name (a policy must be given for "policy")."""
    from deepgait_warp.controller.model_based import ModelBasedController, as_env_controller
    from deepgait_warp.controller.planned_base import PlannedBaseController

    if name == "planned_base":
        return PlannedBaseController()
    if name == "model_based":
        return ModelBasedController()
    if name == "policy":
        if controller_policy is None:
            raise UserInputError("--controller policy: needs --controller-policy FILE")
        return as_env_controller(controller_policy)
    raise UserInputError(f"--controller: unknown controller {name!r}; expected one of {', '.join(CONTROLLERS)}")


def _progress_line(hierarchy, t0: float, label: str):
    """Every 500 control steps, one line on stderr: simulated time, episodes still running,
    robot control steps (100 Hz) per second, and the time left at most (the episodes' time limit)."""
    limit_s = hierarchy.env.cfg.episode_length_s

    def show(steps: int, running: int) -> None:
        wall = time.monotonic() - t0
        sim_s = steps * hierarchy.env.dt
        rate = steps * hierarchy.num_envs / max(wall, 1e-9)
        left = (limit_s - sim_s) / max(sim_s / max(wall, 1e-9), 1e-9)
        print(f"  {label}: {sim_s:.0f} s simulated, {running}/{hierarchy.num_envs} episodes running, "
              f"{rate:,.0f} robot control steps/s, {wall:.0f} s elapsed, at most {left:.0f} s left", file=sys.stderr, flush=True)

    return show


def run_row(planner, controller, planner_cfg, view, section, budget: int, seed: int,
            deploy_cfg: DeploymentConfig | None = None, controller_cfg: ControllerEnvConfig | None = None,
            planner_only: bool = True, recorders=(), label: str = "deployment") -> dict:
    """One row (module doc): ``planner_cfg.num_envs`` episodes in physics, and the same episodes
    in the planner's MDP. ``recorders``: callables hierarchy -> recorder (``recording.py``),
    saved by the caller from ``row["_recorders"]``."""
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.evaluate import evaluate_policy

    cfg = dataclasses.replace(planner_cfg, episode=dataclasses.replace(planner_cfg.episode, max_phases=budget))
    shift = (deploy_cfg or DeploymentConfig()).foothold_edge_shift_m
    if shift > 0.0:
        cfg = dataclasses.replace(cfg, action=dataclasses.replace(cfg.action, foothold_edge_shift_m=shift))
    penv = PlannerEnv(cfg, view=view, section=section)
    start, goal = penv.phase.clone(), penv.goal.clone()
    reseed = getattr(planner, "reseed", lambda: None)     # a planner with random draws of its own
    reseed()
    t0 = time.monotonic()
    hierarchy = Hierarchy(planner, controller, cfg, view, penv.transition, start, goal, budget,
                          cfg=deploy_cfg, controller_cfg=controller_cfg, seed=seed)
    attached = [make(hierarchy) for make in recorders]
    out = hierarchy.run(recorders=attached, progress=_progress_line(hierarchy, t0, label))
    wall_s = time.monotonic() - t0
    n = cfg.num_envs
    outcome = out["outcome"].cpu()
    reached = outcome == REACHED
    track = hierarchy.env.tracking_summary()
    row = {
        "episodes": n,
        "esr": float(reached.float().mean()),
        "fell_rate": float((outcome == FELL).float().mean()),
        **{f"fell_{name}_rate": float((out["fall_cause"].cpu() == code).float().mean())
           for code, name in FALL_CAUSE_NAMES.items()},
        "infeasible_rate": float((outcome == INFEASIBLE).float().mean()),
        "time_out_rate": float((outcome == TIME_OUT).float().mean()),
        "lp_rejections_per_episode": float(out["rejections"].float().mean()),
        "mean_time_to_goal_s": float(out["end_time_s"].cpu()[reached].mean()) if bool(reached.any()) else None,
        "mean_phases_to_goal": float(out["phases"].cpu()[reached].float().mean()) if bool(reached.any()) else None,
        "footholds_within_5cm": track["footholds_within_5cm"],
        "planned_touchdowns": track["planned_touchdowns"],
        "touchdown_error_median_m": track["touchdown_error_median_m"],
        "falls_per_minute": track["falls_per_minute"],
        "phase_budget": budget,
        "sim_time_s": out["steps"] * hierarchy.env.dt,
        "wall_s": wall_s,
    }
    if planner_only:
        reseed()
        only = evaluate_policy(planner, cfg, PlannerEnv(cfg, view=view, section=section))
        row["planner_only_esr"] = only["esr"]
        row["esr_gap"] = only["esr"] - row["esr"]
    row = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
    if attached:
        row["_recorders"] = attached
    return row


def evaluate_deployment(planner_policy, terrain_name: str, section_choice: str | None, episodes: int, seed: int,
                        planners=("policy",), controllers=("planned_base",), controller_policy=None,
                        controller_cfg: ControllerEnvConfig | None = None,
                        deploy_cfg: DeploymentConfig | None = None, recorders=(), search_options: dict | None = None,
                        **overrides) -> dict:
    """Rows for every (section, planner, controller); ``section_choice`` None: the terrain's own
    episode distribution (goals 1-2 m from the start), else a section name or "all".
    ``recorders`` (hierarchy -> recorder) watch the first row only; they come back in
    ``result["recorders"]``. ``search_options``: ``planner_for``'s, for the search crawl."""
    from deepgait_warp.planner.config import load_env_terrain
    from deepgait_warp.planner.evaluate import env_config_for, training_seed
    from deepgait_warp.planner.sections import phase_budget, select_sections
    from deepgait_warp.planner.terrain_view import TerrainView

    if episodes < 1:
        raise UserInputError(f"--episodes: {episodes} is not allowed; expected an integer >= 1")
    meta = getattr(planner_policy, "meta", None)
    cfg = env_config_for(meta, terrain_name, episodes, seed, **overrides)
    terrain = load_env_terrain(cfg)
    sections = [None] if section_choice is None else select_sections(terrain, section_choice)
    built = {name: controller_for(name, controller_policy) for name in controllers}
    view = TerrainView(terrain, device=cfg.device)
    ep = cfg.episode
    rows, attached = [], []
    for section in sections:
        budget = ep.max_phases if section is None else phase_budget(section, ep.max_phases, ep.goal_distance_range_m,
                                                                    ep.success_radius_m)
        for pname in planners:
            planner_cfg = planner_env_config(pname, cfg)
            planner = planner_for(pname, planner_policy, planner_cfg.action, budget, ep.gap_depth_m, search_options)
            for cname, controller in built.items():
                first = not rows
                label = f"{'all episodes' if section is None else section.name} / {pname} / {cname}"
                row = run_row(planner, controller, planner_cfg, view, section, budget, seed, deploy_cfg, controller_cfg,
                              recorders=recorders if first else (), label=label)
                if first:
                    attached = row.pop("_recorders", [])
                rows.append({"section": "all episodes" if section is None else section.name,
                             "planner": pname, "controller": cname, **row})
    ccfg = controller_cfg or ControllerEnvConfig()
    return {"terrain": terrain_name, "terrain_seed": cfg.terrain_seed, "seed": seed,
            "training_seed": training_seed(meta), "joint_torque_limit_nm": ccfg.joint_torque_limit_nm,
            "base_mass_kg": ccfg.reset.base_mass_kg or None, "shank_length_m": ccfg.reset.shank_length_m or None,
            "friction_cone": ccfg.sim.friction_cone, "impratio": ccfg.sim.impratio,
            "deployment": to_dict(deploy_cfg or DeploymentConfig()), "rows": rows, "recorders": attached}


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def _retry_label(retries: dict | None) -> str:
    if not retries:
        return ""
    ahead = "" if retries["lookahead"] is None else f", lookahead {retries['lookahead']} x {retries['lookahead_depth']}"
    return f" with {retries['retries']} LP-checked retries (noise {retries['retry_noise']:g}{ahead})"


def format_table(result: dict) -> str:
    """The rows as a Markdown table."""
    trained = result["training_seed"]
    held = "held out" if trained is not None and trained != result["seed"] else "NOT held out"
    lines = [f"GP -> GC -> PD on {result['terrain']} (terrain seed {result['terrain_seed']}), evaluation seed "
             f"{result['seed']} ({held}), torque limit {result['joint_torque_limit_nm']:g} N m"
             + (f", {result['friction_cone']} friction cones (impratio {result['impratio']:g})"
                if result.get("friction_cone") else "")
             + (f", replans batched over {result['deployment']['replan_window_steps']} control steps"
                if "replan_window_steps" in result.get("deployment", {}) else "")
             + (f", base mass {result['base_mass_kg']:g} kg" if result.get("base_mass_kg") else "")
             + (f", shank {result['shank_length_m']:.3f} m" if result.get("shank_length_m") else "")
             + (f"; planner {Path(result['planner_policy']).name}" if result.get("planner_policy") else "")
             + _retry_label(result.get("planner_retries")),
             "",
             "| section | planner | controller | episodes | physics ESR % | planner-only ESR % | gap (points) "
             "| fell % (tipped over / body contact) | infeasible % | time-out % | LP rejections / ep "
             "| footholds within 5 cm % | time to goal s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        gap = r.get("esr_gap")
        t = r["mean_time_to_goal_s"]
        lines.append(f"| {r['section']} | {r['planner']} | {r['controller']} | {r['episodes']} | {_pct(r['esr'])} "
                     f"| {_pct(r.get('planner_only_esr'))} | {'-' if gap is None else f'{100 * gap:.1f}'} "
                     f"| {_pct(r['fell_rate'])} ({_pct(r.get('fell_tipped_over_rate'))} / {_pct(r.get('fell_body_contact_rate'))}) "
                     f"| {_pct(r['infeasible_rate'])} | {_pct(r['time_out_rate'])} "
                     f"| {r['lp_rejections_per_episode']:.2f} | {_pct(r['footholds_within_5cm'])} "
                     f"| {'-' if t is None else f'{t:.1f}'} |")
    return "\n".join(lines)
