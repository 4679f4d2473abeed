"""Same seed, same first rollout; another seed, another one (planner and controller envs)."""

from __future__ import annotations

import torch

from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.env import ControllerEnv
from deepgait_warp.planner.config import default_config
from deepgait_warp.planner.env import PlannerEnv


def _planner_rollout(seed: int, steps: int = 4) -> list[torch.Tensor]:
    env = PlannerEnv(default_config("temple_ascent", num_envs=8, seed=seed, feasibility="lp"))
    actions = torch.Generator().manual_seed(123)
    out = [env.get_observations()["state"].clone(), env.get_observations()["heightmap"].clone()]
    for _ in range(steps):
        a = 0.3 * torch.randn(8, env.num_actions, generator=actions)
        obs, reward, done, _ = env.step(a)
        out += [obs["state"].clone(), reward.clone(), done.clone()]
    return out


def _controller_rollout(seed: int, steps: int = 5) -> list[torch.Tensor]:
    env = ControllerEnv(ControllerEnvConfig(num_envs=4), seed=seed)
    actions = torch.Generator().manual_seed(123)
    out = [env.get_observations()["actor"].clone()]
    for _ in range(steps):
        obs, reward, done, _ = env.step(0.3 * torch.randn(4, 12, generator=actions))
        out += [obs["actor"].clone(), reward.clone(), done.clone()]
    return out


def _same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_planner_first_rollout_is_deterministic_under_a_seed():
    first = _planner_rollout(seed=3)
    assert _same(first, _planner_rollout(seed=3))
    assert not _same(first, _planner_rollout(seed=4))


def test_controller_first_rollout_is_deterministic_under_a_seed():
    first = _controller_rollout(seed=3)
    assert _same(first, _controller_rollout(seed=3))
    assert not _same(first, _controller_rollout(seed=4))
