"""The controller environment's per-step math in two Warp kernels (one thread per robot).

``step_kernel``: the reward of Eq. (4) term by term, the terminations, the contact counters
n_contact,k, the episode sums and the tracking metrics; ``observation_kernel``: Eq. (3).
They compute exactly the formulas of ``rewards.py``, ``terminations.py`` and
``observations.py``, which stay the readable reference (and what the docs cite); a test
checks kernels and reference against each other on random states. Why two versions: the
torch reference is ~150 small ops per step, and on a CPU each costs microseconds, which made
the environment's own work 30-70 % of a 64-robot physics step; a kernel launch costs tens.

All arrays are float32 except the flags (int32), the counters (int32) and the episode
lengths (int64); (N, 4, 3) quantities are passed as (N, 12) rows (LF RF LH RH x y z).
"""

from __future__ import annotations

import math

import torch
import warp as wp

from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.observations import OBS_DIM, RobotState, obs_slices
from deepgait_warp.controller.rewards import STEP_TERMS, term_weights
from deepgait_warp.sim.state_kernel import (S_ANG_VEL_B, S_BASE_POS, S_BASE_ROT, S_COLLISION, S_CONTACTS, S_FEET,
                                            S_JOINT_POS, S_JOINT_VEL, S_LIN_VEL_B, S_TORQUE)
from deepgait_warp.warp_launch import RecordedLaunch

NUM_TERMS = len(STEP_TERMS)
NUM_METRICS = 12   # env.METRICS order
NUM_FLAGS = 4      # attitude, contact, time_out, terminated

# The step kernel computes the terms' formulas in this order (rewards.py is their reference).
assert STEP_TERMS == ("r_e", "r_tc", "r_sw", "r_sl", "r_t", "r_v", "r_a")

# Slots of the per-step log sums after the terms: contact agreement, terminations.
LOG_AGREEMENT = wp.constant(NUM_TERMS)
LOG_TERMINATED = wp.constant(NUM_TERMS + 1)
LOG_SLOTS = NUM_TERMS + 2

# First column of each observation block (OBS_LAYOUT), as Warp constants for the observation kernel.
_OBS = obs_slices()
O_FOOTHOLD_ERR = wp.constant(_OBS["foothold_error_b"].start)
O_TARGET_CONTACTS = wp.constant(_OBS["target_contacts"].start)
O_GRAVITY = wp.constant(_OBS["gravity_axis_b"].start)
O_HEIGHT = wp.constant(_OBS["height_above_stance"].start)
O_LIN_VEL = wp.constant(_OBS["lin_vel_b"].start)
O_ANG_VEL = wp.constant(_OBS["ang_vel_b"].start)
O_CONTACTS = wp.constant(_OBS["contacts"].start)
O_JOINT_POS = wp.constant(_OBS["joint_pos"].start)
O_JOINT_VEL = wp.constant(_OBS["joint_vel"].start)
O_PREV_TARGETS = wp.constant(_OBS["prev_targets"].start)
O_PHASE = wp.constant(_OBS["phase"].start)


@wp.func
def _vec(a: wp.array2d(dtype=wp.float32), i: int, col: int):
    return wp.vec3(a[i, col], a[i, col + 1], a[i, col + 2])


@wp.func
def _rot(st: wp.array2d(dtype=wp.float32), i: int):
    b = S_BASE_ROT
    return wp.mat33(st[i, b], st[i, b + 1], st[i, b + 2], st[i, b + 3], st[i, b + 4], st[i, b + 5],
                    st[i, b + 6], st[i, b + 7], st[i, b + 8])


@wp.func
def _contact(st: wp.array2d(dtype=wp.float32), i: int, k: int):
    return st[i, S_CONTACTS + k] > 0.5


