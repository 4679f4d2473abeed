"""Planner evaluation: the ESR (paper Sec. IV.B) and how the other episodes ended.

``evaluate_policy`` runs ``episodes`` environments side by side, each for exactly one episode
(deterministic actions: the Gaussian's mean), and counts how each first episode ended:
success (base within ``success_radius_m`` of the goal), infeasible proposal, solver failure,
or time-out after ``max_phases`` phases.
"""

from __future__ import annotations

import time
from pathlib import Path

import torch

from deepgait_warp.config import from_dict, to_dict
from deepgait_warp.learning.run_config import env_table_of, training_seed_of
from deepgait_warp.planner.config import PlannerEnvConfig, default_config
from deepgait_warp.transition_status import INFEASIBLE, SOLVER_FAILED


# Decoding fields a policy's metadata may lack, with the values they had before they existed
# (planner/config.py: ActionConfig): base attitude and neutral base before 18 Dec 2026, the
# three-foot support margin before 21 Dec 2026.
LEGACY_DECODING = {"attitude_reference": "level", "neutral_base_reach": "stance", "three_foot_margin_m": 0.0}


def env_config_for(meta: dict | None, terrain: str, num_envs: int, seed: int, start_stance: str | None = None,
                   **overrides) -> PlannerEnvConfig:
    """The policy's training env config (from its meta) moved onto ``terrain``/``seed``; episodes
    start around the stance the policy was trained from, or around ``start_stance`` where given
    (a ``robot.reach.STANCE_NAMES`` name)."""
    env_cfg = env_table_of(meta, "planner")
    if not env_cfg:
        if start_stance is not None:
            overrides = dict(overrides, episode=dict(overrides.get("episode", {}), start_stance=start_stance))
        return default_config(terrain, num_envs=num_envs, seed=seed, **overrides)
    data = to_dict(default_config(terrain))
    trained = dict(env_cfg)
    for key in ("action", "reward", "friction", "heightmap_clip_m", "goal_distance_clip_m"):
        if key in trained:
            data[key] = trained[key]
    if "action" in trained:
        # A policy trained before these decoding fields existed decoded the older way.
        data["action"] = {**LEGACY_DECODING, **data["action"]}
    if trained.get("terrain") == terrain and "episode" in trained:
        data["episode"] = trained["episode"]
    if trained.get("terrain") == terrain and "terrain_seed" in trained:
        data["terrain_seed"] = trained["terrain_seed"]
    if "start_stance" in trained.get("episode", {}):
        # the stance its observations saw at the start of every episode, on any terrain
        data["episode"] = dict(data["episode"], start_stance=trained["episode"]["start_stance"])
    if start_stance is not None:
        data["episode"] = dict(data["episode"], start_stance=start_stance)
    # The phase budget is part of the evaluation protocol, not of the policy: a run trained with
    # longer episodes (e.g. on crossings) is measured with the terrain's default budget.
    data["episode"] = dict(data["episode"], max_phases=to_dict(default_config(terrain))["episode"]["max_phases"])
    data.update(num_envs=num_envs, seed=seed, **overrides)
    # The ESR is measured on the paper's start distribution, whatever curriculum trained the policy.
    data["episode"] = dict(data["episode"], focus_regions="", focus_share=0.0, section_share=0.0)
    return from_dict(PlannerEnvConfig, data, where="planner")


def bind_policy(policy, env) -> None:
    """A model-based planner that plans against its env (``planner/search.py``) is given it."""
    bind = getattr(policy, "bind", None)
    if bind is not None:
        bind(env)


