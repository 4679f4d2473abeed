"""The MuJoCo Warp backend (Warp CPU device here; CUDA when present) behind the same Sim API."""

import numpy as np
import pytest
import torch

from deepgait_warp.robot.anymal_b import ANYMAL_B
from deepgait_warp.sim import Sim, SimConfig, SimulationError

import mujoco_warp  # noqa: F401 - a dependency: its absence is a failure, not a skip

LEGS_MASS = ANYMAL_B.total_mass_kg - ANYMAL_B.base.mass_kg


@pytest.fixture(scope="module")
def stairs():
    from deepgait_warp.terrain import load_terrain

    return load_terrain("random_stairs", seed=0)


@pytest.fixture(scope="module")
def warp_sim(stairs):
    return Sim(stairs, 4, backend="mujoco_warp", seed=1)


def test_warp_stands_like_mujoco_c(stairs, warp_sim):
    w = warp_sim
    c = Sim(stairs, 4, backend="mujoco_c", seed=1)
    assert torch.allclose(w.spawn_pos_w.double(), c.spawn_pos_w, atol=1e-6)
    for _ in range(60):
        w.step_control(w.spawn_joint_pos)
        c.step_control(c.spawn_joint_pos)
    assert w.dtype == torch.float32 and w.base_pos_w.shape == (4, 3)
    assert w.foot_contact.all() and not w.base_collision.any()
    target = c.spawn_pos_w[:, 2] - 0.005  # the stance height terrain_stance chose (5 mm spawn clearance)
    assert (w.base_pos_w[:, 2].double() - target).abs().max() < 0.03
    assert (w.base_pos_w.double() - c.base_pos_w).abs().max() < 5e-3
    assert (w.foot_penetration_m < 0.01).all()
    w.reset()


def test_warp_reset_subset_and_params(warp_sim):
    w = warp_sim
    w.reset()
    for _ in range(5):
        w.step_control(w.spawn_joint_pos)
    q0, v0 = w.backend.qpos.clone(), w.backend.qvel.clone()
    w.reset([2], base_yaw=[0.4], base_mass_kg=[25.0], shank_length_m=[0.38])
    others = [0, 1, 3]
    assert torch.equal(q0[others], w.backend.qpos[others]) and torch.equal(v0[others], w.backend.qvel[others])
    mass = __import__("warp").to_torch(w.backend.m.body_mass)
    assert mass.shape[0] == 4
    assert float(mass[2].sum()) == pytest.approx(25.0 + LEGS_MASS, abs=1e-3)
    assert float(mass[0].sum()) == pytest.approx(ANYMAL_B.total_mass_kg, abs=1e-3)
    assert "geom_pos" in w.backend.varying and "body_pos" in w.backend.varying
    for _ in range(30):
        w.step_control(w.spawn_joint_pos)
    assert torch.isfinite(w.backend.qpos).all()
    w.reset()


def test_warp_contact_overflow_raises():
    from deepgait_warp.terrain import load_terrain

    flat = load_terrain("flat_world", seed=0)
    # Two standing robots make 8 foot contacts; a buffer of 3 per world (6 in all) overflows.
    cfg = SimConfig(backend="mujoco_warp", nconmax_per_world=3, njmax_per_world=64)
    sim = Sim(flat, 2, config=cfg, base_positions=np.array([[0.0, 0, 0], [3.0, 0, 0]]))
    with pytest.raises(SimulationError, match="overflow"):
        for _ in range(50):
            sim.step_control(sim.spawn_joint_pos)