@wp.kernel
def _step_kernel(
    st: wp.array2d(dtype=wp.float32),
    plan_end: wp.array2d(dtype=wp.float32), plan_durations: wp.array2d(dtype=wp.float32),
    plan_targets: wp.array2d(dtype=wp.float32), plan_contacts: wp.array2d(dtype=wp.bool),
    plan_t0: wp.array(dtype=wp.float32),
    prev_feet: wp.array2d(dtype=wp.float32), episode_length: wp.array(dtype=wp.int64),
    time_s: wp.array(dtype=wp.float32), dt: float, max_episode_length: int, cos_max_tilt: float,
    metrics_skip_s: float, weights: wp.array(dtype=wp.float32), shape: wp.array(dtype=wp.float32),
    slip_min_updates: int,
    contact_count: wp.array2d(dtype=wp.int32), episode_sums: wp.array2d(dtype=wp.float32),
    episode_track: wp.array2d(dtype=wp.float32), total_metrics: wp.array(dtype=wp.float64),
    counting: wp.array(dtype=wp.int32), step_sums: wp.array(dtype=wp.float32),
    terms: wp.array2d(dtype=wp.float32), reward: wp.array(dtype=wp.float32), flags: wp.array2d(dtype=wp.int32),
    metrics: wp.array2d(dtype=wp.float32), targets: wp.array2d(dtype=wp.float32),
    target_contacts: wp.array2d(dtype=wp.bool), eta: wp.array(dtype=wp.float32),
):
    i = wp.tid()
    # The plan query of phase_plan.PhasePlan.query: the phase holding the robot's clock, its
    # look-ahead targets and contacts, and eta, the time within it normalised to [0, 1].
    tp = time_s[i] + plan_t0[i]
    num_phases = plan_end.shape[1]
    idx = int(0)
    for p in range(num_phases):
        if plan_end[i, p] <= tp:
            idx += 1
    idx = wp.min(idx, num_phases - 1)
    dur = plan_durations[i, idx]
    eta[i] = wp.clamp((tp - (plan_end[i, idx] - dur)) / wp.max(dur, 1.0e-6), 0.0, 1.0)
    for col in range(12):
        targets[i, col] = plan_targets[i, 12 * idx + col]
    for k in range(4):
        target_contacts[i, k] = plan_contacts[i, 4 * idx + k]
    # shape: reach radius, reach half-height, survival share, foothold sigma, base-motion sigma, scale
    radius = shape[0]
    half_height = shape[1]
    survival = shape[2]
    sigma = shape[3]
    s_v = shape[4]
    r = _rot(st, i)
    tilt_cos = wp.clamp(r[2, 2], -1.0, 1.0)
    attitude = tilt_cos < cos_max_tilt
    collision = st[i, S_COLLISION] > 0.5
    terminated = attitude or collision
    time_out = episode_length[i] >= wp.int64(max_episode_length) and not terminated
    counted = time_s[i] >= metrics_skip_s

    foothold = float(0.0)
    track = float(0.0)
    swing = float(0.0)
    slip = float(0.0)
    agree_n = float(0.0)
    touchdowns = float(0.0)
    hits = float(0.0)
    td_err = float(0.0)
    swing_open = float(0.0)
    swing_target = float(0.0)
    stance_err = float(0.0)
    stance_n = float(0.0)
    for k in range(4):
        c = _contact(st, i, k)
        cf = wp.where(c, 1.0, 0.0)
        count = wp.where(c, contact_count[i, k] + 1, 0)
        contact_count[i, k] = count
        foot = _vec(st, i, S_FEET + 3 * k)
        err = _vec(targets, i, 3 * k) - foot
        xy_err = wp.length(wp.vec2(err[0], err[1]))
        inside = xy_err <= radius and wp.abs(err[2]) <= half_height
        b = wp.where(inside, 1.0, 0.0)
        foothold += 0.5 * wp.exp(-wp.length(err) / sigma) + 0.5 * b * cf
        agrees = c == target_contacts[i, k]
        track += wp.where(agrees, 1.0, -1.0)
        vel = (foot - _vec(prev_feet, i, 3 * k)) / dt
        swing += (1.0 - cf) * wp.dot(vel, vel)
        if c and count >= slip_min_updates:
            slip += wp.length(wp.vec2(vel[0], vel[1]))
        agree_n += wp.where(agrees, 1.0, 0.0)
        if count == 1 and counted:
            touchdowns += 1.0
            hits += b
            td_err += xy_err
        if not target_contacts[i, k]:
            swing_target += 1.0
            if not c:
                swing_open += 1.0
        elif c:
            stance_n += 1.0
            stance_err += xy_err
    tau = float(0.0)
    for j in range(12):
        tau += st[i, S_TORQUE + j] * st[i, S_TORQUE + j]
    v_z = st[i, S_LIN_VEL_B + 2]
    w_x = st[i, S_ANG_VEL_B]
    w_y = st[i, S_ANG_VEL_B + 1]
    motion = v_z * v_z + w_x * w_x + w_y * w_y  # base frame
    terms[i, 0] = weights[0] * (survival + (1.0 - survival) * 0.25 * foothold)
    terms[i, 1] = weights[1] * track
    terms[i, 2] = -weights[2] * swing
    terms[i, 3] = -weights[3] * slip
    terms[i, 4] = -weights[4] * wp.sqrt(tau)
    terms[i, 5] = -weights[5] * (1.0 - wp.exp(-motion / (s_v * s_v)))
    terms[i, 6] = -weights[6] * wp.acos(tilt_cos)
    total = float(0.0)
    for k in range(7):
        episode_sums[i, k] = episode_sums[i, k] + terms[i, k]
        total += terms[i, k]
        wp.atomic_add(step_sums, k, terms[i, k])
    reward[i] = shape[5] * total
    flags[i, 0] = wp.where(attitude, 1, 0)
    flags[i, 1] = wp.where(collision, 1, 0)
    flags[i, 2] = wp.where(time_out, 1, 0)
    flags[i, 3] = wp.where(terminated, 1, 0)
    metrics[i, 0] = touchdowns
    metrics[i, 1] = hits
    metrics[i, 2] = td_err
    metrics[i, 3] = 0.25 * agree_n
    metrics[i, 4] = 1.0
    metrics[i, 5] = swing_open
    metrics[i, 6] = swing_target
    metrics[i, 7] = wp.where(terminated, 1.0, 0.0)
    metrics[i, 8] = wp.where(terminated or time_out, 1.0, 0.0)
    metrics[i, 9] = dt
    metrics[i, 10] = stance_err
    metrics[i, 11] = stance_n
    # Episode and global accumulators, and the per-step sums behind the log means.
    episode_track[i, 0] = episode_track[i, 0] + touchdowns
    episode_track[i, 1] = episode_track[i, 1] + hits
    episode_track[i, 2] = episode_track[i, 2] + 0.25 * agree_n
    if counting[i] != 0:
        for k in range(12):
            wp.atomic_add(total_metrics, k, wp.float64(metrics[i, k]))
    wp.atomic_add(step_sums, LOG_AGREEMENT, 0.25 * agree_n)
    wp.atomic_add(step_sums, LOG_TERMINATED, wp.where(terminated, 1.0, 0.0))


