"""The gait-controller (GC) environment: an rsl-rl ``VecEnv`` over N simulated robots.

Per policy step (100 Hz): actions a (N, 12) -> joint targets
``q* = q_base + action_scale * clip(a, +-clip_actions)``, q_base the default stance (the paper's
policy) or, with ``action_base = "model_based"`` / ``"planned_base"``, a model-based controller's
targets for this step (a residual policy, ``action_base.py``; planned_base follows the base poses
of the plan file's planner rollouts), held for 4 PD steps of 2.5 ms
(400 Hz) by the physics; then the state is read once, and rewards (Eq. 4), terminations
and the observation (Eq. 3) are computed over all robots in two Warp kernels
(``step_kernels.py``), the honest foothold metric and the touchdown reward r_td in a third
(``touchdowns.py``; for the first two the torch functions of ``rewards.py``, ``terminations.py`` and
``observations.py`` are their reference, checked against them in the tests). Finished robots are
reset (pose, joints, a fresh phase plan) without touching the others.

The physics is anything implementing ``physics.ControllerPhysics`` (a typed protocol);
``make_physics`` builds the default one on the project's simulation core (``physics.SimPhysics``)
and tests pass small hand-made ones. Where the physics has ``height_at``, ``sample_poses`` or
``stance_feet_b`` (``SimPhysics`` does), the env uses them for the terrain, spawns and stance.

Observation groups: "actor" and "critic" (the same 67 values, ``observations.OBS_LAYOUT``).
extras: "time_outs" (N,) bool; "log": per-step means of each reward term and tracking
metric; "episode": per finished episode, its mean per-step reward terms, length_s, fell,
footholds_within_5cm (the honest foothold metric of ``touchdowns.py``: planned touchdowns
matched to real ones, misses counted as failures) and contact_agreement.
"""

from __future__ import annotations

import math
import weakref
from typing import Callable

import torch
from tensordict import TensorDict

from deepgait_warp.controller.action_base import make_base_controller
from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.physics import ControllerPhysics
from deepgait_warp.controller.phase_plan import HeightFn, PhasePlan, generate_cyclic_plans, select_plans
from deepgait_warp.controller.plan_library import load_plan_library
from deepgait_warp.controller.rewards import STEP_TERMS, TERMS, term_weights
from deepgait_warp.controller.step_kernels import LOG_AGREEMENT, LOG_TERMINATED, StepKernels
from deepgait_warp.controller.touchdowns import TouchdownTracker
from deepgait_warp.errors import UserInputError
from deepgait_warp.robot.kinematics import inverse_kinematics
from deepgait_warp.frames import quat_to_matrix, rotate_xy_by_yaw, rpy_to_quat, world_to_base

try:  # rsl-rl's abstract base; the env works without it too
    from rsl_rl.env import VecEnv
except ImportError:  # pragma: no cover
    VecEnv = object

# Sums of the step kernel. "contact_rises" counts every rise of a contact flag, planned or not
# (the honest, plan-matched figures come from ``touchdowns.TouchdownTracker``).
METRICS = ("contact_rises", "rises_on_target", "rise_error_sum", "agree_sum", "agree_count",
           "swing_open_sum", "swing_count", "falls", "episodes", "sim_time_s", "stance_err_sum",
           "stance_err_count")


def make_physics(cfg: ControllerEnvConfig, seed: int = 0):
    """The physics for ``cfg``: ``SimPhysics`` on the project's simulation core, on the terrain's
    layout ``cfg.terrain_seed``."""
    from deepgait_warp.controller.physics import SimPhysics
    from deepgait_warp.terrain import load_terrain

    mass, shank = cfg.reset.base_mass_kg or None, cfg.reset.shank_length_m or None
    terrain = load_terrain(cfg.terrain, seed=cfg.terrain_seed)
    return SimPhysics(terrain, cfg.num_envs, cfg.sim, seed=seed, base_mass_kg=mass, shank_length_m=shank,
                      spawn_region=cfg.spawn_region or None)


