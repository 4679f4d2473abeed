"""Evaluate a gait-controller policy: tracking metrics over a number of episodes.

Metrics (accumulated by ``ControllerEnv``; touchdowns in the first ``metrics_skip_s``
of an episode, the drop onto the initial footholds, are not counted):

- footholds_reached_share: touchdowns (a foot's contact flag rising) with the foot inside
  the 5 cm cylinder of its target foothold, over all touchdowns;
- contact_schedule_agreement: share of (step, foot) pairs with c_k == c*_k (standing still
  scores about 0.8 on a crawl plan, whose feet are grounded most of the time);
- swing_agreement: share of (step, foot) pairs with an open target contact where the foot
  is indeed off the ground (standing still scores 0);
- falls_per_minute: terminations (attitude or body contact) per minute of robot time;
- touchdown_error_m: mean xy distance foot-to-target at touchdown;
- stance_foothold_error_m: mean xy distance of grounded feet whose target is closed.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import torch

from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.observations import OBS_DIM
from deepgait_warp.errors import UserInputError

SHIPPED_POLICY = Path(__file__).resolve().parent.parent / "policies" / "controller_flat_world.pt"


def check_policy_layout(policy) -> None:
    meta = getattr(policy, "meta", None) or {}
    spec = meta.get("obs_spec", {}).get("actor")
    if spec is not None and list(spec) != [OBS_DIM]:
        raise UserInputError(f"--policy: {str(policy.source)!r} expects actor observations of shape {spec}; "
                             f"the controller's are [{OBS_DIM}] (is it a planner policy?)")
    if meta.get("kind") not in (None, "controller"):
        raise UserInputError(f"--policy: {str(policy.source)!r} is a {meta.get('kind')!r} policy; expected a controller one")


def evaluate(policy, cfg: ControllerEnvConfig, episodes: int, seed: int = 0, env=None) -> dict:
    """Run ``policy`` (callable on TensorDict obs, or None for zero actions = default stance)
    until ``episodes`` episodes have ended; return the tracking metrics."""
    from deepgait_warp.controller.env import ControllerEnv

    if episodes < 1:
        raise UserInputError(f"--episodes: {episodes} is not allowed; expected an integer >= 1")
    env = env if env is not None else ControllerEnv(cfg, seed=seed)
    env.reset_metrics()
    obs = env.get_observations()
    ended, steps = 0, 0
    t0 = time.monotonic()
    max_steps = env.max_episode_length * (episodes // env.num_envs + 2)
    with torch.inference_mode():
        while ended < episodes and steps < max_steps:
            actions = torch.zeros(env.num_envs, env.num_actions, device=env.device) if policy is None \
                else policy(obs)
            obs, _, dones, _ = env.step(actions)
            ended += int(dones.sum())
            steps += 1
    out = env.tracking_summary()
    out.update({"episodes": ended, "steps": steps, "num_envs": env.num_envs, "terrain": cfg.terrain,
                "wall_s": time.monotonic() - t0})
    return out


def eval_config(terrain: str, num_envs: int, device: str, base: ControllerEnvConfig | None = None
                ) -> ControllerEnvConfig:
    cfg = base or ControllerEnvConfig()
    return dataclasses.replace(cfg, terrain=terrain, num_envs=num_envs, device=device)
