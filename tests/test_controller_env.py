"""ControllerEnv plumbing on a physics-free backend, and a short run on the simulation core."""

import math

import pytest
import torch

from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.env import ControllerEnv
from deepgait_warp.frames import quat_to_matrix, rpy_to_matrix, rpy_to_quat
from deepgait_warp.controller.observations import OBS_DIM, RobotState, obs_slices
from deepgait_warp.robot.anymal_b import ANYMAL_B

FEET_B = torch.tensor([[0.45, 0.25, -0.47], [0.45, -0.25, -0.47], [-0.45, 0.25, -0.47], [-0.45, -0.25, -0.47]])


class FakePhysics:
    """Kinematic stand-in: the base stays where it was reset, feet hang at FEET_B below it;
    tests poke the state tensors directly."""

    foot_point_height_m = 0.031

    def __init__(self, n: int):
        self.num_envs, self.device = n, torch.device("cpu")
        self.default_joint_pos = torch.tensor(ANYMAL_B.default_joint_positions())
        self.base_pos = torch.tensor([0.0, 0.0, 0.5]).repeat(n, 1)
        self.rot = torch.eye(3).repeat(n, 1, 1)
        self.q = self.default_joint_pos.repeat(n, 1)
        self.contacts = torch.ones(n, 4, dtype=torch.bool)
        self.collision = torch.zeros(n, dtype=torch.bool)
        self.targets = None
        self.resets: list[list[int]] = []

    def step_control(self, joint_targets):
        self.targets = joint_targets.clone()

    def read_state(self) -> RobotState:
        n = self.num_envs
        feet = self.base_pos[:, None] + torch.einsum("nij,kj->nki", self.rot, FEET_B)
        return RobotState(self.base_pos.clone(), self.rot.clone(), torch.zeros(n, 3), torch.zeros(n, 3), self.q.clone(),
                          torch.zeros(n, 12), feet, self.contacts.clone(), torch.zeros(n, 12), self.collision.clone())

    def reset(self, env_ids, base_pos, base_quat_wxyz, joint_pos, base_mass_kg=None):
        self.resets.append(env_ids.tolist())
        self.base_pos[env_ids] = base_pos
        self.rot[env_ids] = quat_to_matrix(base_quat_wxyz)
        self.q[env_ids] = joint_pos
        self.collision[env_ids] = False


def make_env(n: int = 4, **kw) -> tuple[ControllerEnv, FakePhysics]:
    cfg = ControllerEnvConfig(num_envs=n, episode_length_s=kw.pop("episode_length_s", 1.0), **kw)
    be = FakePhysics(n)
    return ControllerEnv(cfg, physics=be, seed=0), be


def test_quaternion_helpers_agree():
    q = rpy_to_quat(torch.tensor([[0.1, -0.2, 0.7]]))
    r = quat_to_matrix(q)[0]
    assert torch.allclose(r, rpy_to_matrix(torch.tensor([[0.1, -0.2, 0.7]]))[0], atol=1e-6)
    assert torch.allclose(r @ r.T, torch.eye(3), atol=1e-6)
    assert r[2, 0].item() == pytest.approx(math.sin(0.2), abs=1e-6)  # -sin(pitch) with pitch -0.2


def test_step_shapes_extras_and_action_scaling():
    env, be = make_env()
    obs = env.get_observations()
    assert obs["actor"].shape == (4, OBS_DIM) and torch.equal(obs["actor"], obs["critic"])
    a = torch.zeros(4, 12)
    a[:, 1] = 1.0
    a[:, 2] = 100.0                                   # clipped to clip_actions
    obs, rew, done, extras = env.step(a)
    assert torch.allclose(be.targets[:, 1], env.default_joint_pos[1] + env.cfg.action_scale * torch.ones(4))
    assert torch.allclose(be.targets[:, 2], env.default_joint_pos[2] + env.cfg.action_scale * env.cfg.clip_actions)
    assert rew.shape == (4,) and done.shape == (4,) and done.dtype == torch.bool
    assert extras["time_outs"].shape == (4,)
    assert all(v.dim() == 0 for v in extras["log"].values())
    sl = obs_slices()["prev_targets"]
    assert torch.allclose(obs["actor"][:, sl], be.targets - env.default_joint_pos)


