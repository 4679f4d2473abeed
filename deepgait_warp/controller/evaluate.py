"""Evaluate gait controllers on the same plans: the honest foothold metric and its companions.

Protocol: episodes run in rounds of ``num_envs`` robots. Every round starts all robots at once
from a generator seeded by (seed, round), so every controller evaluated with the same seed
meets the same spawn poses and plans; each robot counts its first episode of the round only
(a robot that falls is reset by the environment but left out from then on). A round lasts one
episode length.

Metrics (``ControllerEnv.tracking_summary``; touchdowns in the first ``metrics_skip_s`` of an
episode, the drop onto the initial footholds, are not counted):

- footholds_within_5cm: planned touchdowns matched to a real touchdown within +-window_s and
  within 5 cm horizontally, over all planned touchdowns (misses, and the touchdowns a fall
  cut off, count as failures; ``touchdowns.py``);
- touchdown_error_median_m / _p90_m / _mean_m: horizontal error of the matched touchdowns;
- touchdown_misses, lost_to_falls, unplanned_touchdowns (contact rises no plan asked for);
- swing_clearance_m, base_height_deviation_rms_m, base_tilt_mean_deg,
  joint_torque_rms_nm / _peak_nm;
- contact_schedule_agreement: share of (step, foot) pairs with c_k == c*_k (standing still
  scores about 0.8 on a crawl plan, whose feet are grounded most of the time);
- swing_agreement: share of (step, foot) pairs with an open target contact where the foot
  is indeed off the ground (standing still scores 0);
- falls_per_minute: terminations (attitude or body contact) per minute of robot time;
- stance_foothold_error_m: mean xy distance of grounded feet whose target is closed.

Controllers: a policy (callable on the TensorDict observation), ``None`` for zero actions
(the default stance held), or anything with ``for_env(env)`` returning such a callable (the
model-based controller, ``CONTROLLERS``).
"""

from __future__ import annotations

import dataclasses
import math
import time

import torch

from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.observations import OBS_DIM
from deepgait_warp.errors import UserInputError
from deepgait_warp.learning.shipped import shipped_policy_path

# The controller ships one policy, trained on Flat-World; it is used on every terrain.
SHIPPED_POLICY = shipped_policy_path("controller", "flat_world")
# The controllers `deepgait eval controller --controller` names (besides a policy file).
# planned_base: the model-based controller following the planner's base poses (plan files with base
# poses only; the controller deployed under the planner).
CONTROLLERS = ("policy", "zero", "model_based", "planned_base")


def check_policy_layout(policy, option: str = "--policy") -> None:
    meta = getattr(policy, "meta", None) or {}
    spec = meta.get("obs_spec", {}).get("actor")
    if spec is not None and list(spec) != [OBS_DIM]:
        raise UserInputError(f"{option}: {str(policy.source)!r} expects actor observations of shape {spec}; "
                             f"the controller's are [{OBS_DIM}] (is it a planner policy?)")
    if meta.get("kind") not in (None, "controller"):
        raise UserInputError(f"{option}: {str(policy.source)!r} is a {meta.get('kind')!r} policy; expected a controller one")


def load_controller_policy(path: str | None, option: str = "--policy"):
    """The controller policy in ``path`` (.pt or .onnx), or the shipped one; its layout checked."""
    from deepgait_warp.learning import load_policy
    from deepgait_warp.learning.shipped import resolve_policy

    policy = load_policy(resolve_policy(path, "controller", "flat_world", option))
    check_policy_layout(policy, option)
    return policy


def round_seed(seed: int, round_index: int) -> int:
    """The generator seed of evaluation round ``round_index`` (round 0: ``seed`` itself)."""
    return int(seed) if round_index == 0 else (int(seed) * 1_000_003 + round_index) % (2**63 - 1)


def evaluate(controller, cfg: ControllerEnvConfig, episodes: int, seed: int = 0, env=None) -> dict:
    """Run ``controller`` (module doc) for ``episodes`` counted episodes; return the metrics."""
    from deepgait_warp.controller.env import ControllerEnv

    if episodes < 1:
        raise UserInputError(f"--episodes: {episodes} is not allowed; expected an integer >= 1")
    env = env if env is not None else ControllerEnv(cfg, seed=seed)
    act = controller.for_env(env) if hasattr(controller, "for_env") else controller
    n = env.num_envs
    rounds = math.ceil(episodes / n)
    env.reset_metrics()
    t0 = time.monotonic()
    steps, counted = 0, 0
    with torch.inference_mode():
        for r in range(rounds):
            env.restart(round_seed(seed, r))
            take = min(n, episodes - counted)
            env.counting.zero_()
            env.counting[:take] = 1
            obs = env.get_observations()
            for _ in range(env.max_episode_length):
                actions = (torch.zeros(n, env.num_actions, device=env.device) if act is None else act(obs))
                obs, _, dones, _ = env.step(actions)
                env.counting[dones] = 0
                steps += 1
            counted += take
    out = env.tracking_summary()
    out.update({"episodes": counted, "rounds": rounds, "steps": steps, "num_envs": n, "terrain": cfg.terrain,
                "wall_s": time.monotonic() - t0})
    return out


def eval_config(terrain: str, num_envs: int, device: str, base: ControllerEnvConfig | None = None
                ) -> ControllerEnvConfig:
    cfg = base or ControllerEnvConfig()
    return dataclasses.replace(cfg, terrain=terrain, num_envs=num_envs, device=device)
