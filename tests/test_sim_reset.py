"""Per-robot resets and model parameters (base mass, shank length); the subset reset on every backend."""

import mujoco
import numpy as np
import pytest
import torch

from deepgait_warp.robot.anymal_b import ANYMAL_B
from deepgait_warp.robot.kinematics import forward_kinematics
from deepgait_warp.sim import BACKENDS, Sim

LEGS_MASS = ANYMAL_B.total_mass_kg - ANYMAL_B.base.mass_kg


@pytest.fixture(scope="module")
def stairs():
    from deepgait_warp.terrain import load_terrain

    return load_terrain("random_stairs", seed=0)


def _state(sim):
    return sim.backend.qpos.clone(), sim.backend.qvel.clone(), sim.backend.sensordata.clone()


@pytest.mark.parametrize("backend", BACKENDS)
def test_reset_subset_leaves_others_bitwise_unchanged(stairs, backend):
    a = Sim(stairs, 6, seed=3, backend=backend)
    b = Sim(stairs, 6, seed=3, backend=backend)
    rng = np.random.default_rng(0)
    for _ in range(20):
        t = a.spawn_joint_pos + torch.as_tensor(rng.uniform(-0.2, 0.2, (6, 12)), dtype=a.dtype)
        a.step_control(t)
        b.step_control(t)
    before = _state(a)
    ids = [1, 4]
    a.reset(ids, base_position=a.spawn_pos_w[ids] + torch.tensor([0.0, 0.0, 0.1], dtype=a.dtype),
            base_yaw=[0.3, -0.3], base_mass_kg=[20.0, 14.0], shank_length_m=[0.31, 0.36])
    after = _state(a)
    others = [0, 2, 3, 5]
    for x, y in zip(before, after):
        assert torch.equal(x[others], y[others])
    assert not torch.equal(before[0][ids], after[0][ids])
    for _ in range(20):
        t = a.spawn_joint_pos + torch.as_tensor(rng.uniform(-0.2, 0.2, (6, 12)), dtype=a.dtype)
        a.step_control(t)
        b.step_control(t)
    for x, y in zip(_state(a), _state(b)):
        assert torch.equal(x[others], y[others])  # bitwise: the reset did not perturb the others


def test_reset_sets_pose_and_joint_state(stairs):
    sim = Sim(stairs, 3)
    q = sim.spawn_joint_pos[:1] + 0.05
    sim.reset([2], base_position=[[1.0, 2.0, 3.0]], base_yaw=[0.5], joint_positions=q,
              joint_velocities=torch.ones(1, 12))
    assert sim.base_pos_w[2].tolist() == [1.0, 2.0, 3.0]
    assert torch.allclose(sim.base_quat_w[2], torch.tensor([np.cos(0.25), 0, 0, np.sin(0.25)], dtype=torch.float64))
    assert torch.equal(sim.joint_pos[2], q[0]) and torch.equal(sim.joint_targets[2], q[0])
    assert torch.equal(sim.joint_vel[2], torch.ones(12, dtype=torch.float64))
    mask = torch.tensor([True, False, True])
    sim.reset(mask)
    assert torch.equal(sim.base_pos_w[2], sim.spawn_pos_w[2])


def test_mass_and_shank_variation_change_the_model(stairs):
    sim = Sim(stairs, 3)
    sim.set_robot_params([1], base_mass_kg=[22.5])
    sim.reset([2], shank_length_m=[0.40])
    m0, m1, m2 = (sim.backend.model_of(i) for i in range(3))
    assert m0.body_mass.sum() == pytest.approx(ANYMAL_B.total_mass_kg, abs=1e-4)
    assert m1.body_mass.sum() == pytest.approx(22.5 + LEGS_MASS, abs=1e-4)
    assert m2.body_mass.sum() == pytest.approx(ANYMAL_B.total_mass_kg, abs=1e-4)
    for i, L in [(0, ANYMAL_B.shank_length_m), (2, 0.40)]:
        m = sim.backend.model_of(i)
        d = mujoco.MjData(m)
        d.qpos[:] = 0.0
        d.qpos[3] = 1.0
        mujoco.mj_kinematics(m, d)
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "LF_FOOT")
        assert d.site_xpos[sid][2] == pytest.approx(-0.25 - 0.32125 * L / ANYMAL_B.shank_length_m, abs=1e-7)
    assert sim.shank_length_m.tolist() == pytest.approx([ANYMAL_B.shank_length_m, ANYMAL_B.shank_length_m, 0.40])
    z = forward_kinematics(torch.zeros(3, 12, dtype=torch.float64), sim.shank_length_m, point="frame")[:, 0, 2]
    assert z[2] < z[0] - 0.05
    # The heavier robot carries more weight on its feet.
    sim.reset([0, 1])
    fz = 0.0
    for i in range(150):
        sim.step_control(sim.spawn_joint_pos)
        if i >= 50:
            fz = fz + sim.foot_contact_force_w[..., 2].sum(dim=1) / 100
    assert float(fz[1] - fz[0]) == pytest.approx((22.5 - ANYMAL_B.base.mass_kg) * 9.81, rel=0.05)


def test_constructor_mass_and_shank(stairs):
    sim = Sim(stairs, 2, base_mass_kg=[18.0, 24.0], shank_length_m=[0.33, 0.35])
    assert sim.backend.model_of(1).body_mass.sum() == pytest.approx(24.0 + LEGS_MASS, abs=1e-4)
    for _ in range(50):
        sim.step_control(sim.spawn_joint_pos)
    assert sim.foot_contact.all() and not sim.base_collision.any()
