"""The gait-planner environment (paper Sec. III.A): an rsl-rl ``VecEnv`` batched over N.

State: the current support phase of every environment (``PhaseBatch``), its goal and the
terrain. One step = one proposed phase transition for all environments:

1. decode the action into a proposal Φ*_{t+1} (``planner/actions.py``);
2. check Φ_t -> Φ*_{t+1} for all N in one call (``planner/transition.py``);
3. feasible: the proposal becomes the state; infeasible or solver failure: the episode ends
   with a penalty (solver failures are counted apart);
4. reward (``planner/rewards.py``); success within ``success_radius_m`` of the goal ends the
   episode; ``max_phases`` phases end it as a time-out (``extras["time_outs"]``);
5. finished environments (only those) are reset in one batched draw (``planner/episodes.py``).

No simulator is imported here: the planner is trained without physics.
"""

from __future__ import annotations

import dataclasses
import time

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from deepgait_warp.planner.actions import action_dim, decode_actions
from deepgait_warp.planner.config import PlannerEnvConfig
from deepgait_warp.planner.episodes import EpisodeSampler
from deepgait_warp.planner.observations import observe_phases
from deepgait_warp.planner.rewards import compute_rewards, foothold_terms
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.planner.transition import TransitionCheck
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, SOLVER_FAILED