@torch.no_grad()
def evaluate_policy(policy, cfg: PlannerEnvConfig, env=None) -> dict:
    from deepgait_warp.planner.env import PlannerEnv

    t0 = time.perf_counter()
    env = env or PlannerEnv(cfg)
    bind_policy(policy, env)
    n = env.num_envs
    finished = torch.zeros(n, dtype=torch.bool)
    success = torch.zeros(n, dtype=torch.bool)
    infeasible = torch.zeros(n, dtype=torch.bool)
    solver = torch.zeros(n, dtype=torch.bool)
    timeout = torch.zeros(n, dtype=torch.bool)
    phases = torch.zeros(n)
    obs = env.get_observations()
    for _ in range(env.max_episode_length + 1):
        obs, _, dones, _ = env.step(policy(obs))
        info = env.last_info
        new = dones.bool().cpu() & ~finished
        success |= new & info["reached"].cpu()
        infeasible |= new & (info["status"].cpu() == INFEASIBLE)
        solver |= new & (info["status"].cpu() == SOLVER_FAILED)
        timeout |= new & info["time_outs"].cpu()
        phases = torch.where(new, info["episode_length"].cpu().float(), phases)
        finished |= new
        if finished.all():
            break
    k = max(int(success.sum()), 1)
    return {
        "terrain": cfg.terrain,
        "terrain_seed": cfg.terrain_seed,
        "terrain_file": cfg.terrain_file,
        "episodes": n,
        "seed": cfg.seed,
        "feasibility": cfg.feasibility,
        "esr": float(success.float().mean()),
        "mean_phases_to_goal": float(phases[success].sum() / k) if success.any() else None,
        "infeasible_rate": float(infeasible.float().mean()),
        "solver_failed_rate": float(solver.float().mean()),
        "time_out_rate": float(timeout.float().mean()),
        "wall_s": time.perf_counter() - t0,
    }


def terrain_label(result: dict) -> str:
    """"temple_ascent (terrain seed 0)", or the variant file's name when one was evaluated."""
    name = Path(result["terrain_file"]).stem if result.get("terrain_file") else result["terrain"]
    return f"{name} (terrain seed {result['terrain_seed']})"


def format_report(result: dict, policy_path: Path | str) -> str:
    mp = result["mean_phases_to_goal"]
    return (
        f"planner eval on {terrain_label(result)} ({result['episodes']} episodes, seed {result['seed']}, "
        f"{result['feasibility']} transitions) with {policy_path}:\n"
        f"  ESR                  {100 * result['esr']:.1f} %\n"
        f"  mean phases to goal  {'-' if mp is None else f'{mp:.1f}'}\n"
        f"  infeasible endings   {100 * result['infeasible_rate']:.1f} %\n"
        f"  solver failures      {100 * result['solver_failed_rate']:.1f} %\n"
        f"  time-outs            {100 * result['time_out_rate']:.1f} %\n"
        f"  wall time            {result['wall_s']:.1f} s"
    )


# --- ESR by terrain section ---------------------------------------------------------
# Default seed of section evaluations: neither the training seed of the shipped planners (their
# env config says 0) nor the seeds their checkpoints were selected on (10-12, docs/results.md),
# so no evaluation start repeats a training or selection draw. ``--seed`` overrides it.
SECTION_EVAL_SEED = 7
_ROW_KEYS = ("episodes", "esr", "infeasible_rate", "solver_failed_rate", "time_out_rate", "mean_phases_to_goal", "wall_s")


def training_seed(meta: dict | None) -> int | None:
    """The seed of the env the policy was trained in (its starts and goals), if recorded."""
    return training_seed_of(meta)