@wp.kernel
def _observation_kernel(
    st: wp.array2d(dtype=wp.float32), targets: wp.array2d(dtype=wp.float32),
    target_contacts: wp.array2d(dtype=wp.bool), eta: wp.array(dtype=wp.float32),
    prev_targets: wp.array2d(dtype=wp.float32), default_joint_pos: wp.array(dtype=wp.float32),
    scales: wp.array(dtype=wp.float32), obs: wp.array2d(dtype=wp.float32),
):
    i = wp.tid()
    # scales: foothold error, lin vel, ang vel, joint vel, clip
    clip = scales[4]
    r_t = wp.transpose(_rot(st, i))
    lowest = float(1.0e30)
    lowest_any = float(1.0e30)
    for k in range(4):
        e = r_t * (_vec(targets, i, 3 * k) - _vec(st, i, S_FEET + 3 * k))
        for j in range(3):
            obs[i, O_FOOTHOLD_ERR + 3 * k + j] = wp.clamp(e[j] * scales[0], -clip, clip)
        obs[i, O_TARGET_CONTACTS + k] = wp.where(target_contacts[i, k], 1.0, 0.0)
        c = _contact(st, i, k)
        obs[i, O_CONTACTS + k] = wp.where(c, 1.0, 0.0)
        z = st[i, S_FEET + 3 * k + 2]
        lowest_any = wp.min(lowest_any, z)
        if c:
            lowest = wp.min(lowest, z)
    if lowest > 1.0e29:  # no foot grounded: the lowest of all feet
        lowest = lowest_any
    obs[i, O_HEIGHT] = wp.clamp(st[i, S_BASE_POS + 2] - lowest, -clip, clip)
    for j in range(3):
        obs[i, O_GRAVITY + j] = wp.clamp(r_t[j, 2], -clip, clip)  # R^T e_z: the third row of R
        obs[i, O_LIN_VEL + j] = wp.clamp(st[i, S_LIN_VEL_B + j] * scales[1], -clip, clip)
        obs[i, O_ANG_VEL + j] = wp.clamp(st[i, S_ANG_VEL_B + j] * scales[2], -clip, clip)
    for j in range(12):
        obs[i, O_JOINT_POS + j] = wp.clamp(st[i, S_JOINT_POS + j] - default_joint_pos[j], -clip, clip)
        obs[i, O_JOINT_VEL + j] = wp.clamp(st[i, S_JOINT_VEL + j] * scales[3], -clip, clip)
        obs[i, O_PREV_TARGETS + j] = wp.clamp(prev_targets[i, j] - default_joint_pos[j], -clip, clip)
    obs[i, O_PHASE] = wp.clamp(eta[i], -clip, clip)


