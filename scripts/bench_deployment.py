"""Benchmark GP -> GC -> PD against the bare controller environment (same run, interleaved).

    python scripts/bench_deployment.py [--num-envs 64] [--steps 600] [--terrain flat_world]
                                       [--replan-window STEPS ...] [--implementation warp torch] [--json]

Times, step by step in turn so that load from other processes hits all alike:

- bare: ``ControllerEnv.step`` of N robots with zero actions (physics, sensing, rewards,
  metrics, observation), the rate a controller policy is trained at;
- hierarchy: ``Hierarchy.step`` of N deployed robots (the model-based controller following the
  planner's base, and at phase switches the planner's observation, policy, action decoding and
  transition LP for the robots that switch);
- the planner share of the hierarchy step (its replans) is reported apart.

``--replan-window`` (``DeploymentConfig.replan_window_steps``, default the config's) takes one or
more windows, ``--implementation`` the model-based controller's step as its Warp kernel (default)
or its torch reference (``ModelBasedConfig.implementation``); each combination is a row of its own,
against its own bare environment.

Goal (issue 15): the hierarchy steps at >= 50 % of the bare environment's rate. Robots whose
episode ended keep standing in the hierarchy (it steps all N), so the rate stays comparable.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import int_at_least


def run(num_envs: int, steps: int, terrain: str, replan_window: int | None = None, implementation: str = "warp",
        seed: int = 7) -> dict:
    import dataclasses

    from deepgait_warp.controller.config import ControllerEnvConfig
    from deepgait_warp.controller.env import ControllerEnv
    from deepgait_warp.deployment.config import DeploymentConfig
    from deepgait_warp.deployment.hierarchy import Hierarchy
    from deepgait_warp.controller.planned_base import PlannedBaseController
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.learning.shipped import shipped_policy_path
    from deepgait_warp.planner.policy import load_planner_policy

    policy = load_planner_policy(shipped_policy_path("planner", terrain))
    cfg = env_config_for(policy.meta, terrain, num_envs, seed)
    penv = PlannerEnv(cfg)
    deploy = DeploymentConfig() if replan_window is None else DeploymentConfig(replan_window_steps=replan_window)
    controller = PlannedBaseController()
    controller.cfg = dataclasses.replace(controller.cfg, implementation=implementation)
    hierarchy = Hierarchy(policy, controller, cfg, penv.view, penv.transition, penv.phase.clone(),
                          penv.goal.clone(), cfg.episode.max_phases, cfg=deploy, seed=seed)
    bare = ControllerEnv(ControllerEnvConfig(num_envs=num_envs, terrain=terrain), seed=seed)
    zero = torch.zeros(num_envs, 12)
    for _ in range(10):  # warm-up
        bare.step(zero)
        hierarchy.step()
    replan = hierarchy._replan
    replan_s = [0.0]

    def timed_replan(rows):
        t0 = time.perf_counter()
        replan(rows)
        replan_s[0] += time.perf_counter() - t0

    hierarchy._replan = timed_replan
    calls0 = hierarchy.replan_calls
    bare_t, hier_t = [], []
    with torch.no_grad():
        for _ in range(steps):
            t0 = time.perf_counter()
            bare.step(zero)
            t1 = time.perf_counter()
            hierarchy.step()
            t2 = time.perf_counter()
            bare_t.append(t1 - t0)
            hier_t.append(t2 - t1)
    b, h = statistics.median(bare_t), statistics.median(hier_t)
    return {"num_envs": num_envs, "terrain": terrain, "steps": steps,
            "replan_window_steps": deploy.replan_window_steps, "controller_implementation": implementation,
            "bare_env_step_ms": b * 1e3, "hierarchy_step_ms": h * 1e3,
            "bare_env_step_mean_ms": 1e3 * sum(bare_t) / steps, "hierarchy_step_mean_ms": 1e3 * sum(hier_t) / steps,
            "rate_ratio_median": b / h, "rate_ratio_mean": sum(bare_t) / sum(hier_t),
            "planner_share_of_hierarchy": replan_s[0] / sum(hier_t),
            "replan_calls_per_step": (hierarchy.replan_calls - calls0) / steps,
            "robots_still_walking": int(hierarchy.active.sum()), "goal_rate_ratio": 0.5}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int_at_least(1), nargs="+", default=[64])
    ap.add_argument("--steps", type=int_at_least(1), default=600)
    ap.add_argument("--terrain", default="flat_world")
    ap.add_argument("--replan-window", type=int_at_least(1), nargs="+", default=[None],
                    help="DeploymentConfig.replan_window_steps, one row each (default: the config's)")
    ap.add_argument("--implementation", nargs="+", choices=("warp", "torch"), default=["warp"],
                    help="the model-based controller's step: its Warp kernel or its torch reference, one row each")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    with quiet_stdout(args.json):
        rows = [run(n, args.steps, args.terrain, w, impl)
                for impl in args.implementation for w in args.replan_window for n in args.num_envs]
    if args.json:
        print(json.dumps({"machine": platform.processor() or platform.machine(), "rows": rows}, indent=2))
        return
    print(f"{'N':>5} {'step':>6} {'window':>6} {'bare ms':>8} {'hierarchy ms':>13} {'rate ratio':>11} {'(means)':>8} {'planner share':>14} "
          f"{'replans/step':>13}")
    for r in rows:
        print(f"{r['num_envs']:>5} {r['controller_implementation']:>6} {r['replan_window_steps']:>6} "
              f"{r['bare_env_step_ms']:>8.2f} {r['hierarchy_step_ms']:>13.2f} "
              f"{r['rate_ratio_median']:>11.2f} {r['rate_ratio_mean']:>8.2f} "
              f"{100 * r['planner_share_of_hierarchy']:>13.1f}% {r['replan_calls_per_step']:>13.2f}")


if __name__ == "__main__":
    main()
