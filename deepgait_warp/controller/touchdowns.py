"""The honest foothold metric: every touchdown the plan asks for, matched to the foot's real contact.

A *touchdown* is a rise of a foot's contact flag after a real flight: the foot off the ground for
at least ``min_flight_s`` or lifted at least ``min_lift_m`` above where it left it (a loaded foot's
contact flag flickers for single steps under MuJoCo's soft contacts without the foot moving;
such flickers are neither touchdowns nor lift-offs). A *planned touchdown* is a foot's target
contact closing at a phase switch of its plan (phase p-1 open, phase p closed) at plan time T.
It is matched to the foot's first touchdown inside the window T +- window_s:

- matched: its touchdown error is the horizontal distance between the foot and the planned
  foothold at that step; it is *within* when the error is at most ``foothold_radius_m``;
- no rise inside the window (the foot never left the ground, landed too early, or too late):
  a *miss*;
- the robot fell before T: a miss too (counted at the fall, ``lost_to_falls``), so falling
  never improves the share;
- contact rises matched to no planned touchdown (double taps, early or extra steps) are
  counted apart as *unplanned touchdowns*.

The share within 5 cm is hits over planned touchdowns, misses included. Planned touchdowns
in the first ``metrics_skip_s`` of an episode (the drop onto the initial footholds) and those
whose window closes after the episode's end are not counted.

Beside it, per counted step: swing-foot clearance (highest foot point of a swing above the
higher of its lift-off and touchdown points, over matched touchdowns), base-height deviation
(base above the mean of its grounded foot points, against the default stance; RMS), base tilt,
and joint torques (RMS and peak). One Warp kernel updates everything for all robots per step;
a ``counting`` mask per robot lets evaluation count each robot's first episode only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import warp as wp

from deepgait_warp.sim.state_kernel import state_columns

# Global sums (float64), in this order.
TOTALS = ("planned", "hits", "misses", "lost_to_falls", "unplanned", "error_sum_m", "clearance_sum_m",
          "clearance_count", "steps", "tilt_sum_rad", "height_dev_sq_sum_m2", "height_count",
          "torque_sq_sum_nm2", "robot_time_s")
# Touchdown errors are also binned (1 mm bins, the last one open) for the median and p90.
ERROR_BIN_M = 0.001
ERROR_BINS = 500
# Per-robot episode counters: planned, hits, unplanned.
EPISODE_COUNTERS = ("planned", "hits", "unplanned")

_T = {name: i for i, name in enumerate(TOTALS)}

# Slots of TOTALS, as Warp constants for the kernel.
T_PLANNED = wp.constant(_T["planned"])
T_HITS = wp.constant(_T["hits"])
T_MISSES = wp.constant(_T["misses"])
T_LOST_TO_FALLS = wp.constant(_T["lost_to_falls"])
T_UNPLANNED = wp.constant(_T["unplanned"])
T_ERROR_SUM = wp.constant(_T["error_sum_m"])
T_CLEARANCE_SUM = wp.constant(_T["clearance_sum_m"])
T_CLEARANCE_COUNT = wp.constant(_T["clearance_count"])
T_STEPS = wp.constant(_T["steps"])
T_TILT_SUM = wp.constant(_T["tilt_sum_rad"])
T_HEIGHT_DEV_SQ_SUM = wp.constant(_T["height_dev_sq_sum_m2"])
T_HEIGHT_COUNT = wp.constant(_T["height_count"])
T_TORQUE_SQ_SUM = wp.constant(_T["torque_sq_sum_nm2"])
T_ROBOT_TIME = wp.constant(_T["robot_time_s"])
# The error histogram's bins, as Warp constants for the kernel.
_BIN_M = wp.constant(ERROR_BIN_M)
_BINS = wp.constant(ERROR_BINS)


@dataclass(frozen=True)
class _Columns:
    base_pos: int
    base_rot: int
    feet: int
    contacts: int
    torque: int


def _columns() -> _Columns:
    cols = state_columns()
    return _Columns(cols["base_pos_w"].start, cols["base_rot_w"].start, cols["feet_w"].start,
                    cols["contacts"].start, cols["joint_torque"].start)


@wp.func
def _next_rising(contacts: wp.array2d(dtype=wp.bool), i: int, k: int, start: int, num_phases: int):
    """The first phase p >= start whose target contact of foot k closes (open at p-1); num_phases if none."""
    found = num_phases
    for p in range(start, num_phases):
        if found == num_phases and p >= 1:
            if contacts[i, 4 * p + k] and not contacts[i, 4 * (p - 1) + k]:
                found = p
    return found


@wp.kernel
def _touchdown_kernel(
    st: wp.array2d(dtype=wp.float32), col_base: int, col_rot: int, col_feet: int, col_contacts: int,
    col_torque: int,
    plan_end: wp.array2d(dtype=wp.float32), plan_contacts: wp.array2d(dtype=wp.bool),
    plan_footholds: wp.array2d(dtype=wp.float32), plan_t0: wp.array(dtype=wp.float32),
    time_s: wp.array(dtype=wp.float32), flags: wp.array2d(dtype=wp.int32), counting: wp.array(dtype=wp.int32),
    dt: float, episode_length_s: float, window_s: float, radius_m: float, skip_s: float, stance_height_m: float,
    pointer: wp.array2d(dtype=wp.int32), prev_contact: wp.array2d(dtype=wp.int32),
    liftoff_z: wp.array2d(dtype=wp.float32), swing_top_z: wp.array2d(dtype=wp.float32),
    off_steps: wp.array2d(dtype=wp.int32), min_flight_steps: int, min_lift_m: float,
    totals: wp.array(dtype=wp.float64), error_hist: wp.array(dtype=wp.float64),
    episode: wp.array2d(dtype=wp.float32), torque_peak: wp.array(dtype=wp.float32),
    step_reward: wp.array(dtype=wp.float32),
):
    i = wp.tid()
    num_phases = plan_end.shape[1]
    tp = time_s[i] + plan_t0[i]
    counts = counting[i] != 0
    past_skip = time_s[i] >= skip_s
    terminated = flags[i, 3] != 0
    planned = float(0.0)
    hits = float(0.0)
    misses = float(0.0)
    lost = float(0.0)
    unplanned = float(0.0)
    reward = float(0.0)
    grounded_z = float(0.0)
    grounded_n = float(0.0)
    for k in range(4):
        c = st[i, col_contacts + k] > 0.5
        was = prev_contact[i, k] != 0
        fz = st[i, col_feet + 3 * k + 2]
        if c:
            grounded_z += fz
            grounded_n += 1.0
        rise = False
        if c:
            if not was:  # a touchdown only after a real flight (module doc)
                rise = off_steps[i, k] >= min_flight_steps or swing_top_z[i, k] - liftoff_z[i, k] >= min_lift_m
            liftoff_z[i, k] = fz  # the last grounded height: where the next swing lifts off
            off_steps[i, k] = 0
        else:
            if was:
                swing_top_z[i, k] = fz
            swing_top_z[i, k] = wp.max(swing_top_z[i, k], fz)
            off_steps[i, k] = off_steps[i, k] + 1
        ptr = pointer[i, k]
        if ptr == 0:
            ptr = _next_rising(plan_contacts, i, k, 1, num_phases)
        matched = False
        if ptr < num_phases:
            t_td = plan_end[i, ptr - 1]
            rel = t_td - plan_t0[i]
            counted = counts and rel >= skip_s and rel <= episode_length_s - window_s
            if tp > t_td + window_s:  # the window closed without a touchdown
                if rel >= skip_s:
                    reward -= 1.0
                if counted:
                    planned += 1.0
                    misses += 1.0
                ptr = _next_rising(plan_contacts, i, k, ptr + 1, num_phases)
        if ptr < num_phases and rise:
            t_td = plan_end[i, ptr - 1]
            rel = t_td - plan_t0[i]
            counted = counts and rel >= skip_s and rel <= episode_length_s - window_s
            if wp.abs(tp - t_td) <= window_s:
                matched = True
                fx = st[i, col_feet + 3 * k] - plan_footholds[i, 12 * ptr + 3 * k]
                fy = st[i, col_feet + 3 * k + 1] - plan_footholds[i, 12 * ptr + 3 * k + 1]
                err = wp.sqrt(fx * fx + fy * fy)
                if rel >= skip_s:
                    reward += wp.exp(-(err / radius_m) * (err / radius_m))
                if counted:
                    planned += 1.0
                    if err <= radius_m:
                        hits += 1.0
                    wp.atomic_add(totals, T_ERROR_SUM, wp.float64(err))
                    b = wp.min(int(err / _BIN_M), _BINS)
                    wp.atomic_add(error_hist, b, wp.float64(1.0))
                    if swing_top_z[i, k] > -1.0e29:
                        top = swing_top_z[i, k] - wp.max(liftoff_z[i, k], fz)
                        wp.atomic_add(totals, T_CLEARANCE_SUM, wp.float64(top))
                        wp.atomic_add(totals, T_CLEARANCE_COUNT, wp.float64(1.0))
                ptr = _next_rising(plan_contacts, i, k, ptr + 1, num_phases)
        if rise and not matched and counts and past_skip:
            unplanned += 1.0
        if terminated and counts:  # the touchdowns still planned for this episode: lost
            p = ptr
            while p < num_phases:
                rel = plan_end[i, p - 1] - plan_t0[i]
                if rel >= skip_s and rel <= episode_length_s - window_s:
                    lost += 1.0
                p = _next_rising(plan_contacts, i, k, p + 1, num_phases)
        pointer[i, k] = ptr
        prev_contact[i, k] = wp.where(c, 1, 0)
    step_reward[i] = reward
    planned += lost
    misses += lost
    if counts:
        wp.atomic_add(totals, T_PLANNED, wp.float64(planned))
        wp.atomic_add(totals, T_HITS, wp.float64(hits))
        wp.atomic_add(totals, T_MISSES, wp.float64(misses))
        wp.atomic_add(totals, T_LOST_TO_FALLS, wp.float64(lost))
        wp.atomic_add(totals, T_UNPLANNED, wp.float64(unplanned))
        episode[i, 0] = episode[i, 0] + planned
        episode[i, 1] = episode[i, 1] + hits
        episode[i, 2] = episode[i, 2] + unplanned
        if past_skip:
            wp.atomic_add(totals, T_STEPS, wp.float64(1.0))
            wp.atomic_add(totals, T_ROBOT_TIME, wp.float64(dt))
            wp.atomic_add(totals, T_TILT_SUM, wp.float64(wp.acos(wp.clamp(st[i, col_rot + 8], -1.0, 1.0))))
            if grounded_n > 0.0:
                dev = st[i, col_base + 2] - grounded_z / grounded_n - stance_height_m
                wp.atomic_add(totals, T_HEIGHT_DEV_SQ_SUM, wp.float64(dev * dev))
                wp.atomic_add(totals, T_HEIGHT_COUNT, wp.float64(1.0))
            tau = float(0.0)
            for j in range(12):
                t = st[i, col_torque + j]
                tau += t * t
                wp.atomic_max(torque_peak, 0, wp.abs(t))
            wp.atomic_add(totals, T_TORQUE_SQ_SUM, wp.float64(tau / 12.0))




class TouchdownTracker:
    """The honest foothold metric of N robots (module doc); ``update`` once per env step."""

    def __init__(self, num_envs: int, device: torch.device, *, dt_s: float, episode_length_s: float,
                 window_s: float, radius_m: float, skip_s: float, stance_height_m: float,
                 min_flight_s: float = 0.02, min_lift_m: float = 0.01):
        wp.init()
        self.n = n = num_envs
        self.device = torch.device(device)
        self._wdev = wp.device_from_torch(self.device)
        self._scalars = (float(dt_s), float(episode_length_s), float(window_s), float(radius_m), float(skip_s),
                         float(stance_height_m))
        self._flight = (max(1, int(round(min_flight_s / dt_s))), float(min_lift_m))
        self._cols = _columns()
        i32 = dict(dtype=torch.int32, device=self.device)
        f32 = dict(dtype=torch.float32, device=self.device)
        self.pointer = torch.zeros(n, 4, **i32)
        self.prev_contact = torch.ones(n, 4, **i32)
        self.liftoff_z = torch.full((n, 4), 1e30, **f32)
        self.swing_top_z = torch.full((n, 4), -1e30, **f32)
        self.off_steps = torch.zeros(n, 4, **i32)
        self.episode = torch.zeros(n, len(EPISODE_COUNTERS), **f32)
        self.counting = torch.ones(n, **i32)
        self.totals = torch.zeros(len(TOTALS), dtype=torch.float64, device=self.device)
        self.error_hist = torch.zeros(ERROR_BINS + 1, dtype=torch.float64, device=self.device)
        self.torque_peak = torch.zeros(1, **f32)
        # Per robot, this step: sum over matched planned touchdowns of exp(-(error / radius)^2),
        # minus one per planned touchdown whose window closed without one (the reward's r_td).
        self.step_reward = torch.zeros(n, **f32)
        self._views = {name: wp.from_torch(getattr(self, name)) for name in
                       ("pointer", "prev_contact", "liftoff_z", "swing_top_z", "off_steps", "episode", "counting", "totals",
                        "error_hist", "torque_peak", "step_reward")}

    def reset(self, env_ids: torch.Tensor) -> None:
        """New plans for ``env_ids``: their next planned touchdown is searched afresh."""
        self.pointer[env_ids] = 0
        self.liftoff_z[env_ids] = 1e30
        self.swing_top_z[env_ids] = -1e30
        self.off_steps[env_ids] = 0
        self.episode[env_ids] = 0.0

    def rescan(self, env_ids: torch.Tensor, plan, from_phase: torch.Tensor) -> None:
        """Phases from ``from_phase`` (M,) on were rewritten (``PhasePlan.write_from``): a foot of
        ``env_ids`` whose next planned touchdown lay there (or that had none left) looks for it
        afresh from that phase; pending touchdowns before it keep their place."""
        p = plan.num_phases
        contacts = plan.contacts[env_ids]                                            # (M, P, 4)
        rising = torch.zeros_like(contacts)
        rising[:, 1:] = contacts[:, 1:] & ~contacts[:, :-1]
        phase = torch.arange(p, device=contacts.device).view(1, p, 1)
        rising &= phase >= from_phase.view(-1, 1, 1)
        first = torch.where(rising, phase, torch.full_like(phase, p)).amin(1).to(torch.int32)   # (M, 4)
        ptr = self.pointer[env_ids]
        stale = (ptr >= from_phase.view(-1, 1)) | (ptr >= p)
        self.pointer[env_ids] = torch.where(stale & (ptr != 0), first, ptr)

    def clear(self) -> None:
        """Zero the accumulated sums (not the robots' matching state)."""
        self.totals.zero_()
        self.error_hist.zero_()
        self.torque_peak.zero_()

    def update(self, state, plan, time_s: torch.Tensor, flags: torch.Tensor) -> None:
        """One step: ``state`` a RobotState with ``packed_rows``, ``plan`` the robots' PhasePlan,
        ``time_s`` (N,) their clocks after the step, ``flags`` the step kernel's (N, 4) int32 flags."""
        p = plan.num_phases
        c, v = self._cols, self._views
        dt, ep_len, window, radius, skip, height = self._scalars
        wp.launch(_touchdown_kernel, dim=self.n, device=self._wdev, inputs=[
            wp.from_torch(state.packed_rows()), c.base_pos, c.base_rot, c.feet, c.contacts, c.torque,
            wp.from_torch(plan.phase_end.contiguous()), wp.from_torch(plan.contacts.reshape(self.n, 4 * p)),
            wp.from_torch(plan.footholds.reshape(self.n, 12 * p).contiguous()), wp.from_torch(plan.t0),
            wp.from_torch(time_s.contiguous()), wp.from_torch(flags), v["counting"],
            dt, ep_len, window, radius, skip, height,
            v["pointer"], v["prev_contact"], v["liftoff_z"], v["swing_top_z"], v["off_steps"], *self._flight,
            v["totals"], v["error_hist"],
            v["episode"], v["torque_peak"], v["step_reward"]])

    def episode_shares(self, env_ids: torch.Tensor) -> torch.Tensor:
        """Share within the radius of each robot's finished episode (robots with planned touchdowns only)."""
        ep = self.episode[env_ids]
        has = ep[:, 0] > 0
        return ep[has, 1] / ep[has, 0]

    def summary(self) -> dict[str, float]:
        t = dict(zip(TOTALS, self.totals.tolist()))
        planned, matched = t["planned"], t["planned"] - t["misses"]
        minutes = t["robot_time_s"] / 60.0
        nan = float("nan")
        return {
            "planned_touchdowns": int(planned),
            "footholds_within_5cm": t["hits"] / planned if planned else nan,
            "touchdown_misses": int(t["misses"]),
            "lost_to_falls": int(t["lost_to_falls"]),
            "unplanned_touchdowns": int(t["unplanned"]),
            "unplanned_per_minute": t["unplanned"] / minutes if minutes else nan,
            "touchdown_error_mean_m": t["error_sum_m"] / matched if matched else nan,
            "touchdown_error_median_m": self._error_quantile(0.5),
            "touchdown_error_p90_m": self._error_quantile(0.9),
            "swing_clearance_m": t["clearance_sum_m"] / t["clearance_count"] if t["clearance_count"] else nan,
            "base_height_deviation_rms_m": (math.sqrt(t["height_dev_sq_sum_m2"] / t["height_count"])
                                            if t["height_count"] else nan),
            "base_tilt_mean_deg": math.degrees(t["tilt_sum_rad"] / t["steps"]) if t["steps"] else nan,
            "joint_torque_rms_nm": math.sqrt(t["torque_sq_sum_nm2"] / t["steps"]) if t["steps"] else nan,
            "joint_torque_peak_nm": float(self.torque_peak[0]),
        }

    def _error_quantile(self, q: float) -> float:
        """The q-quantile of matched touchdown errors (upper edge of its 1 mm bin; NaN if none)."""
        hist = self.error_hist
        total = float(hist.sum())
        if total == 0:
            return float("nan")
        idx = int(torch.searchsorted(torch.cumsum(hist, 0), torch.tensor(q * total, dtype=hist.dtype,
                                                                          device=hist.device)))
        return (idx + 1) * ERROR_BIN_M