class PlannerEnv(VecEnv):
    def __init__(self, cfg: PlannerEnvConfig, view=None, transition=None, section=None, seed: int | None = None,
                 sampler_factory=None):
        """``section`` (a ``planner.sections.Section``): draw every episode across it (evaluation).
        ``seed``: replaces ``cfg.seed`` (the env registry builds every env as ``Env(cfg, seed=...)``).
        ``sampler_factory``: builds the episode sampler instead, called as ``EpisodeSampler`` is
        (view, episode config, action config, seed, device, stand_check=...); whole courses use it."""
        if seed is not None and seed != cfg.seed:
            cfg = dataclasses.replace(cfg, seed=int(seed))
        self.cfg = cfg
        self.num_envs = cfg.num_envs
        self.device = torch.device(cfg.device)
        if view is None:
            from deepgait_warp.planner.config import load_env_terrain
            from deepgait_warp.planner.terrain_view import TerrainView

            view = TerrainView(load_env_terrain(cfg), device=cfg.device)
        self.view = view
        real_check = TransitionCheck(cfg.feasibility, cfg.friction, cfg.lp)
        self.transition = transition if transition is not None else real_check
        # Starts must be able to stand still under the real check, also when a test injects
        # its own transition rule.
        if sampler_factory is not None:
            self.sampler = sampler_factory(view, cfg.episode, cfg.action, cfg.seed, cfg.device, stand_check=real_check)
        elif section is None:
            self.sampler = EpisodeSampler(view, cfg.episode, cfg.action, cfg.seed, cfg.device, stand_check=real_check)
        else:
            from deepgait_warp.planner.sections import SectionSampler

            self.sampler = SectionSampler(view, cfg.episode, cfg.action, cfg.seed, section, cfg.device,
                                          stand_check=real_check)
        self.num_actions = action_dim(cfg.action)
        self.max_episode_length = cfg.episode.max_phases
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self.phase, self.goal = self.sampler.sample(self.num_envs)
        self.last_info: dict[str, torch.Tensor] = {}
        self.step_seconds = 0.0
        self.steps = 0
        self._obs = self._observe()

    # -- VecEnv ---------------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor):
        t0 = time.perf_counter()
        cfg = self.cfg
        actions = actions.to(self.device, torch.float32)
        prev = self.phase
        proposal, info = decode_actions(actions, prev, self.view.height_at, cfg.action)
        status = self.transition(prev, proposal)
        accepted = status == FEASIBLE

        stance = prev.contacts.float()
        ref_ground = (prev.feet[:, :, 2] * stance).sum(1) / stance.sum(1).clamp_min(1.0)
        edge, gap = foothold_terms(proposal.feet, info["landing"], self.view.height_at, ref_ground,
                                   cfg.reward, cfg.episode.gap_depth_m)
        dist = (self.goal[:, :2] - proposal.position[:, :2]).norm(dim=1)
        reached = accepted & (dist <= cfg.episode.success_radius_m)
        rewards, terms = compute_rewards(prev, proposal, self.goal, status, reached, edge, gap, cfg.reward)

        self.phase.assign(accepted, proposal)
        self.episode_length_buf += 1
        terminated = ~accepted | reached
        time_outs = (self.episode_length_buf >= self.max_episode_length) & ~terminated
        dones = terminated | time_outs

        ended = dones
        lengths = self.episode_length_buf[ended].float()
        extras = {
            "time_outs": time_outs,
            "log": {f"/reward/{k}": v.mean() for k, v in terms.items()}
            | {
                "/planner/feasible_rate": accepted.float().mean(),
                "/planner/solver_failed_rate": (status == SOLVER_FAILED).float().mean(),
                "/planner/landing_feet": info["landing"].float().sum(1).mean(),
            },
            "episode": {
                "success": reached[ended].float(),
                "infeasible": (status == INFEASIBLE)[ended].float(),
                "solver_failed": (status == SOLVER_FAILED)[ended].float(),
                "time_out": time_outs[ended].float(),
                "phases": lengths,
            },
        }
        self.last_info = {"status": status, "reached": reached, "time_outs": time_outs, "proposal": proposal,
                          "config_index": info["config_index"], "landing": info["landing"],
                          "episode_length": self.episode_length_buf.clone()}
        self.reset_envs(dones.nonzero(as_tuple=False).flatten())
        self._obs = self._observe()
        self.step_seconds += time.perf_counter() - t0
        self.steps += 1
        return self._obs, rewards, dones.long(), extras

    # -- helpers --------------------------------------------------------------------------
    def reset_envs(self, idx: torch.Tensor) -> None:
        """Redraw start, goal and initial phase of environments ``idx`` (batched)."""
        if idx.numel() == 0:
            return
        phase, goal = self.sampler.sample(int(idx.numel()))
        self.phase.set_rows(idx, phase)
        self.goal[idx] = goal
        self.episode_length_buf[idx] = 0

    def continue_from(self, idx: torch.Tensor, phase: PhaseBatch | None, goal: torch.Tensor) -> None:
        """Environments ``idx`` go on from ``phase`` (len(idx) rows; None: their current one) towards
        new goals (len(idx),3) with a fresh phase budget: an episode that continues instead of
        resetting (whole courses, ``planner/course.py``)."""
        if phase is not None:
            self.phase.set_rows(idx, phase)
        self.goal[idx] = goal.to(self.goal)
        self.episode_length_buf[idx] = 0
        self._obs = self._observe()

    def reset(self) -> TensorDict:
        self.reset_envs(torch.arange(self.num_envs, device=self.device))
        self._obs = self._observe()
        return self._obs

    def _observe(self) -> TensorDict:
        return self.observe(self.phase, self.goal, self.episode_length_buf)

    def observe(self, phase: PhaseBatch, goal: torch.Tensor, phase_index: torch.Tensor) -> TensorDict:
        """The observation of any M phases (M,) towards ``goal`` (M,3) at ``phase_index`` (M,) on this
        env's terrain: the env's own, and a model-based planner's look ahead (``planner/search.py``)."""
        return observe_phases(self.view, self.cfg, self.max_episode_length, phase, goal, phase_index)


def make_env(terrain: str = "flat_world", num_envs: int = 256, seed: int = 0, **overrides) -> PlannerEnv:
    """The planner env on a named terrain scenario with the default config (plus overrides)."""
    from deepgait_warp.planner.config import default_config

    return PlannerEnv(default_config(terrain, num_envs=num_envs, seed=seed, **overrides))
