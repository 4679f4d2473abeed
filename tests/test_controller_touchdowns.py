"""The honest foothold metric (controller/touchdowns.py) on scripted contact sequences."""

import math

import pytest
import torch

from deepgait_warp.controller.observations import RobotState
from deepgait_warp.controller.phase_plan import PhasePlan
from deepgait_warp.controller.touchdowns import TouchdownTracker

DT = 0.01
EPISODE_S = 5.0
FEET = torch.tensor([[0.45, 0.25, 0.0], [0.45, -0.25, 0.0], [-0.45, 0.25, 0.0], [-0.45, -0.25, 0.0]])
# Foot 0 swings twice: phases (all down 1.0 s, LF up 0.5 s, all down 1.0 s, LF up 0.5 s, all down):
# planned touchdowns of LF at t = 1.5 s on (0.55, 0.25) and at t = 3.0 s on (0.65, 0.25).
TOUCHDOWN_1, TOUCHDOWN_2 = (1.5, (0.55, 0.25)), (3.0, (0.65, 0.25))


def _plan(n: int) -> PhasePlan:
    contacts = torch.ones(n, 5, 4, dtype=torch.bool)
    contacts[:, 1, 0] = contacts[:, 3, 0] = False
    footholds = FEET.expand(n, 5, 4, 3).clone()
    footholds[:, 2:4, 0, :2] = torch.tensor(TOUCHDOWN_1[1])
    footholds[:, 4, 0, :2] = torch.tensor(TOUCHDOWN_2[1])
    durations = torch.tensor([1.0, 0.5, 1.0, 0.5, 10.0]).expand(n, 5).clone()
    return PhasePlan.build(footholds, contacts, durations)


def _state(feet_xy0: torch.Tensor, lf_contact: torch.Tensor, lf_height=None) -> RobotState:
    """LF at xy, 5 cm up when off the ground (or at ``lf_height``); the other feet grounded."""
    n = feet_xy0.shape[0]
    feet = FEET.expand(n, 4, 3).clone()
    feet[:, 0, :2] = feet_xy0
    feet[:, 0, 2] = torch.where(lf_contact, 0.0, 0.05) if lf_height is None else lf_height
    contacts = torch.ones(n, 4, dtype=torch.bool)
    contacts[:, 0] = lf_contact
    base = torch.tensor([0.0, 0.0, 0.5]).expand(n, 3).clone()
    torque = torch.full((n, 12), 10.0)
    return RobotState(base, torch.eye(3).expand(n, 3, 3).clone(), torch.zeros(n, 3), torch.zeros(n, 3),
                      torch.zeros(n, 12), torch.zeros(n, 12), feet, contacts, torque, torch.zeros(n, dtype=torch.bool))


def _tracker(n: int) -> TouchdownTracker:
    return TouchdownTracker(n, torch.device("cpu"), dt_s=DT, episode_length_s=EPISODE_S, window_s=0.1,
                            radius_m=0.05, skip_s=0.3, stance_height_m=0.5)


def _run(scripts, fall_at_s=None):
    """scripts: per robot, a function t -> (LF contact, LF xy[, LF height]); fall_at_s: per robot or None."""
    n = len(scripts)
    tracker, plan = _tracker(n), _plan(n)
    tracker.reward_sum = torch.zeros(n)
    for step in range(1, int(round(EPISODE_S / DT))):
        t = step * DT
        out = [s(t) for s in scripts]
        contact, xy = [o[0] for o in out], [o[1] for o in out]
        height = torch.tensor([o[2] if len(o) > 2 else (0.0 if o[0] else 0.05) for o in out])
        state = _state(torch.tensor(xy, dtype=torch.float32), torch.tensor(contact), height)
        flags = torch.zeros(n, 4, dtype=torch.int32)
        for i, fall in enumerate(fall_at_s or [None] * n):
            if fall is not None and abs(t - fall) < DT / 2:
                flags[i, 3] = 1
        tracker.update(state, plan, torch.full((n,), t), flags)
        tracker.reward_sum += tracker.step_reward
        for i in flags[:, 3].nonzero().flatten().tolist():
            tracker.counting[i] = 0  # what evaluation does after a robot's episode ended
    return tracker


def _walk(landings, offsets=((0.0, 0.0), (0.0, 0.0)), extra_off=()):
    """LF off the ground from each liftoff to its landing time, landing at the planned foothold + offset."""
    def script(t):
        xy = FEET[0, :2].tolist()
        contact = True
        for (lift, land), (target_t, target_xy), off in zip(landings, (TOUCHDOWN_1, TOUCHDOWN_2), offsets):
            if t >= land:
                xy = [target_xy[0] + off[0], target_xy[1] + off[1]]
            elif t >= lift:
                contact = False
        for lo, hi in extra_off:
            if lo <= t < hi:
                contact = False
        return contact, xy
    return script