def test_reset_of_failed_robots_leaves_the_others_untouched():
    env, be = make_env(n=5, episode_length_s=10.0)
    for _ in range(3):
        env.step(torch.zeros(5, 12))
    keep = [0, 1, 3, 4]
    before = {name: getattr(env, name).clone() for name in ("time_s", "episode_length_buf", "contact_count")}
    plan_before = env.plan.footholds.clone()
    base_before = be.base_pos.clone()
    be.collision[2] = True
    be.resets.clear()
    _, _, done, extras = env.step(torch.zeros(5, 12))
    assert done.tolist() == [False, False, True, False, False]
    assert be.resets == [[2]]
    assert env.episode_length_buf[2] == 0 and env.time_s[2] == 0
    assert torch.equal(env.episode_length_buf[keep], before["episode_length_buf"][keep] + 1)
    assert torch.allclose(env.time_s[keep], before["time_s"][keep] + env.dt)
    assert torch.equal(env.plan.footholds[keep], plan_before[keep])
    assert not torch.equal(env.plan.footholds[2], plan_before[2])
    assert torch.equal(be.base_pos[keep], base_before[keep])
    assert extras["episode"]["fell"].tolist() == [1.0]
    assert not extras["time_outs"].any()


def test_time_out_is_reported_and_resets():
    env2, _ = make_env(n=2, episode_length_s=0.05)
    for i in range(5):
        _, _, done, extras = env2.step(torch.zeros(2, 12))
        if i < 4:
            assert not done.any()
    assert done.all() and extras["time_outs"].all()
    assert extras["episode"]["length_s"].tolist() == pytest.approx([0.05, 0.05])
    assert (env2.episode_length_buf == 0).all()


def test_initial_plan_starts_on_the_spawned_feet():
    from deepgait_warp.controller.config import ResetConfig

    env, be = make_env(n=3, reset=ResetConfig(roll_pitch_range_rad=0.0))
    feet = be.read_state().feet_w
    _, targets, tc, eta = env.plan.query(torch.zeros(3))
    assert tc.all() and (eta == 0).all()
    assert torch.allclose(targets[..., :2], feet[..., :2], atol=1e-5)
    assert torch.allclose(targets[..., 2], torch.full((3, 4), 0.031))


def test_tracking_summary_counts_falls_per_minute():
    env, be = make_env(n=2, episode_length_s=10.0)
    env.reset_metrics()
    for i in range(50):
        if i == 10:
            be.collision[0] = True
        env.step(torch.zeros(2, 12))
    s = env.tracking_summary()
    assert s["falls"] == 1
    assert s["falls_per_minute"] == pytest.approx(1 / (100 * 0.01 / 60.0))
    assert 0.0 <= s["contact_schedule_agreement"] <= 1.0


def test_step_extras_say_why_a_robot_fell():
    """The deployment splits falls by cause from these flags (deployment/outcomes.py)."""
    env, be = make_env(n=3, episode_length_s=10.0)
    be.collision[1] = True
    be.rot[2] = rpy_to_matrix(torch.tensor([[1.2, 0.0, 0.0]]))[0]      # rolled 69 deg
    _, _, done, extras = env.step(torch.zeros(3, 12))
    assert done.tolist() == [False, True, True]
    assert extras["body_contact"].tolist() == [False, True, False]
    assert extras["tipped_over"].tolist() == [False, False, True]


def test_runs_on_the_simulation_core():
    pytest.importorskip("mujoco")
    torch.manual_seed(0)
    env = ControllerEnv(ControllerEnvConfig(num_envs=4, episode_length_s=2.0), seed=0)
    st = env.state
    assert (st.feet_w[..., 2] > 0.031).all()                 # spawned with the feet above the ground
    total = torch.zeros(4)
    for _ in range(120):
        _, rew, done, extras = env.step(torch.zeros(4, 12))
        total += rew
    assert torch.isfinite(total).all()
    # Holding the default stance does not fall over on flat ground; the feet end up grounded (a robot
    # dropped from its spawn height may rock on two feet for the first 0.6 s: friction holds its feet).
    assert env.metrics["falls"] == 0
    assert env.state.contacts.float().mean() > 0.9
