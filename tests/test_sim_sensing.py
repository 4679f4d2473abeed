"""Sensing: contacts, base collision, torques, frames, foot positions; overflow checks."""

import math

import mujoco
import numpy as np
import pytest
import torch

from deepgait_warp import frames
from deepgait_warp.robot.anymal_b import LEG_NAMES
from deepgait_warp.sim import BACKENDS, Sim, SimulationError, pd_torque

FLAT_POS = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 3.0, 0.0]])


@pytest.fixture(scope="module")
def flat():
    from deepgait_warp.terrain import load_terrain

    return load_terrain("flat_world", seed=0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_standing_reads_four_contacts_and_weight(flat, backend):
    sim = Sim(flat, 3, base_positions=FLAT_POS, base_yaws=[0.0, 1.0, -2.0], backend=backend)
    for _ in range(50):
        sim.step_control(sim.spawn_joint_pos)
    assert sim.foot_contact.all() and not sim.base_collision.any()
    weight = sim.backend.layout.total_mass_kg * 9.81
    fz = sim.foot_contact_force_w[..., 2].sum(dim=1)
    assert torch.allclose(fz, torch.full_like(fz, weight), rtol=0.03)
    assert torch.allclose(sim.foot_contact_force, sim.foot_contact_force_w.norm(dim=-1))
    assert sim.foot_pos_w.shape == (3, 4, 3)
    assert (sim.foot_pos_w[..., 2] - 0.031).abs().max() < 0.01


@pytest.mark.parametrize("backend", BACKENDS)
def test_lifted_foot_reads_no_contact(flat, backend):
    sim = Sim(flat, 2, base_positions=FLAT_POS[:2], backend=backend)
    q = sim.spawn_joint_pos.clone()
    q[0, 1] += 0.8  # LF hip flexes forward
    q[0, 2] -= 1.2  # LF knee folds: foot about 0.15 m up
    for _ in range(15):
        sim.step_control(q)
    c = sim.foot_contact
    # On three feet the centre of mass lies on the RF-LH diagonal: the robot settles on that diagonal
    # and RH may rise too (friction holds the feet where they stand instead of letting them slide).
    assert c[0].tolist()[:3] == [False, True, True]
    assert sim.foot_contact_force[0, 0] == 0.0
    assert sim.foot_pos_w[0, 0, 2] > 0.031 + 0.05
    assert c[1].all()
    assert not sim.base_collision.any()


@pytest.mark.parametrize("backend", BACKENDS)
def test_robot_on_its_back_reads_base_collision(flat, backend):
    sim = Sim(flat, 2, base_positions=FLAT_POS[:2], backend=backend)
    upside_down = torch.tensor([[0.0, 1.0, 0.0, 0.0]], dtype=torch.float64)  # 180 deg about x
    sim.reset([0], base_position=[[0.0, 0.0, 0.35]], base_quat=upside_down)
    for _ in range(100):
        sim.step_control(sim.spawn_joint_pos)
    assert sim.base_collision.tolist() == [True, False]
    assert sim.body_contact[0, 0]  # the base box itself
    assert not sim.foot_contact[0].any()


def test_torque_is_the_clipped_pd_law(flat):
    sim = Sim(flat, 3, base_positions=FLAT_POS)
    rng = np.random.default_rng(0)
    q = sim.spawn_joint_pos + torch.as_tensor(rng.uniform(-0.1, 0.1, (3, 12)))
    qd = torch.as_tensor(rng.uniform(-2, 2, (3, 12)))
    sim.reset(None, joint_positions=q, joint_velocities=qd)
    targets = q + torch.as_tensor(rng.uniform(-0.5, 0.5, (3, 12)))
    sim.step_control(targets)  # PD targets take effect
    sim.reset(None, joint_positions=q, joint_velocities=qd)  # refresh sensors at a known state...
    sim._ctrl[:] = targets  # ...with the targets held
    sim.backend.refresh(np.arange(3), sim._ctrl)
    want = pd_torque(q, qd, targets, sim.gains)
    assert torch.allclose(sim.joint_torque, want, atol=1e-9)
    assert (want.abs() == 80.0).any()  # some clipped


def test_frames_and_foot_positions_match_mujoco(flat):
    sim = Sim(flat, 2, base_positions=FLAT_POS[:2], base_yaws=[0.7, -1.2])
    sim.reset([1], base_lin_vel_w=[[0.5, -0.2, 0.1]], base_ang_vel_b=[[0.1, 0.2, 0.3]])
    for _ in range(5):
        sim.step_control(sim.spawn_joint_pos)
    R = sim.base_rotmat_w
    assert torch.allclose(R @ R.transpose(1, 2), torch.eye(3, dtype=R.dtype).expand(2, 3, 3), atol=1e-9)
    assert torch.allclose(frames.base_to_world(R, sim.base_lin_vel_b), sim.base_lin_vel_w, atol=1e-12)
    assert torch.allclose(frames.world_to_base(R, sim.base_ang_vel_w), sim.base_ang_vel_b, atol=1e-12)
    m = sim.backend.models[1]
    d = mujoco.MjData(m)
    d.qpos[:] = sim.backend.qpos[1].numpy()
    mujoco.mj_kinematics(m, d)
    ours = sim.foot_pos_w[1].numpy()
    for k, leg in enumerate(LEG_NAMES):
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot_centre")
        assert np.abs(d.site_xpos[sid] - ours[k]).max() < 1e-9
    assert np.allclose(d.xmat[1].reshape(3, 3), R[1].numpy(), atol=1e-9)


def test_mujoco_c_warning_raises(flat):
    sim = Sim(flat, 3, base_positions=FLAT_POS)
    sim.step_control(sim.spawn_joint_pos)
    # A warning stops MuJoCo stepping that robot (here: an invalid velocity): must raise.
    sim.reset([0], joint_velocities=torch.full((1, 12), 1e12, dtype=torch.float64))
    before = sim.backend.qpos.clone()
    with pytest.raises(SimulationError, match=r"robots \[0\]"):
        sim.step_control(sim.spawn_joint_pos)
    assert torch.equal(before, sim.backend.qpos)  # nothing half-applied
    # The per-thread warning counters are checked as well.
    sim.reset([0])
    sim.backend.datas[0].warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number = 1
    with pytest.raises(SimulationError, match="CONTACTFULL"):
        sim.backend._check_warnings()


def test_yaw_quat_rotmat():
    yaw = torch.tensor([0.0, math.pi / 2, -2.0], dtype=torch.float64)
    R = frames.quat_to_matrix(frames.yaw_to_quat(yaw))
    assert torch.allclose(R[1], torch.tensor([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=torch.float64), atol=1e-12)


def _feet_held_apart(sim, seconds=2.0):
    """Stand, then hold joint targets that put the front feet 4 cm further forward and the hind
    feet 4 cm further back than they stand: internal forces, no net push. Returns the largest
    horizontal foot drift (m) over ``seconds`` and the mean tangential/normal force ratio."""
    from deepgait_warp.robot.kinematics import inverse_kinematics

    standing = sim.spawn_joint_pos.clone()
    for _ in range(100):
        sim.step_control(standing)
    spread = sim.foot_pos_b.clone()
    spread[:, :2, 0] += 0.04
    spread[:, 2:, 0] -= 0.04
    targets, _ = inverse_kinematics(spread.float())
    targets = targets.to(standing)
    for _ in range(30):
        sim.step_control(targets)
    start = sim.foot_pos_w.clone()
    for _ in range(int(round(seconds / sim.control_dt_s))):
        sim.step_control(targets)
    drift = (sim.foot_pos_w - start)[..., :2].norm(dim=-1).max()
    force = sim.foot_contact_force_w
    return float(drift), float((force[..., :2].norm(dim=-1) / force[..., 2]).mean())


@pytest.mark.parametrize("backend", BACKENDS)
def test_loaded_feet_hold_against_internal_forces(flat, backend):
    """Elliptic cones with hard friction (the default) hold the feet under a tangential load of half
    the normal one; MuJoCo's pyramidal cones with impratio 1 let them creep until the load is gone."""
    from deepgait_warp.sim.world import SimConfig

    held = Sim(flat, 2, base_positions=FLAT_POS[:2], backend=backend)
    assert held.cfg.friction_cone == "elliptic" and held.backend.cfg.impratio == 100.0
    drift, ratio = _feet_held_apart(held)
    assert drift < 0.003 and ratio > 0.3, (drift, ratio)
    soft = Sim(flat, 2, base_positions=FLAT_POS[:2], backend=backend,
               config=SimConfig(backend=backend).with_friction_cone("pyramidal"))
    assert soft.cfg.impratio == 1.0
    soft_drift, soft_ratio = _feet_held_apart(soft)
    assert soft_drift > 3 * drift and soft_ratio < 0.05, (soft_drift, soft_ratio)


def test_a_contact_model_comes_with_its_impratio():
    from deepgait_warp.errors import UserInputError
    from deepgait_warp.sim.world import SimConfig

    soft = SimConfig().with_friction_cone("pyramidal")
    assert (soft.friction_cone, soft.impratio) == ("pyramidal", 1.0)
    assert (soft.with_friction_cone("elliptic").friction_cone, soft.with_friction_cone("elliptic").impratio) == ("elliptic", 100.0)
    with pytest.raises(UserInputError, match="friction cone 'square'"):
        SimConfig().with_friction_cone("square")