def _flicker(at_s):
    """LF stays on its first foothold; its contact flag drops for one step at each time, the foot not moving."""
    def script(t):
        off = any(abs(t - a) < DT / 2 for a in at_s)
        return (not off), FEET[0, :2].tolist(), 0.0
    return script


ON_TIME = ((1.0, 1.5), (2.5, 3.0))


def test_each_planned_touchdown_is_matched_missed_or_lost():
    scripts = [
        _walk(ON_TIME),                                            # two hits
        _walk(ON_TIME, offsets=((0.08, 0.0), (0.0, 0.01))),        # 8 cm off (matched, not within), then a hit
        lambda t: (True, FEET[0, :2].tolist()),                    # never lifts: two misses
        _walk(((1.0, 1.3), (2.5, 3.05))),                          # lands 0.2 s early: unplanned + miss; hit
        _walk(ON_TIME, extra_off=((1.55, 1.6),)),                  # double tap: hit + unplanned; hit
        _walk(ON_TIME),                                            # falls at 2.0 s: hit, then one lost
        _flicker(at_s=(1.5, 2.0, 3.0)),                            # never flies: flickers count as nothing
    ]
    tr = _run(scripts, fall_at_s=[None] * 5 + [2.0, None])
    s = tr.summary()
    assert s["planned_touchdowns"] == 14
    assert s["footholds_within_5cm"] == pytest.approx(7 / 14)
    assert (s["touchdown_misses"], s["lost_to_falls"], s["unplanned_touchdowns"]) == (6, 1, 2)
    # Matched errors: seven on target (0 or 1 cm) and one of 8 cm.
    assert s["touchdown_error_mean_m"] == pytest.approx((0.08 + 0.01) / 8, abs=1e-4)
    assert s["touchdown_error_median_m"] <= 0.002 and s["touchdown_error_p90_m"] == pytest.approx(0.08, abs=1.5e-3)
    # Swing clearance: the scripted foot is 5 cm up while off the ground.
    assert s["swing_clearance_m"] == pytest.approx(0.05, abs=1e-5)
    assert s["joint_torque_rms_nm"] == pytest.approx(10.0) and s["joint_torque_peak_nm"] == pytest.approx(10.0)
    per_robot = tr.episode[:, 1] / tr.episode[:, 0]
    assert per_robot.tolist() == pytest.approx([1.0, 0.5, 0.0, 0.5, 1.0, 0.5, 0.0])
    # r_td before its weight: exp(-(error / 5 cm)^2) per matched touchdown, -1 per closed window
    # (the reward ignores the counting mask: robot 5, walking on here after its "fall", earns both).
    off = math.exp(-(0.08 / 0.05) ** 2) + math.exp(-(0.01 / 0.05) ** 2)
    assert tr.reward_sum.tolist() == pytest.approx([2.0, off, -2.0, 0.0, 2.0, 2.0, -2.0], abs=1e-4)


def test_a_robot_left_out_counts_nothing_and_standing_still_scores_zero():
    tr = _tracker(2)
    tr.counting[1] = 0
    plan = _plan(2)
    for step in range(1, 400):
        state = _state(FEET[0, :2].expand(2, 2).clone(), torch.ones(2, dtype=torch.bool))
        tr.update(state, plan, torch.full((2,), step * DT), torch.zeros(2, 4, dtype=torch.int32))
    s = tr.summary()
    assert s["planned_touchdowns"] == 2 and s["footholds_within_5cm"] == 0.0 and s["touchdown_misses"] == 2
    assert math.isnan(s["touchdown_error_median_m"])
    assert tr.episode[1].sum() == 0


def test_touchdowns_too_late_in_the_episode_or_in_the_skip_time_are_not_counted():
    tr = TouchdownTracker(1, torch.device("cpu"), dt_s=DT, episode_length_s=2.9, window_s=0.1, radius_m=0.05,
                          skip_s=1.6, stance_height_m=0.5)
    plan = _plan(1)
    script = _walk(ON_TIME)
    for step in range(1, 400):
        contact, xy = script(step * DT)
        tr.update(_state(torch.tensor([xy]), torch.tensor([contact])), plan, torch.tensor([step * DT]),
                  torch.zeros(1, 4, dtype=torch.int32))
    # t = 1.5 s lies in the skip time, t = 3.0 s after the episode's end: nothing is counted.
    assert tr.summary()["planned_touchdowns"] == 0 and tr.summary()["unplanned_touchdowns"] == 0
