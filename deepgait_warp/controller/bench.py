"""Environment overhead against bare physics, measured in the same run.

``run_bench`` times, on one environment of N robots driven by random actions (many falls,
so many resets: a worst case for the env), the bare physics of a policy step
(``backend.step_control``: 4 PD steps) and a full ``env.step``, interleaved step by step
so that load from other processes hits both alike; overhead = median(env step) /
median(physics) - 1 (also given from the means). The parts (sensing kernel; step kernel: plan
query, rewards, terminations and metrics; observation kernel; a reset of the expected number of
robots) are timed alone.
The goal is an overhead of at most 30 % of the bare physics time.
"""

from __future__ import annotations

import statistics
import time

import torch

from deepgait_warp.controller.config import ControllerEnvConfig


def _time(fn, repeats: int) -> float:
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def run_bench(cfg: ControllerEnvConfig, steps: int = 100, seed: int = 0) -> dict:
    from deepgait_warp.controller.env import ControllerEnv

    env = ControllerEnv(cfg, seed=seed)
    n = env.num_envs
    gen = torch.Generator(device=env.device).manual_seed(seed)
    actions = 0.3 * torch.randn(n, 12, device=env.device, generator=gen)
    q = env.default_joint_pos + cfg.action_scale * actions
    for _ in range(10):  # warm-up
        env.step(actions)
    # Interleaved, so that load from other processes hits both alike; medians of each.
    phys_t, step_t, resets = [], [], 0
    for _ in range(steps):
        t0 = time.perf_counter()
        env.physics.step_control(q)
        t1 = time.perf_counter()
        _, _, done, _ = env.step(actions)
        t2 = time.perf_counter()
        phys_t.append(t1 - t0)
        step_t.append(t2 - t1)
        resets += int(done.sum())
    physics, step = statistics.median(phys_t), statistics.median(step_t)
    mean_overhead = (sum(step_t) - sum(phys_t)) / sum(phys_t)
    state = env.physics.read_state()
    sense = _time(env.physics.read_state, steps)
    # The kernel updates these in place: copies, so that the env's own buffers stay as they were.
    counts, sums, track, totals = (env.contact_count.clone(), env.ep_sums.clone(), env.ep_track.clone(),
                                   env._metric_vec.clone())
    rew = _time(lambda: env.kernels.step(state, env.plan, env.prev_feet, env.episode_length_buf, env.time_s,
                                         counts, sums, track, totals, env.touchdowns.counting.clone()), steps)
    obs = _time(lambda: env.kernels.observation(state, env.targets, env.target_contacts, env.eta,
                                                env.prev_targets), steps)
    # Resets: the expected number per step at the maximum episode length (at least one robot).
    k = max(1, round(n / env.max_episode_length))
    ids = torch.arange(k, device=env.device)
    reset = _time(lambda: env.reset_idx(ids), max(10, steps // 5))
    overhead = step - physics
    return {
        "num_envs": n, "terrain": cfg.terrain, "device": str(env.device), "steps": steps,
        "physics_step_ms": physics * 1e3, "env_step_ms": step * 1e3,
        "overhead_share": overhead / physics,
        "overhead_share_of_means": mean_overhead,
        "resets_per_step": resets / steps,
        "parts_ms": {"sensing": sense * 1e3, "step_kernel": rew * 1e3, "observations": obs * 1e3,
                     f"reset_{k}_robots": reset * 1e3},
        "env_steps_per_s": n / step, "physics_only_steps_per_s": n / physics,
        "goal_overhead_share": 0.30,
    }