def _rows(x: torch.Tensor, width: int) -> wp.array:
    """A float32/bool (N, ...) tensor as an (N, width) Warp array (a view, no copy)."""
    return wp.from_torch(x.reshape(x.shape[0], width))


class StepKernels:
    """Launches the two kernels for one environment.

    Constant inputs and the outputs live in buffers made once, with their Warp views: making a
    Warp view of a tensor costs more than the kernels themselves at 64 robots. The env's own state buffers (counters, sums, clocks) are updated in place, so their
    views are cached too (and remade if the env replaces a tensor)."""

    def __init__(self, cfg: ControllerEnvConfig, num_envs: int, device: torch.device,
                 default_joint_pos: torch.Tensor):
        wp.init()
        self.n = n = num_envs
        self.device = device
        self.wdev = wp.device_from_torch(device)
        rc, tc, sc = cfg.reward, cfg.termination, cfg.obs_scale
        f32 = dict(dtype=torch.float32, device=device)
        consts = {
            "weights": torch.tensor(term_weights(rc, STEP_TERMS), **f32),
            "shape": torch.tensor([rc.reach_radius_m, rc.reach_half_height_m, rc.survival_share,
                                   rc.foothold_sigma_m, rc.base_motion_sigma, rc.scale], **f32),
            "scales": torch.tensor([sc.foothold_error, sc.lin_vel, sc.ang_vel, sc.joint_vel, sc.clip], **f32),
            "default_q": default_joint_pos.to(**f32).contiguous(),
        }
        self._out = {
            "terms": torch.zeros(n, NUM_TERMS, **f32), "reward": torch.zeros(n, **f32),
            "flags": torch.zeros(n, NUM_FLAGS, dtype=torch.int32, device=device),
            "metrics": torch.zeros(n, NUM_METRICS, **f32), "obs": torch.zeros(n, OBS_DIM, **f32),
            "step_sums": torch.zeros(LOG_SLOTS, **f32),
            "targets": torch.zeros(n, 4, 3, **f32), "eta": torch.zeros(n, **f32),
            "target_contacts": torch.zeros(n, 4, dtype=torch.bool, device=device),
        }
        self._tensors = {**consts, **self._out}
        self._wp = {k: wp.from_torch(v) for k, v in self._tensors.items()}
        self._wp["targets"] = _rows(self._out["targets"], 12)
        self._scalars = (float(cfg.policy_dt_s), int(cfg.max_episode_length), math.cos(tc.max_tilt_rad),
                         float(cfg.reset.metrics_skip_s), int(rc.slip_min_contact_updates))
        self._launch_step = RecordedLaunch(_step_kernel, n, self.wdev)
        self._launch_obs = RecordedLaunch(_observation_kernel, n, self.wdev)

    def _view(self, name: str, tensor: torch.Tensor, width: int | None = None) -> wp.array:
        """The cached Warp view of a persistent tensor, as (N, width) rows if ``width`` is given
        (remade if ``tensor`` is another one)."""
        if self._tensors.get(name) is not tensor:
            self._tensors[name] = tensor
            self._wp[name] = _rows(tensor, width) if width else wp.from_torch(tensor)
        return self._wp[name]

    def step(self, state: RobotState, plan, prev_feet, episode_length, time_s,
             contact_count, episode_sums, episode_track, total_metrics, counting):
        """Rewards etc. of one step at the plan's targets for ``time_s`` (``plan``: a
        ``phase_plan.PhasePlan``; its query runs in the kernel). Updates in place: ``contact_count`` (N,4) int32,
        ``episode_sums`` (N, >= 7) (its first columns: each step term), ``episode_track`` (N,3) (touchdowns, touchdowns
        on target, contact agreement) and ``total_metrics`` (12,) float64 (env.METRICS sums over
        robots and steps, robots whose ``counting`` (N,) int32 is 0 left out). Returns (terms (N,7),
        reward (N,), flags (N,4) int32, metrics (N,12),
        step means (9,): the 7 terms, contact agreement, terminated share, (targets (N,4,3),
        target contacts (N,4), eta (N,)) of the plan query); the reward is a fresh tensor, the
        others are buffers valid until the next call."""
        dt, max_len, cos_tilt, skip, slip_min = self._scalars
        w = self._wp
        self._out["step_sums"].zero_()
        self._launch_step([
            wp.from_torch(state.packed_rows()), self._view("plan_end", plan.phase_end),
            self._view("plan_durations", plan.durations), self._view("plan_targets", plan.targets, 12 * plan.num_phases),
            self._view("plan_contacts", plan.contacts, 4 * plan.num_phases), self._view("plan_t0", plan.t0),
            _rows(prev_feet, 12), self._view("episode_length", episode_length), self._view("time_s", time_s), dt, max_len, cos_tilt,
            skip, w["weights"], w["shape"], slip_min,
            self._view("contact_count", contact_count), self._view("episode_sums", episode_sums),
            self._view("episode_track", episode_track), self._view("total_metrics", total_metrics),
            self._view("counting", counting), w["step_sums"], w["terms"], w["reward"], w["flags"], w["metrics"],
            w["targets"], w["target_contacts"],
            w["eta"]])
        out = self._out
        query = (out["targets"], out["target_contacts"], out["eta"])
        return out["terms"], out["reward"].clone(), out["flags"], out["metrics"], out["step_sums"] / self.n, query

    def observation(self, state: RobotState, targets, target_contacts, eta, prev_targets) -> torch.Tensor:
        """The (N, OBS_DIM) observation of ``observations.build_observation`` (a fresh tensor)."""
        w, out = self._wp, self._out
        # The step kernel's own query buffers have cached views; other tensors get fresh ones.
        own = targets is out["targets"] and target_contacts is out["target_contacts"] and eta is out["eta"]
        views = ((w["targets"], w["target_contacts"], w["eta"]) if own
                 else (_rows(targets, 12), _rows(target_contacts, 4), wp.from_torch(eta)))
        self._launch_obs([wp.from_torch(state.packed_rows()), *views, _rows(prev_targets, 12), w["default_q"],
                          w["scales"], w["obs"]])
        return self._out["obs"].clone()
