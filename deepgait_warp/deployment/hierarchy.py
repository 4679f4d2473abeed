"""The hierarchy in physics: the gait planner proposes support phases from each robot's measured
state, the transition LP checks them, the gait controller tracks them over the joint PD.

Timing, for every robot on its own clock (all robots batched; the planner and the LP run only for
robots that have switched phase, batched over ``replan_window_steps`` control steps: a robot is
measured in the step it enters a phase and planned with the others that entered within the window,
before its phase ends; docs/deployment.md, "Timing"):

1. **start**: the robot is spawned on the episode's start footholds (the planner's initial phase,
   the joints by inverse kinematics) and stands ``settle_s`` on them;
2. **phase 0** is the start phase re-measured (below); the controller's clock starts at its
   reference instant (its t_elapsed has passed), so it lasts its t_switch, at least
   ``start_stance_min_s`` (the base shifts over the first support triangle from a centred stand);
3. **at each switch into phase k** (the controller's plan clock crossing the end of phase k-1,
   and at the start for k = 0) the planner observes phase k *as measured*: the base pose and
   velocity from the simulator, every foot where it actually is (contact point: foot-sphere
   centre less its radius), the contact set and timings of the phase it planned. It proposes
   phase k+1 (heightmap around the measured base, goal direction, phases used); the LP checks
   measured phase k -> proposal. A planner that plans against its env (``bind``: the LP-search
   crawl) is first bound to a ``PlanningContext`` of these robots' measured phases and this LP;
4. **accepted**: the proposal becomes plan phase k+1 (footholds, contacts, duration
   t_elapsed + t_switch), so that a foot lifting in phase k swings to its proposed foothold; a
   proposal refused from the measured phase is still taken where it is feasible from the phase as
   planned (the robot within ``reference_tolerance_m`` of it), and a planner bound to the LP plans
   once more from the measured feet under the planned base (``replan_from_reference``);
   **rejected**: phase k+1 becomes an all-feet stance of ``fallback_stance_s`` on the measured
   feet (a lifting foot lands back where it lifted off) and the planner tries again at its end;
   ``max_rejections`` rejections in a row end the episode as infeasible;
5. the episode ends when the measured base is within the success radius of the goal (reached),
   the controller's termination fires (fell), or the phase budget runs out (time-out).

After the last written phase the plan holds an all-feet stance, so a robot whose planner has
not answered yet, or whose episode ended, stands.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.env import ControllerEnv
from deepgait_warp.controller.phase_plan import PhasePlan
from deepgait_warp.controller.physics import SimPhysics
from deepgait_warp.deployment.config import DeploymentConfig
from deepgait_warp.deployment.outcomes import BODY_CONTACT, FELL, INFEASIBLE, REACHED, RUNNING, TIME_OUT, TIPPED_OVER
from deepgait_warp.frames import base_to_world, matrix_to_rpy, rotate_xy_by_yaw, rpy_to_matrix, yaw_to_quat
from deepgait_warp.planner.actions import decode_actions, neutral_base
from deepgait_warp.planner.checked import draw_candidates, first_feasible
from deepgait_warp.planner.config import PlannerEnvConfig
from deepgait_warp.planner.observations import observe_phases
from deepgait_warp.planner.search import PlanningContext
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.planner.support import ground_tilt
from deepgait_warp.robot.kinematics import inverse_kinematics
from deepgait_warp.transition_status import FEASIBLE


def measured_phase(state, rows: torch.Tensor, planned: PhaseBatch, foot_radius_m: float) -> PhaseBatch:
    """The planner's view of robots ``rows`` now: measured base pose, velocity and feet (contact
    points), with the contact set and timings of the phase it planned (``planned``, len(rows))."""
    rot = state.base_rot_w[rows]
    feet = state.feet_w[rows].clone()
    feet[..., 2] -= foot_radius_m
    return PhaseBatch(euler=matrix_to_rpy(rot), position=state.base_pos_w[rows].clone(),
                      velocity=base_to_world(rot, state.lin_vel_b[rows]), feet=feet,
                      contacts=planned.contacts.clone(), t_elapsed=planned.t_elapsed.clone(),
                      t_switch=planned.t_switch.clone())


def under_planned_base(phase: PhaseBatch, planned: PhaseBatch) -> PhaseBatch:
    """``phase`` with the base pose and velocity of ``planned`` (the same robots), its feet, contact
    set and timings kept: where a re-plan under the planned base starts from."""
    return dataclasses.replace(phase, **{name: getattr(planned, name).to(getattr(phase, name))
                                         for name in ("position", "euler", "velocity")})


class Hierarchy:
    """N robots walking from the planner's start phases towards its goals (module doc).

    ``planner_policy``: obs TensorDict -> planner actions; ``controller``: a policy on the
    controller's observation, or anything with ``for_env(env)`` returning one (the model-based
    controller); ``view``/``transition``: the planner env's terrain view and transition check
    (the same terrain object the simulator is built from)."""

    def __init__(self, planner_policy, controller, planner_cfg: PlannerEnvConfig, view, transition,
                 start: PhaseBatch, goal: torch.Tensor, max_phases: int,
                 cfg: DeploymentConfig | None = None, controller_cfg: ControllerEnvConfig | None = None,
                 seed: int = 0):
        self.cfg = cfg = cfg or DeploymentConfig()
        self.planner_policy, self.planner_cfg = planner_policy, planner_cfg
        self.view, self.transition = view, transition
        self.max_phases = int(max_phases)
        n = start.num
        self.num_envs = n
        episode_s = min(600.0, cfg.settle_s + self.max_phases * cfg.time_limit_per_phase_s)
        base_cfg = controller_cfg or ControllerEnvConfig()
        ccfg = dataclasses.replace(base_cfg, num_envs=n, terrain=planner_cfg.terrain,
                                   terrain_seed=planner_cfg.terrain_seed, episode_length_s=episode_s)
        physics = SimPhysics(view.terrain, n, ccfg.sim, seed=seed,
                             base_mass_kg=ccfg.reset.base_mass_kg or None,
                             shank_length_m=ccfg.reset.shank_length_m or None)
        start_xy, start_yaw = start.position[:, :2].float(), start.yaw.float()

        def at_starts(_gen, m):  # the env's own (re)spawns land on the episodes' starts
            return start_xy[:m], start_yaw[:m]

        self.env = env = ControllerEnv(ccfg, physics=physics, seed=seed, pose_sampler=at_starts)
        self.device = env.device
        self.foot_radius_m = float(physics.foot_point_height_m)
        self.act = controller.for_env(env) if hasattr(controller, "for_env") else controller
        self.goal = goal.to(self.device).float()
        self.planned = start.clone()                       # the planner's phase k of every robot
        self.outcome = torch.full((n,), RUNNING, dtype=torch.long, device=self.device)
        self.phases_used = torch.zeros(n, dtype=torch.long, device=self.device)   # phases planned after phase 0
        self.rejections_in_row = torch.zeros(n, dtype=torch.long, device=self.device)
        self.rejections = torch.zeros(n, dtype=torch.long, device=self.device)
        self.retries = torch.zeros(n, dtype=torch.long, device=self.device)   # proposals rescued by a retry
        self.reference_accepts = torch.zeros(n, dtype=torch.long, device=self.device)  # checked on the plan
        self.gen = torch.Generator(device=self.device).manual_seed(int(seed))
        self.end_time_s = torch.full((n,), math.nan, device=self.device)
        # How a fall ended (outcomes.FALL_CAUSE_NAMES): the base tipped beyond the attitude limit, or (upright) a
        # body other than a foot touched the terrain.
        self.fall_cause = torch.full((n,), -1, dtype=torch.long, device=self.device)
        self.replan_calls = 0
        self.steps_taken = 0
        # Robots waiting for their next phase (config.replan_window_steps): the step they entered
        # their newest phase at (-1: none waiting), that phase as measured then, and the
        # controller clock (env.time_s) of that instant (``_timed`` times the phase from it).
        self.waiting_since = torch.full((n,), -1, dtype=torch.long, device=self.device)
        self._measured_at_switch: PhaseBatch | None = None
        self._measured_at_s = torch.zeros(n, device=self.device)
        self.clock_s = 0.0                                 # time since the episodes started
        # The deployment's plan: slot 0 the current phase, one slot per phase of the budget, a held
        # stance after the last written one.
        p = self.max_phases + 2
        self.env.plan = PhasePlan.build(torch.zeros(n, p, 4, 3, device=self.device),
                                        torch.ones(n, p, 4, dtype=torch.bool, device=self.device),
                                        torch.full((n, p), 1e6, device=self.device))
        self._spawn(start)

    # -- episode start -----------------------------------------------------------------------
    def _spawn(self, start: PhaseBatch) -> None:
        """Every robot on its start footholds, level, heading as planned; stand ``settle_s``."""
        env, cfg, n, dev = self.env, self.cfg, self.num_envs, self.device
        ids = torch.arange(n, device=dev)
        feet = start.feet.to(dev).float().clone()
        feet[..., 2] += self.foot_radius_m                            # foot-sphere centres
        yaw = start.yaw.to(dev).float()
        quat = yaw_to_quat(yaw)
        base_z = start.position[:, 2].to(dev).float()
        clearance = cfg.spawn_clearance_m
        base = torch.cat([start.position[:, :2].to(dev).float(), (base_z + clearance).unsqueeze(1)], 1)
        rel = feet - base.unsqueeze(1)
        rel[..., 2] += clearance                                       # the feet hang above their footholds
        feet_b = torch.cat([rotate_xy_by_yaw(rel[..., :2], -yaw), rel[..., 2:]], -1)   # level base: heading = base frame
        joints, _ = inverse_kinematics(feet_b, env.cfg.reset.shank_length_m or None)
        env.physics.reset(ids, base, quat, joints.float())
        env.prev_targets[:] = joints.float()
        env.state = env.physics.read_state()
        env.prev_feet = env.state.feet_w.clone()
        env.plan.write_from(ids, torch.zeros(n, dtype=torch.long, device=dev), feet,
                            torch.ones(n, 4, dtype=torch.bool, device=dev), torch.full((n,), 1e6, device=dev))
        env.restart_plan_clock(ids)
        self._tell_base(ids, torch.zeros(n, dtype=torch.long, device=dev), start, torch.zeros(n, device=dev))
        env.counting.zero_()
        obs = env.get_observations()
        with torch.no_grad():
            for _ in range(int(round(cfg.settle_s / env.dt))):
                obs, _, _, _ = env.step(self.act(obs))
        # Phase 0: the start phase as measured, the clock at its reference instant.
        state = env.state
        self.planned = measured_phase(state, ids, self.planned, self.foot_radius_m)
        self.planned.t_switch = self.planned.t_switch.clamp(min=cfg.start_stance_min_s)
        feet0 = self.planned.feet.clone()
        feet0[..., 2] += self.foot_radius_m
        env.plan.write_from(ids, torch.zeros(n, dtype=torch.long, device=dev), feet0, self.planned.contacts,
                            (self.planned.t_elapsed + self.planned.t_switch).float())
        env.plan.t0[:] = self.planned.t_elapsed.float()
        self._tell_base(ids, torch.zeros(n, dtype=torch.long, device=dev), self.planned, env.plan.t0.clone())
        env.restart_plan_clock(ids)
        env.counting.fill_(1)
        env.reset_metrics()
        self.obs = env.get_observations()
        self._measured_at_switch = measured_phase(env.state, ids, self.planned, self.foot_radius_m)
        self._measured_at_s = env.time_s.clone()

    # -- the loop ----------------------------------------------------------------------------
    @property
    def active(self) -> torch.Tensor:
        return self.outcome == RUNNING

    @property
    def written(self) -> torch.Tensor:
        """(N,) plan phases filled: phase 0 and one per phase planned since."""
        return self.phases_used + 1

    def step(self) -> None:
        """One control step (10 ms) of every robot: measure the robots whose phase begins, plan the
        waiting ones when one of them is due (``_plan_waiting``), then the controller."""
        env = self.env
        idx = env.plan.phase_index(env.time_s)
        entered = self.active & (idx >= self.phases_used) & (self.waiting_since < 0)   # in the newest written phase
        if bool(entered.any()):
            self._measure_at_switch(entered.nonzero().squeeze(1))
        self._plan_waiting()
        self.obs, _, dones, extras = env.step(self.act(self.obs))
        self.clock_s += env.dt
        self.steps_taken += 1
        fell = self.active & dones & ~extras["time_outs"]
        if bool(fell.any()):
            self.fall_cause[fell] = torch.where(extras["tipped_over"][fell], TIPPED_OVER, BODY_CONTACT)
            self._finish(fell, FELL)
        dist = (env.state.base_pos_w[:, :2] - self.goal[:, :2]).norm(dim=1)
        self._finish(self.active & (dist <= self.planner_cfg.episode.success_radius_m), REACHED)
        self._finish(self.active & extras["time_outs"], TIME_OUT)

    def run(self, progress=None, recorders=()) -> dict[str, torch.Tensor]:
        """Step until every episode has ended; returns per-robot outcome, end time, phases used
        and LP rejections. ``recorders`` (``recording.py``) capture after every step."""
        steps = 0
        limit = int(math.ceil(self.env.cfg.episode_length_s / self.env.dt)) + 1
        with torch.no_grad():
            for recorder in recorders:
                recorder.capture()
            while bool(self.active.any()) and steps < limit:
                self.step()
                steps += 1
                for recorder in recorders:
                    recorder.capture()
                if progress is not None and steps % 500 == 0:
                    progress(steps, int(self.active.sum()))
        self._finish(self.active, TIME_OUT)
        return {"outcome": self.outcome.clone(), "end_time_s": self.end_time_s.clone(),
                "phases": self.phases_used.clone(), "rejections": self.rejections.clone(),
                "retries": self.retries.clone(), "reference_accepts": self.reference_accepts.clone(),
                "fall_cause": self.fall_cause.clone(), "steps": steps}

    def _finish(self, mask: torch.Tensor, outcome: int) -> None:
        if not bool(mask.any()):
            return
        self.outcome[mask] = outcome
        self.end_time_s[mask] = self.clock_s
        self.env.counting[mask] = 0
        self.waiting_since[mask] = -1

    def _tell_base(self, rows: torch.Tensor, slot: torch.Tensor, phase: PhaseBatch, ref_time_s: torch.Tensor) -> None:
        """A controller that follows the planner's base motion (``planned_base.py``) learns the base
        pose of the phase just written and the plan time it is planned for."""
        if hasattr(self.act, "set_phase_base"):
            self.act.set_phase_base(rows, slot, phase.position, phase.euler, ref_time_s)

    def _timed(self, now: PhaseBatch, rows: torch.Tensor, time_s: torch.Tensor) -> PhaseBatch:
        """``now`` with the timings of the instant it was measured at (controller clock ``time_s``):
        t_elapsed the plan time since the phase began, t_switch the plan time left in it (at a
        switch-in: 0 and the whole phase). The LP checks the motion from this instant; the planner
        observes the timings it planned."""
        plan = self.env.plan
        k = self.phases_used[rows]                      # the newest written phase
        end = plan.phase_end[rows, k]
        t = time_s + plan.t0[rows]
        elapsed = (t - (end - plan.durations[rows, k])).clamp(min=0.0)
        return dataclasses.replace(now, t_elapsed=elapsed.to(now.t_elapsed.dtype),
                                   t_switch=(end - t).clamp(min=1e-3).to(now.t_switch.dtype))

    def _check(self, planned: PhaseBatch, timed: PhaseBatch, proposal: PhaseBatch, rows: torch.Tensor) -> torch.Tensor:
        """(M,) bool: the LP accepts ``proposal`` from the measured phase (``timed``), or, for rows whose
        measured base lies within ``reference_tolerance_m`` of the planned one, from the phase as
        planned (timed as measured; counted in ``reference_accepts`` where only that one is
        feasible). Both in one LP call: a call's cost is mostly its own, not its cases'."""
        tol = self.cfg.reference_tolerance_m
        if tol <= 0.0:
            return self.transition(timed, proposal) == FEASIBLE
        m = timed.num
        near = ((timed.position - planned.position.to(timed.position)).norm(dim=1) <= tol).nonzero().squeeze(1)
        reference = dataclasses.replace(planned.select(near), t_elapsed=timed.t_elapsed[near],
                                        t_switch=timed.t_switch[near])
        feasible = self.transition(PhaseBatch.cat([timed, reference]),
                                   PhaseBatch.cat([proposal, proposal.select(near)])) == FEASIBLE
        accepted = feasible[:m].clone()
        rescued = near[feasible[m:] & ~accepted[near]]
        accepted[rescued] = True
        self.reference_accepts[rows[rescued]] += 1
        return accepted

    def _retry(self, now: PhaseBatch, timed: PhaseBatch, actions: torch.Tensor, proposal: PhaseBatch,
               accepted: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """Rejected rows: ``retry_candidates`` actions around the planner's, checked in one batch; the
        first feasible one replaces the proposal (in place). Returns the new accepted mask."""
        cfg = self.cfg
        bad = (~accepted).nonzero().squeeze(1)
        k = cfg.retry_candidates
        src, candidate = draw_candidates(actions, bad, k, cfg.retry_noise, self.gen)
        tried, _ = decode_actions(candidate, now.select(src), self.view.height_at, self.planner_cfg.action)
        ok = (self.transition(timed.select(src), tried) == FEASIBLE).view(-1, k)
        found, pick = first_feasible(ok)
        pick = pick[found]
        if bool(found.any()):
            proposal.set_rows(bad[found], tried.select(pick))
            self.retries[rows[bad[found]]] += 1
        accepted = accepted.clone()
        accepted[bad[found]] = True
        return accepted

    def _replan_from_reference(self, planned: PhaseBatch, now: PhaseBatch, timed: PhaseBatch, proposal: PhaseBatch,
                               accepted: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """Rejected rows whose measured base lies within ``reference_tolerance_m`` of the planned one:
        a planner that plans against the LP plans again from the measured feet under the planned
        base pose and velocity (timed as measured), and its proposal, decoded and checked from that
        phase, replaces the rejected one where the LP accepts it (in place; counted in
        ``reference_accepts``). Returns the new accepted mask."""
        pcfg = self.planner_cfg
        near = (~accepted & ((timed.position - planned.position.to(timed.position)).norm(dim=1)
                             <= self.cfg.reference_tolerance_m)).nonzero().squeeze(1)
        if near.numel() == 0:
            return accepted
        planned_near = planned.select(near)
        ref_timed = under_planned_base(timed.select(near), planned_near)
        ref_now = under_planned_base(now.select(near), planned_near)
        goal, used = self.goal[rows[near]], self.phases_used[rows[near]]
        self.planner_policy.bind(PlanningContext(ref_timed, goal, used, self.view, pcfg, self.transition,
                                                 self.max_phases))
        actions = self.planner_policy(observe_phases(self.view, pcfg, self.max_phases, ref_now, goal, used))
        tried, _ = decode_actions(actions.to(self.device).float(), ref_now, self.view.height_at, pcfg.action)
        ok = self.transition(ref_timed, tried) == FEASIBLE
        accepted = accepted.clone()
        if bool(ok.any()):
            proposal.set_rows(near[ok], tried.select(ok.nonzero().squeeze(1)))
            accepted[near[ok]] = True
            self.reference_accepts[rows[near[ok]]] += 1
        return accepted

    def _fallback(self, now: PhaseBatch) -> PhaseBatch:
        """What replaces a rejected proposal: an all-feet stance of ``fallback_stance_s`` on the
        measured feet, at rest, the base moving to the planner's neutral base of that stance (balanced,
        inside every foot's reach), same heading, tilted as the planner's decoding tilts a base (level,
        or with the ground)."""
        cfg, pcfg = self.cfg, self.planner_cfg
        half = torch.full_like(now.t_elapsed, 0.5 * cfg.fallback_stance_s)
        four = torch.ones_like(now.contacts)
        euler = torch.zeros_like(now.euler)
        euler[:, 2] = now.yaw
        if pcfg.action.attitude_reference == "ground":
            euler[:, 0], euler[:, 1] = ground_tilt(now.feet, now.yaw, self.view.height_at)
        neutral_xy, neutral_z = neutral_base(now.feet, four, rpy_to_matrix(euler))
        return PhaseBatch(euler=euler, position=torch.cat([neutral_xy, neutral_z.unsqueeze(1)], 1),
                          velocity=torch.zeros_like(now.velocity), feet=now.feet, contacts=four,
                          t_elapsed=half, t_switch=half)

    def _measure_at_switch(self, rows: torch.Tensor) -> None:
        """Robots ``rows`` have just entered their newest plan phase: they wait for the next one,
        measured as they are now."""
        now = measured_phase(self.env.state, rows, self.planned.select(rows), self.foot_radius_m)
        self._measured_at_switch.set_rows(rows, now)
        self._measured_at_s[rows] = self.env.time_s[rows]
        self.waiting_since[rows] = self.steps_taken

    def _plan_waiting(self) -> None:
        """Plan every waiting robot in one call when one has waited ``replan_window_steps`` - 1
        steps or would leave its phase in this step (its next phase must be written before)."""
        waiting = self.waiting_since >= 0          # active robots only (``_finish`` clears the others)
        if not bool(waiting.any()):
            return
        env = self.env
        waited = self.steps_taken - self.waiting_since
        plan = env.plan
        k = self.phases_used
        left_s = plan.phase_end[torch.arange(self.num_envs, device=self.device), k] - (env.time_s + plan.t0)
        due = waiting & ((waited >= self.cfg.replan_window_steps - 1) | (left_s <= 1.5 * env.dt))
        if bool(due.any()):
            rows = waiting.nonzero().squeeze(1)
            self.waiting_since[rows] = -1
            self._replan(rows)

    def _replan(self, rows: torch.Tensor) -> None:
        """Robots ``rows`` entered their newest plan phase k (measured then, ``_measure_at_switch``):
        plan phase k+1 (module doc)."""
        env, cfg, pcfg = self.env, self.cfg, self.planner_cfg
        self.replan_calls += 1
        over = self.phases_used[rows] >= self.max_phases
        if bool(over.any()):
            self._finish(torch.zeros_like(self.active).index_fill_(0, rows[over], True), TIME_OUT)
            rows = rows[~over]
            if rows.numel() == 0:
                return
        planned = self.planned.select(rows)
        now = self._measured_at_switch.select(rows)
        timed = self._timed(now, rows, self._measured_at_s[rows])
        if hasattr(self.planner_policy, "bind"):
            # A model-based planner plans against these robots' measured phases and the same LP.
            self.planner_policy.bind(PlanningContext(timed, self.goal[rows], self.phases_used[rows], self.view,
                                                     pcfg, self.transition, self.max_phases))
        obs = observe_phases(self.view, pcfg, self.max_phases, now, self.goal[rows], self.phases_used[rows])
        actions = self.planner_policy(obs)
        proposal, _ = decode_actions(actions.to(self.device).float(), now, self.view.height_at, pcfg.action)
        accepted = self._check(planned, timed, proposal, rows)
        if cfg.replan_from_reference and hasattr(self.planner_policy, "bind") and not bool(accepted.all()):
            accepted = self._replan_from_reference(planned, now, timed, proposal, accepted, rows)
        if cfg.retry_candidates > 0 and not bool(accepted.all()):
            accepted = self._retry(now, timed, actions.to(self.device).float(), proposal, accepted, rows)

        nxt = proposal
        rejected = (~accepted).nonzero().squeeze(1)
        if rejected.numel() > 0:
            nxt = proposal.clone()
            nxt.set_rows(rejected, self._fallback(now.select(rejected)))
        self.planned.set_rows(rows, nxt)
        feet = nxt.feet.float().clone()
        feet[..., 2] += self.foot_radius_m
        slot = self.written[rows]
        env.plan.write_from(rows, slot, feet, nxt.contacts, (nxt.t_elapsed + nxt.t_switch).float())
        env.touchdowns.rescan(rows, env.plan, slot)
        self._tell_base(rows, slot, nxt, env.plan.phase_end[rows, slot - 1] + nxt.t_elapsed.float())
        self.phases_used[rows] += 1
        self.rejections[rows] += (~accepted).long()
        self.rejections_in_row[rows] = torch.where(accepted, 0, self.rejections_in_row[rows] + 1)
        give_up = torch.zeros_like(self.active)
        give_up[rows] = self.rejections_in_row[rows] >= cfg.max_rejections
        self._finish(give_up & self.active, INFEASIBLE)