class ControllerEnv(VecEnv):
    num_actions = 12

    def __init__(self, cfg: ControllerEnvConfig, physics: ControllerPhysics | None = None, seed: int = 0,
                 height_fn: HeightFn | None = None,
                 pose_sampler: Callable[[torch.Generator, int], tuple[torch.Tensor, torch.Tensor]] | None = None):
        """``height_fn``: ground height at xy (None: flat at z = 0). ``pose_sampler(gen, M)``:
        (xy (M,2), yaw (M,)) standing spots (None: the origin)."""
        self.cfg = cfg
        # Plans from planner rollouts (plan_library.py), read first so that a bad file fails fast.
        self.plan_library = (load_plan_library(cfg.plan.library_path, cfg.terrain, cfg.terrain_seed)
                             if cfg.plan.library_path else None)
        self.physics = physics if physics is not None else make_physics(cfg, seed)
        if not isinstance(self.physics, ControllerPhysics):
            raise TypeError(f"physics: {type(self.physics).__name__} does not implement ControllerPhysics")
        self.num_envs = n = int(self.physics.num_envs)
        self.device = torch.device(self.physics.device)
        self.max_episode_length = cfg.max_episode_length
        self.dt = cfg.policy_dt_s
        # Terrain helpers default to the physics' own (the sim core's terrain), if any.
        self.height_fn = height_fn if height_fn is not None else getattr(self.physics, "height_at", None)
        self.pose_sampler = pose_sampler if pose_sampler is not None else getattr(self.physics, "sample_poses", None)
        self.foot_height_m = float(self.physics.foot_point_height_m)
        self.gen = torch.Generator(device=self.device).manual_seed(int(seed))
        dev = self.device
        if self.plan_library is not None:
            self.plan_library = self.plan_library.to(dev)
        self.default_joint_pos = self.physics.default_joint_pos.to(dev).float()
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.time_s = torch.zeros(n, device=dev)
        self.prev_targets = self.default_joint_pos.expand(n, 12).clone()
        self.contact_count = torch.zeros(n, 4, dtype=torch.int32, device=dev)
        self.ep_sums = torch.zeros(n, len(TERMS), device=dev)   # per-episode sums of each reward term
        self.kernels = StepKernels(cfg, n, dev, self.default_joint_pos)
        # Per episode: touchdowns, touchdowns on target, summed contact agreement.
        self.ep_track = torch.zeros(n, 3, device=dev)
        self._metric_vec = torch.zeros(len(METRICS), dtype=torch.float64, device=dev)
        # Default-stance feet (4, 3) in the base frame: from the physics if it knows them,
        # else read off its initial state (robot 0 must then start in the default stance).
        stance = getattr(self.physics, "stance_feet_b", None)
        if stance is not None:
            self._stance_feet_b = stance().to(dev).float()
        else:
            s0 = self.physics.read_state()
            rel = s0.feet_w - s0.base_pos_w.unsqueeze(1)
            self._stance_feet_b = world_to_base(s0.base_rot_w, rel)[0].clone()
        self.touchdowns = TouchdownTracker(
            n, dev, dt_s=self.dt, episode_length_s=cfg.episode_length_s,
            window_s=cfg.metrics.touchdown_window_s, radius_m=cfg.metrics.foothold_radius_m,
            skip_s=cfg.reset.metrics_skip_s, stance_height_m=float(-self._stance_feet_b[:, 2].mean()),
            min_flight_s=cfg.metrics.min_flight_s, min_lift_m=cfg.metrics.min_lift_m)
        self.plan: PhasePlan | None = None
        self._check_action_base()
        # Plans from a file with base poses: each robot's planned base per phase ((N,P,3), (N,P,3),
        # (N,P) plan times), given at every reset to the controllers that follow it (planned_base.py).
        self.plan_bases: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None
        self._plan_base_listeners = weakref.WeakSet()
        # The controller a residual policy acts on (None: the default stance), bound before the
        # first reset so that it sees every plan's base poses.
        base_controller = make_base_controller(cfg.action_base)
        self.model_based = None if base_controller is None else base_controller.for_env(self)
        self.reset_idx(torch.arange(n, device=dev))
        self.state = self.physics.read_state()
        self.prev_feet = self.state.feet_w.clone()
        self._refresh_targets()
        self._w_td = term_weights(cfg.reward, ("r_td",))[0]
        self._td_col = TERMS.index("r_td")
        self.obs = self._observe()

    # -- rsl-rl VecEnv -----------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return TensorDict({"actor": self.obs, "critic": self.obs}, batch_size=[self.num_envs], device=self.device)

    def step(self, actions: torch.Tensor):
        cfg = self.cfg
        a = actions.to(self.device).float().clamp(-cfg.clip_actions, cfg.clip_actions)
        base = self.default_joint_pos if self.model_based is None else self.model_based.joint_targets()
        q_target = base + cfg.action_scale * a
        self.physics.step_control(q_target)
        self.prev_targets = q_target
        self.episode_length_buf += 1
        self.time_s += self.dt
        state = self.physics.read_state()
        # Plan query, rewards, terminations, contact counters and metrics of all robots in one kernel.
        _, reward, flag_cols, _, step_means, query = self.kernels.step(
            state, self.plan, self.prev_feet, self.episode_length_buf, self.time_s,
            self.contact_count, self.ep_sums, self.ep_track, self._metric_vec, self.touchdowns.counting)
        self.touchdowns.update(state, self.plan, self.time_s, flag_cols)
        r_td = self._w_td * self.touchdowns.step_reward
        reward = reward + cfg.reward.scale * r_td
        self.ep_sums[:, self._td_col] += r_td
        flags = self._flags(flag_cols)
        log = self._log(step_means, r_td)

        done = flags["done"]
        extras = {"time_outs": flags["time_out"], "tipped_over": flags["attitude"], "body_contact": flags["contact"],
                  "log": log}
        done_ids = done.nonzero().squeeze(1)
        if done_ids.numel():
            extras["episode"] = self._episode_summary(done_ids, flags)
            self.reset_idx(done_ids)
            state = self.physics.read_state()
            self.state = state
            self._refresh_targets()
        else:
            self.state = state
            # The kernel's buffers (valid until the next step; the observation kernel reads them).
            self.targets, self.target_contacts, self.eta = query
        self.prev_feet = state.feet_w.clone()
        self.obs = self._observe()
        return self.get_observations(), reward, done, extras

    # -- resets ------------------------------------------------------------------------------
    def reset_idx(self, env_ids: torch.Tensor) -> None:
        """Reset robots ``env_ids`` (pose, joints, plan, buffers); the others are untouched.

        Plans come from the cyclic generator or, for a ``cfg.plan.library_share`` of the robots,
        from planner rollouts in ``cfg.plan.library_path`` (those spawn at their episode's start)."""
        m = int(env_ids.numel())
        if m == 0:
            return
        rc, dev, g = self.cfg.reset, self.device, self.gen

        def uni(r: float, *shape: int) -> torch.Tensor:
            return (2.0 * torch.rand(*shape, device=dev, generator=g) - 1.0) * r

        if self.pose_sampler is not None:
            xy, yaw = self.pose_sampler(g, m)
            xy, yaw = xy.to(dev).float(), yaw.to(dev).float()
        else:
            xy = torch.zeros(m, 2, device=dev)
            yaw = uni(rc.yaw_range_rad, m)
        # Library robots spawn where their planner episode started.
        lib_rows, lib_plan, lib_bases, xy, yaw = self._library_plans(m, xy, yaw)
        roll, pitch = uni(rc.roll_pitch_range_rad, m), uni(rc.roll_pitch_range_rad, m)
        quat = rpy_to_quat(torch.stack([roll, pitch, yaw], dim=-1))
        noise = uni(rc.joint_noise_rad, m, 12)
        # Stance feet in the base frame: the default stance, or for library robots their plan's
        # first footholds (the planner's stance, ~10 cm narrower and shorter; on stairs, on two
        # levels) below the planned base (or the default stance height over their mean height),
        # reached by inverse kinematics, so that they start on their first targets.
        fb = self._stance_feet_b.expand(m, 4, 3).clone()
        joints = self.default_joint_pos.expand(m, 12).clone()
        if lib_rows is not None and bool(lib_rows.any()):
            first = lib_plan.footholds[:, 0]                                   # foot points, world
            d = first[..., :2] - xy[lib_rows].unsqueeze(1)
            fb[lib_rows, :, :2] = rotate_xy_by_yaw(d, -yaw[lib_rows])
            if lib_bases is not None:
                base_z = lib_bases[0][:, 0, 2]
            else:
                base_z = first[..., 2].mean(1) - self._stance_feet_b[:, 2].mean()
            fb[lib_rows, :, 2] = first[..., 2] - base_z.unsqueeze(1)
            joints[lib_rows] = inverse_kinematics(fb[lib_rows], self.cfg.reset.shank_length_m or None)[0].float()
        joints = joints + noise
        # Initial footholds: those stance feet under the spawned (yawed) base, on the ground.
        feet_xy = xy.unsqueeze(1) + rotate_xy_by_yaw(fb[..., :2], yaw)
        ground = self._ground(feet_xy)                                          # (M, 4)
        feet = torch.cat([feet_xy, (ground + self.foot_height_m).unsqueeze(-1)], -1)
        # Spawn height: every stance foot of the tilted base above the ground under it by
        # spawn_clearance_m, plus a margin for the joint noise (0.3 m lever).
        feet_z = torch.einsum("mj,mkj->mk", quat_to_matrix(quat)[:, 2, :], fb)
        z = ((ground - feet_z).max(1).values + self.foot_height_m + rc.spawn_clearance_m
             + 0.3 * math.sin(rc.joint_noise_rad))
        self.physics.reset(env_ids, torch.cat([xy, z.unsqueeze(1)], 1), quat, joints)
        if lib_rows is None:
            plan = generate_cyclic_plans(self.cfg.plan, feet, xy, yaw, self.cfg.episode_length_s, g, self.height_fn,
                                         self.foot_height_m)
        else:
            cyc = ~lib_rows
            plan = select_plans(lib_rows, lib_plan, generate_cyclic_plans(
                self.cfg.plan, feet[cyc], xy[cyc], yaw[cyc], self.cfg.episode_length_s, g, self.height_fn,
                self.foot_height_m))
        if self.plan is None:
            self.plan = plan
        else:
            self.plan.assign(env_ids, plan)
        if lib_bases is not None:
            self._store_plan_bases(env_ids[lib_rows], lib_bases)

        self.episode_length_buf[env_ids] = 0
        self.time_s[env_ids] = 0.0
        self.prev_targets[env_ids] = joints
        self.contact_count[env_ids] = 0
        self.ep_sums[env_ids] = 0.0
        self.ep_track[env_ids] = 0.0
        self.touchdowns.reset(env_ids)

    def restart(self, seed: int) -> None:
        """All robots start afresh from a generator seeded with ``seed`` (poses, joints, plans):
        the same seed gives the same starts whatever happened before (evaluation rounds)."""
        self.gen.manual_seed(int(seed))
        self.reset_idx(torch.arange(self.num_envs, device=self.device))
        self.state = self.physics.read_state()
        self.prev_feet = self.state.feet_w.clone()
        self._refresh_targets()
        self.obs = self._observe()

    def _library_plans(self, m: int, xy: torch.Tensor, yaw: torch.Tensor):
        """Which of ``m`` resets draw a library plan ((M,) bool, from ``self.gen``), their plans, their
        planned bases (``PlanLibrary.base_poses``; None for a file without them), and the spawn xy/yaw
        with those rows replaced by their episodes' start poses. Without a library or at share 0 it
        draws nothing (rows, plan and bases None), so such runs repeat cyclic-only ones."""
        share = self.cfg.plan.library_share
        if self.plan_library is None or share <= 0.0:
            return None, None, None, xy, yaw
        rows = torch.rand(m, device=self.device, generator=self.gen) < share
        hold_s = self.cfg.episode_length_s + self.cfg.plan.margin_s
        plan, lib_xy, lib_yaw, episodes = self.plan_library.sample(int(rows.sum()), self.gen, self.foot_height_m,
                                                                   hold_s, self.cfg.plan.library_settle_s)
        bases = self.plan_library.base_poses(episodes, plan) if self.plan_library.has_base_poses else None
        xy, yaw = xy.clone(), yaw.clone()
        xy[rows], yaw[rows] = lib_xy, lib_yaw
        return rows, plan, bases, xy, yaw

    def _store_plan_bases(self, rows: torch.Tensor, bases) -> None:
        p = self.plan.num_phases
        if bases[2].shape[1] < p:   # the plan was padded to the cyclic plans' length: no base there
            extra = p - bases[2].shape[1]
            base_w, euler, ref = bases
            bases = (torch.cat([base_w, base_w[:, -1:].expand(-1, extra, 3)], 1),
                     torch.cat([euler, euler[:, -1:].expand(-1, extra, 3)], 1),
                     torch.cat([ref, torch.full_like(ref[:, :1], float("inf")).expand(-1, extra)], 1))
        if self.plan_bases is None or self.plan_bases[2].shape[1] != p:
            n, dev = self.num_envs, self.device
            self.plan_bases = (torch.zeros(n, p, 3, device=dev), torch.zeros(n, p, 3, device=dev),
                               torch.full((n, p), float("inf"), device=dev))
        for dst, src in zip(self.plan_bases, bases):
            dst[rows] = src
        for listener in list(self._plan_base_listeners):
            listener.set_plan_base(rows, *bases)

    def add_plan_base_listener(self, controller) -> None:
        """``controller.set_plan_base(rows, base_w, euler, ref_time_s)`` is called with every reset's
        planned bases from now on, and at once with the current ones."""
        self._plan_base_listeners.add(controller)
        if self.plan_bases is not None:
            controller.set_plan_base(torch.arange(self.num_envs, device=self.device), *self.plan_bases)

    def _check_action_base(self) -> None:
        cfg = self.cfg
        if cfg.action_base != "planned_base":
            return
        if self.plan_library is None or cfg.plan.library_share < 1.0:
            raise UserInputError("action_base 'planned_base': follows the planner's base poses, which only plan files "
                                 "hold; expected plan.library_share = 1 with a plan file (--plans FILE --plans-share 1)")
        if not self.plan_library.has_base_poses:
            raise UserInputError(f"action_base 'planned_base': plan file {self.plan_library.path!r} has no base poses "
                                 "(written before they were recorded); expected a file from a current "
                                 "'deepgait plans export'")

    def set_plans(self, plan: PhasePlan, env_ids: torch.Tensor | None = None) -> None:
        """Track an external plan (e.g. from ``plan_from_support_phases``) from now on."""
        ids = torch.arange(self.num_envs, device=self.device) if env_ids is None else env_ids
        self.plan.assign(ids, plan)
        self.restart_plan_clock(ids)

    def restart_plan_clock(self, ids: torch.Tensor) -> None:
        """The plans of robots ``ids`` were rewritten in place: their clocks restart at zero."""
        self.time_s[ids] = 0.0
        self.touchdowns.reset(ids)
        self._refresh_targets()
        self.obs = self._observe()

    def set_support_phases(self, phases, env_ids: torch.Tensor | None = None) -> None:
        """Track a sequence of batched ``SupportPhase`` (contact points on the terrain) from now on."""
        from deepgait_warp.controller.phase_plan import plan_from_support_phases

        self.set_plans(plan_from_support_phases(phases, self.device, self.foot_height_m), env_ids)

    # -- internals ---------------------------------------------------------------------------
    def _ground(self, xy: torch.Tensor) -> torch.Tensor:
        if self.height_fn is None:
            return torch.zeros(xy.shape[:-1], device=self.device)
        return self.height_fn(xy.reshape(-1, 2)).reshape(xy.shape[:-1]).to(self.device, torch.float32)

    def _refresh_targets(self) -> None:
        _, self.targets, self.target_contacts, self.eta = self.plan.query(self.time_s)

    def _observe(self) -> torch.Tensor:
        """Eq. (3) for all robots (one kernel; ``observations.build_observation`` is the reference)."""
        return self.kernels.observation(self.state, self.targets, self.target_contacts, self.eta, self.prev_targets)

    @staticmethod
    def _flags(cols: torch.Tensor) -> dict[str, torch.Tensor]:
        """The kernel's (N, 4) int flags as the bool dict of ``terminations.terminations``."""
        attitude, contact, time_out, terminated = cols.bool().unbind(1)
        return {"attitude": attitude, "contact": contact, "time_out": time_out, "terminated": terminated,
                "done": terminated | time_out}

    @staticmethod
    def _log(step_means: torch.Tensor, r_td: torch.Tensor) -> dict:
        """The per-step log: the step kernel's means (its terms, contact agreement, terminated) and r_td."""
        means = step_means.unbind(0)
        log = {f"/reward/{k}": means[i] for i, k in enumerate(STEP_TERMS)}
        log["/reward/r_td"] = r_td.mean()
        log["/track/contact_agreement"] = means[LOG_AGREEMENT]
        log["/track/terminated"] = means[LOG_TERMINATED]
        return log

    def _episode_summary(self, ids: torch.Tensor, flags: dict) -> dict[str, torch.Tensor]:
        steps = self.episode_length_buf[ids].float().clamp(min=1)
        sums = self.ep_sums[ids] / steps.unsqueeze(1)
        out = {f"{k}_per_step": sums[:, i] for i, k in enumerate(TERMS)}
        out["length_s"] = steps * self.dt
        out["fell"] = flags["terminated"][ids].float()
        out["contact_agreement"] = self.ep_track[ids][:, 2] / steps
        shares = self.touchdowns.episode_shares(ids)
        if shares.numel():
            out["footholds_within_5cm"] = shares
        return out

    def tracking_summary(self) -> dict[str, float]:
        """The evaluation metrics accumulated since construction (or ``reset_metrics``): the
        honest foothold metric and its companions (``TouchdownTracker.summary``), then the step
        kernel's contact-schedule, stance and fall figures."""
        m = dict(zip(METRICS, self._metric_vec.tolist()))
        minutes = m["sim_time_s"] / 60.0
        return {
            **self.touchdowns.summary(),
            "contact_rises": int(m["contact_rises"]),
            "stance_foothold_error_m": (m["stance_err_sum"] / m["stance_err_count"]
                                        if m["stance_err_count"] else float("nan")),
            "contact_schedule_agreement": m["agree_sum"] / m["agree_count"] if m["agree_count"] else float("nan"),
            "swing_agreement": m["swing_open_sum"] / m["swing_count"] if m["swing_count"] else float("nan"),
            "falls_per_minute": m["falls"] / minutes if minutes else float("nan"),
            "falls": int(m["falls"]),
            "sim_time_s": m["sim_time_s"],
        }

    @property
    def metrics(self) -> dict[str, float]:
        """The raw global sums (METRICS names)."""
        return dict(zip(METRICS, self._metric_vec.tolist()))

    def reset_metrics(self) -> None:
        self._metric_vec.zero_()
        self.touchdowns.clear()

    @property
    def counting(self) -> torch.Tensor:
        """(N,) int32: robots whose steps the metrics count (1) or leave out (0); evaluation
        sets a robot's to 0 after its first episode."""
        return self.touchdowns.counting

