"""A tiny batched VecEnv for testing the learning glue without physics or LPs.

A point on a line must move to a target: obs = (position - target); action = velocity.
Episodes end on reaching the target (success) or after 20 steps (time-out). With
``image=True`` it adds a 2-D observation group so the CNN path is exercised too.
"""

from __future__ import annotations

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict


class ToyReachEnv(VecEnv):
    def __init__(self, num_envs: int = 64, seed: int = 0, image: bool = False):
        self.num_envs = num_envs
        self.num_actions = 1
        self.max_episode_length = 20
        self.device = "cpu"
        self.cfg = {"toy": True}
        self.image = image
        self.gen = torch.Generator().manual_seed(seed)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.pos = torch.zeros(num_envs)
        self.target = torch.zeros(num_envs)
        self._reset(torch.ones(num_envs, dtype=torch.bool))

    def _reset(self, mask: torch.Tensor) -> None:
        n = int(mask.sum())
        self.pos[mask] = torch.rand(n, generator=self.gen) * 4 - 2
        self.target[mask] = torch.rand(n, generator=self.gen) * 4 - 2
        self.episode_length_buf[mask] = 0

    def get_observations(self) -> TensorDict:
        err = (self.pos - self.target).unsqueeze(-1)
        groups = {"state": err}
        if self.image:
            groups["image"] = err.view(-1, 1, 1, 1).expand(-1, 1, 4, 4).contiguous()
        return TensorDict(groups, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        before = (self.pos - self.target).abs()
        self.pos = self.pos + 0.3 * actions[:, 0].clamp(-1, 1)
        after = (self.pos - self.target).abs()
        self.episode_length_buf += 1
        success = after < 0.1
        time_out = (self.episode_length_buf >= self.max_episode_length) & ~success
        reward = (before - after) + 1.0 * success.float()
        done = success | time_out
        extras = {
            "time_outs": time_out,
            "log": {"/distance": after.mean()},
            "episode": {"success": success[done].float()},
        }
        self._reset(done)
        return self.get_observations(), reward, done, extras
