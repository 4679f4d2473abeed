"""Observation terms, reward signs and terminations of the GC MDP on hand-made states."""

import math

import pytest
import torch

from deepgait_warp.controller.config import ObsScaleConfig, RewardConfig, TerminationConfig
from deepgait_warp.controller.observations import (OBS_DIM, OBS_LAYOUT, RobotState, build_observation,
                                                   foothold_errors_b, gravity_axis_b, height_above_stance,
                                                   obs_slices)
from deepgait_warp.controller.rewards import STEP_TERMS, reach_flags, reward_terms, tilt_angle, total_reward
from deepgait_warp.controller.terminations import terminations

FEET_B = torch.tensor([[0.45, 0.25, -0.45], [0.45, -0.25, -0.45], [-0.45, 0.25, -0.45], [-0.45, -0.25, -0.45]])


def rot_x(a: float) -> torch.Tensor:
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_z(a: float) -> torch.Tensor:
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def make_state(n: int = 2, rot: torch.Tensor | None = None, base_z: float = 0.48) -> RobotState:
    rot = torch.eye(3) if rot is None else rot
    base = torch.tensor([0.3, -0.2, base_z])
    feet = base + FEET_B @ rot.T
    return RobotState(
        base_pos_w=base.expand(n, 3).clone(), base_rot_w=rot.expand(n, 3, 3).clone(),
        lin_vel_b=torch.zeros(n, 3), ang_vel_b=torch.zeros(n, 3),
        joint_pos=torch.zeros(n, 12), joint_vel=torch.zeros(n, 12),
        feet_w=feet.expand(n, 4, 3).clone(), contacts=torch.ones(n, 4, dtype=torch.bool),
        joint_torque=torch.zeros(n, 12), base_collision=torch.zeros(n, dtype=torch.bool))


# ----------------------------------------------------------------------------- observations
def test_layout_is_eq3_with_67_values():
    names = [name for name, _ in OBS_LAYOUT]
    assert names == ["foothold_error_b", "target_contacts", "gravity_axis_b", "height_above_stance", "lin_vel_b",
                     "ang_vel_b", "contacts", "joint_pos", "joint_vel", "prev_targets", "phase"]
    assert OBS_DIM == 67 and obs_slices()["phase"] == slice(66, 67)


def test_foot_on_target_reads_zero_error():
    s = make_state(rot=rot_z(0.7))
    assert torch.allclose(foothold_errors_b(s, s.feet_w.clone()), torch.zeros(2, 4, 3), atol=1e-6)


def test_foothold_error_is_in_base_frame():
    s = make_state(rot=rot_z(math.pi / 2))  # base x points along world y
    targets = s.feet_w.clone()
    targets[:, 0, 1] += 0.1                  # LF target 10 cm along world +y = base +x
    err = foothold_errors_b(s, targets)
    assert torch.allclose(err[:, 0], torch.tensor([0.1, 0.0, 0.0]).expand(2, 3), atol=1e-6)
    assert torch.allclose(err[:, 1:], torch.zeros(2, 3, 3), atol=1e-6)


def test_gravity_axis_of_upright_and_tilted_base():
    assert torch.allclose(gravity_axis_b(torch.eye(3).expand(1, 3, 3)), torch.tensor([[0.0, 0.0, 1.0]]))
    a = 0.3  # rolled by +0.3 rad about x: world z in base coords is (0, sin a, cos a)
    g = gravity_axis_b(rot_x(a).expand(1, 3, 3))
    assert torch.allclose(g, torch.tensor([[0.0, math.sin(a), math.cos(a)]]), atol=1e-6)


def test_height_above_lowest_stance_foot():
    s = make_state(n=1, base_z=0.5)
    s.feet_w[0, :, 2] = torch.tensor([0.05, 0.10, 0.02, 0.20])
    s.contacts[0] = torch.tensor([True, True, False, True])   # the lowest foot (LH) swings
    assert height_above_stance(s).item() == pytest.approx(0.45)
    s.contacts[0] = False                                      # nothing grounded: lowest of all
    assert height_above_stance(s).item() == pytest.approx(0.48)


def test_build_observation_places_each_term():
    s = make_state(n=3)
    s.joint_pos[:] = 0.1
    s.joint_vel[:] = 2.0
    s.lin_vel_b[:] = torch.tensor([0.5, 0.0, -0.1])
    default = torch.full((12,), 0.05)
    tc = torch.tensor([True, False, True, True]).expand(3, 4)
    eta = torch.tensor([0.0, 0.5, 1.0])
    prev = torch.full((3, 12), 0.25)
    scale = ObsScaleConfig()
    obs = build_observation(s, s.feet_w, tc, eta, prev, default, scale)
    sl = obs_slices()
    assert obs.shape == (3, OBS_DIM)
    assert torch.allclose(obs[:, sl["foothold_error_b"]], torch.zeros(3, 12), atol=1e-6)
    assert torch.equal(obs[:, sl["target_contacts"]], tc.float())
    assert torch.allclose(obs[:, sl["gravity_axis_b"]], torch.tensor([0.0, 0.0, 1.0]).expand(3, 3))
    assert torch.allclose(obs[:, sl["height_above_stance"]], torch.full((3, 1), 0.45), atol=1e-6)
    assert torch.allclose(obs[:, sl["lin_vel_b"]], s.lin_vel_b * scale.lin_vel)
    assert torch.allclose(obs[:, sl["joint_pos"]], torch.full((3, 12), 0.05))
    assert torch.allclose(obs[:, sl["joint_vel"]], torch.full((3, 12), 2.0 * scale.joint_vel))
    assert torch.allclose(obs[:, sl["prev_targets"]], torch.full((3, 12), 0.20))
    assert torch.allclose(obs[:, sl["phase"]].squeeze(1), eta)