def evaluate_sections(policy, meta: dict | None, terrain_name: str, section_choice: str, episodes: int,
                      seed: int, feasibility: str = "lp", baselines: bool = True, search: bool = False,
                      retries: int = 0, retry_noise: float = 0.3, lookahead: int | None = None,
                      lookahead_depth: int = 1, start_stance: str | None = None, **overrides) -> dict:
    """ESR of ``policy`` (and the baselines, on the same episodes) per section of the terrain.

    Every (section, policy) row runs ``episodes`` episodes in a fresh env with the same seed, so all
    policies start from the same phases towards the same goals. A section's phase budget is
    ``sections.phase_budget`` (its episodes are longer than the training ones). ``overrides``: config
    fields such as ``terrain_seed`` or ``terrain_file`` (held-out layouts and terrain variants).
    ``search``: the LP-search crawl (``planner/search.py``) too, a row after the baselines.
    ``retries`` > 0: also the policy with that many LP-checked retries per refused proposal
    (``planner/checked.py``, Gaussian of ``retry_noise``; ``lookahead``, ``lookahead_depth``: its
    lookahead), a row after the policy's. ``start_stance``: episodes start around that stance rather
    than the policy's own (``env_config_for``)."""
    from deepgait_warp.planner.baselines import baseline_env_config, baseline_policies
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.sections import phase_budget, select_sections
    from deepgait_warp.planner.config import load_env_terrain
    from deepgait_warp.planner.terrain_view import TerrainView

    base_cfg = env_config_for(meta, terrain_name, episodes, seed, start_stance, feasibility=feasibility, **overrides)
    terrain = load_env_terrain(base_cfg)
    sections = select_sections(terrain, section_choice)     # an unknown name fails before any work
    view = TerrainView(terrain, device=base_cfg.device)
    rows = []
    for section in sections:
        ep = base_cfg.episode
        budget = phase_budget(section, ep.max_phases, ep.goal_distance_range_m, ep.success_radius_m)
        cfg = env_config_for(meta, terrain_name, episodes, seed, feasibility=feasibility,
                             episode=dict(to_dict(ep), max_phases=budget), **overrides)
        policies = {"policy": (policy, cfg)}
        if retries > 0:
            from deepgait_warp.planner.checked import CHECKED_NAME, CheckedPlanner

            checked = CheckedPlanner(policy, retries, retry_noise, seed, lookahead, lookahead_depth)
            policies[CHECKED_NAME] = (checked, cfg)
        if baselines:
            baseline_cfg = baseline_env_config(cfg)
            policies |= {name: (pol, baseline_cfg) for name, pol in
                         baseline_policies(cfg.action, budget, cfg.episode.gap_depth_m).items()}
        if search:
            from deepgait_warp.planner.search import SEARCH_NAME, search_baseline

            policies[SEARCH_NAME] = search_baseline(cfg, budget)
        for name, (pol, pol_cfg) in policies.items():
            env = PlannerEnv(pol_cfg, view=view, section=section)
            result = evaluate_policy(pol, pol_cfg, env)
            rows.append({"section": section.name, "region": section.region, "policy": name,
                         "phase_budget": budget, **{k: result[k] for k in _ROW_KEYS}})
            if hasattr(pol, "lp_cases"):
                rows[-1]["lp_checks_per_phase"] = pol.lp_cases / max(env.steps * episodes, 1)
    return {"terrain": terrain_name, "terrain_seed": base_cfg.terrain_seed, "terrain_file": base_cfg.terrain_file,
            "seed": seed, "retries": retries, "retry_noise": retry_noise if retries > 0 else None,
            "lookahead": lookahead if retries > 0 else None,
            "lookahead_depth": lookahead_depth if retries > 0 and lookahead is not None else None,
            "training_seed": training_seed(meta), "feasibility": feasibility, "rows": rows}


def format_section_table(result: dict, policy_path: Path | str) -> str:
    trained = result["training_seed"]
    held_out = "held out" if trained is not None and trained != result["seed"] else "NOT held out"
    lines = [f"planner ESR by section on {terrain_label(result)}, "
             f"evaluation seed {result['seed']} ({held_out}: the policy trained with seed {trained}), "
             f"{result['feasibility']} transitions; policy {policy_path}",
             f"{'section':<16} {'policy':<15} {'episodes':>8} {'ESR %':>6} {'infeas %':>8} {'solver %':>8} "
             f"{'t-out %':>7} {'phases':>6} {'budget':>6}"]
    for r in result["rows"]:
        mp = r["mean_phases_to_goal"]
        lines.append(f"{r['section']:<16} {r['policy']:<15} {r['episodes']:>8} {100 * r['esr']:>6.1f} "
                     f"{100 * r['infeasible_rate']:>8.1f} {100 * r['solver_failed_rate']:>8.1f} "
                     f"{100 * r['time_out_rate']:>7.1f} {'-' if mp is None else f'{mp:.1f}':>6} {r['phase_budget']:>6}")
    lines.append("phases: mean phases of the successful episodes; budget: the section's phase limit")
    if result.get("retries"):
        ahead = ("" if result.get("lookahead") is None
                 else f", lookahead {result['lookahead']} draws x {result['lookahead_depth']} phases")
        lines.append(f"policy+retries: the policy with {result['retries']} LP-checked retries "
                     f"(sigma {result['retry_noise']}{ahead}; planner/checked.py)")
    return "\n".join(lines)
