"""``deepgait bench planner``: planner environment steps per second and where the time goes.

Runs the planner env (N environments, batched) with a policy in the loop and times K steps,
split into the transition check (the LP), the heightmaps, the policy and the rest (decoding,
rewards, resets, observations). The baseline measured in the same run is the same loop with the
quasi-static stand-in check instead of the LP, so the ratio shows what the LP costs.
"""

from __future__ import annotations

import time

import torch


def _policy_for(env, policy_path):
    if policy_path is not None:
        from deepgait_warp.planner.policy import load_planner_policy

        return load_planner_policy(policy_path)
    from deepgait_warp.learning.checkpoint import build_actor, obs_spec_of
    from deepgait_warp.planner.policy import planner_train_cfg

    cfg = planner_train_cfg()
    cfg["obs_groups"] = {k: list(v) for k, v in cfg["obs_groups"].items()}
    actor = build_actor({"train_cfg": cfg, "obs_spec": obs_spec_of(env.get_observations()),
                         "num_actions": env.num_actions})
    actor.eval()
    return lambda obs: actor(obs)


@torch.no_grad()
def time_env(terrain: str, num_envs: int, steps: int, feasibility: str, policy_path=None, seed: int = 0) -> dict:
    from deepgait_warp.planner.config import default_config
    from deepgait_warp.planner.env import PlannerEnv

    env = PlannerEnv(default_config(terrain, num_envs=num_envs, seed=seed, feasibility=feasibility))
    policy = _policy_for(env, policy_path)
    obs = env.get_observations()
    for _ in range(2):  # warm-up (kernel loads, allocator)
        obs, *_ = env.step(policy(obs))
    lp0, hm0, h0 = env.transition.seconds, env.view.heightmap_seconds, env.view.height_seconds
    policy_s = 0.0
    accepted = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        t1 = time.perf_counter()
        act = policy(obs)
        policy_s += time.perf_counter() - t1
        obs, _, _, extras = env.step(act)
        accepted += float(extras["log"]["/planner/feasible_rate"])
    total = time.perf_counter() - t0
    lp = env.transition.seconds - lp0
    hm = env.view.heightmap_seconds - hm0
    raster = env.view.height_seconds - h0
    return {
        "terrain": terrain, "num_envs": num_envs, "steps": steps, "feasibility": feasibility,
        "env_steps_per_s": num_envs * steps / total,
        "wall_s": total,
        "share_transition": lp / total, "share_heightmap": hm / total, "share_policy": policy_s / total,
        "share_raster_lookups": raster / total,
        "share_other": max(0.0, 1.0 - (lp + hm + policy_s + raster) / total),
        "feasible_rate": accepted / steps,
        "threads": torch.get_num_threads(),
    }


def run_bench(terrain: str = "flat_world", num_envs: int = 256, steps: int = 20, policy_path=None) -> dict:
    baseline = time_env(terrain, num_envs, steps, "static", policy_path)
    result = {"baseline_static": baseline}
    try:
        lp = time_env(terrain, num_envs, steps, "lp", policy_path)
        lp["ratio_to_static"] = lp["env_steps_per_s"] / baseline["env_steps_per_s"]
        result["lp"] = lp
    except ImportError as exc:  # the feasibility package is not there
        result["lp"] = {"error": f"{type(exc).__name__}: {exc}"}
    return result


def format_bench(result: dict) -> str:
    lines = []
    for key in ("lp", "baseline_static"):
        r = result[key]
        if "error" in r:
            lines.append(f"{key}: not measured ({r['error']})")
            continue
        lines.append(
            f"{key:16s} {r['terrain']} N={r['num_envs']} x {r['steps']} steps: "
            f"{r['env_steps_per_s']:8.0f} env steps/s  (transition {100 * r['share_transition']:.0f} %, "
            f"heightmaps {100 * r['share_heightmap']:.0f} %, policy {100 * r['share_policy']:.0f} %, "
            f"raster {100 * r['share_raster_lookups']:.0f} %, other {100 * r['share_other']:.0f} %; "
            f"feasible {100 * r['feasible_rate']:.0f} %)"
        )
    if "ratio_to_static" in result.get("lp", {}):
        lines.append(f"LP env / static-check env speed ratio: {result['lp']['ratio_to_static']:.3f}")
    return "\n".join(lines)