# ----------------------------------------------------------------------------- rewards
def _terms(state, targets=None, target_contacts=None, foot_vel=None, count=None, cfg=None):
    n = state.base_pos_w.shape[0]
    return reward_terms(state, state.feet_w.clone() if targets is None else targets,
                        torch.ones(n, 4, dtype=torch.bool) if target_contacts is None else target_contacts,
                        torch.zeros(n, 4, 3) if foot_vel is None else foot_vel,
                        torch.full((n, 4), 10) if count is None else count, cfg or RewardConfig())


def test_perfect_tracking_state_gets_max_foothold_and_contact_reward_and_no_penalty():
    cfg = RewardConfig()
    t = _terms(make_state())
    assert t["r_e"] == pytest.approx(torch.full((2,), cfg.w_e))
    assert t["r_tc"] == pytest.approx(torch.full((2,), 4 * cfg.w_tc))
    for k in ("r_sw", "r_sl", "r_t", "r_v", "r_a"):
        assert torch.all(t[k] == 0), k
    assert set(t) == set(STEP_TERMS)
    assert total_reward(t, cfg) == pytest.approx(torch.full((2,), cfg.scale * (cfg.w_e + 4 * cfg.w_tc)))


def test_foothold_reward_falls_with_error_and_b_k_uses_the_5cm_cylinder():
    s = make_state(n=1)
    near, far = s.feet_w.clone(), s.feet_w.clone()
    near[0, 0, 0] += 0.04
    far[0, 0, 0] += 0.30
    r0, r1, r2 = (_terms(s, targets=x)["r_e"].item() for x in (s.feet_w, near, far))
    assert r0 > r1 > r2 > 0
    err = torch.tensor([[[0.049, 0.0, 0.0], [0.036, 0.036, 0.0], [0.0, 0.0, 0.06], [0.051, 0.0, 0.0]]])
    assert reach_flags(err, RewardConfig()).tolist() == [[True, False, False, False]]


def test_contact_mismatch_is_penalised():
    s = make_state(n=1)
    wrong = torch.tensor([[False, True, True, True]])
    assert _terms(s, target_contacts=wrong)["r_tc"].item() == pytest.approx(2 * RewardConfig().w_tc)
    assert _terms(s, target_contacts=torch.zeros(1, 4, dtype=torch.bool))["r_tc"].item() < 0


def test_swing_velocity_penalty_applies_to_swing_feet_only():
    s = make_state(n=1)
    v = torch.zeros(1, 4, 3)
    v[0, 0] = torch.tensor([1.0, 0.0, 0.5])
    assert _terms(s, foot_vel=v)["r_sw"].item() == 0          # foot 0 grounded
    s.contacts[0, 0] = False
    assert _terms(s, foot_vel=v)["r_sw"].item() == pytest.approx(-RewardConfig().w_sw * 1.25)


def test_slip_penalty_needs_settled_contact():
    s = make_state(n=1)
    v = torch.zeros(1, 4, 3)
    v[0, 2] = torch.tensor([0.3, 0.4, 0.0])
    settled = _terms(s, foot_vel=v, count=torch.full((1, 4), 5))["r_sl"].item()
    assert settled == pytest.approx(-RewardConfig().w_sl * 0.5)
    assert _terms(s, foot_vel=v, count=torch.full((1, 4), 1))["r_sl"].item() == 0  # just touched down


def test_torque_velocity_and_attitude_penalties_are_negative():
    s = make_state(n=1, rot=rot_x(0.2))
    s.joint_torque[:] = 10.0
    s.lin_vel_b[:] = torch.tensor([0.5, 0.0, 0.3])  # forward speed is free, vertical is not
    s.ang_vel_b[:] = torch.tensor([0.2, 0.1, 1.0])  # yaw rate is free
    t = _terms(s)
    assert t["r_t"].item() == pytest.approx(-0.001 * math.sqrt(12 * 100.0))
    assert t["r_v"].item() < 0 and t["r_a"].item() == pytest.approx(-0.2 * 0.2, rel=1e-4)
    s.lin_vel_b[:] = torch.tensor([0.5, 0.3, 0.0])
    s.ang_vel_b[:] = torch.tensor([0.0, 0.0, 1.0])
    assert _terms(s)["r_v"].item() == 0
    assert tilt_angle(rot_x(0.2).expand(1, 3, 3)).item() == pytest.approx(0.2, rel=1e-4)


# ----------------------------------------------------------------------------- terminations
def test_attitude_termination_beyond_60_degrees():
    cfg = TerminationConfig()
    length = torch.zeros(1, dtype=torch.long)
    for angle, expected in ((0.0, False), (math.radians(59), False), (math.radians(61), True), (math.pi, True)):
        flags = terminations(make_state(n=1, rot=rot_x(angle)), length, 100, cfg)
        assert bool(flags["attitude"]) is expected and bool(flags["terminated"]) is expected, angle


def test_body_contact_termination():
    s = make_state(n=3)
    s.base_collision[1] = True
    flags = terminations(s, torch.zeros(3, dtype=torch.long), 100, TerminationConfig())
    assert flags["contact"].tolist() == [False, True, False]
    assert flags["done"].tolist() == [False, True, False]


def test_time_out_is_a_truncation_not_a_failure():
    s = make_state(n=3)
    s.base_collision[2] = True
    flags = terminations(s, torch.tensor([99, 100, 100]), 100, TerminationConfig())
    assert flags["time_out"].tolist() == [False, True, False]   # a failing robot is not a time-out
    assert flags["terminated"].tolist() == [False, False, True]
    assert flags["done"].tolist() == [False, True, True]
