"""The Newton backend (ModelBuilder scene, SolverMuJoCo on the Warp CPU device here) behind the same Sim.

Its sensors are rebuilt from the solver's contacts (``sim/backends/contact_sensors.py``), so they are
checked against the MJCF's own sensors on the MuJoCo C backend, robot by robot.
"""

import json

import numpy as np
import pytest
import torch

from deepgait_warp.robot.anymal_b import ANYMAL_B
from deepgait_warp.sim import Sim, SimConfig, SimulationError

import newton  # noqa: F401 - a dependency: its absence is a failure, not a skip

LEGS_MASS = ANYMAL_B.total_mass_kg - ANYMAL_B.base.mass_kg


@pytest.fixture(scope="module")
def stairs():
    from deepgait_warp.terrain import load_terrain

    return load_terrain("random_stairs", seed=0)


def _pair(terrain, n, seed, **kw):
    return Sim(terrain, n, backend="newton", seed=seed, **kw), Sim(terrain, n, backend="mujoco_c", seed=seed, **kw)


def test_newton_matches_mujoco_c_state_and_sensors(stairs):
    nt, mc = _pair(stairs, 4, seed=1)
    assert nt.dtype == torch.float32 and nt.backend.layout.nsensordata == mc.backend.layout.nsensordata
    gen = torch.Generator().manual_seed(0)
    for _ in range(40):
        targets = mc.spawn_joint_pos + 0.05 * torch.randn(4, 12, generator=gen, dtype=torch.float64)
        nt.step_control(targets)
        mc.step_control(targets)
    assert (nt.base_pos_w.double() - mc.base_pos_w).abs().max() < 2e-3
    assert (nt.joint_pos.double() - mc.joint_pos).abs().max() < 2e-2
    assert torch.equal(nt.foot_contact, mc.foot_contact) and nt.foot_contact.any()
    assert (nt.foot_contact_force_w.double() - mc.foot_contact_force_w).abs().max() < 5.0  # N, of ~75 N per foot
    assert (nt.joint_torque.double() - mc.joint_torque).abs().max() < 2.0  # N m
    assert (nt.foot_penetration_m.double() - mc.foot_penetration_m).abs().max() < 1e-3


def test_newton_mass_and_shank_per_robot(stairs):
    nt, mc = _pair(stairs, 3, seed=2)
    for sim in (nt, mc):
        sim.reset([1], base_mass_kg=[25.0], shank_length_m=[0.38])
        for _ in range(60):
            sim.step_control(sim.spawn_joint_pos)
    import warp as wp

    mass = wp.to_torch(nt.backend.solver.mjw_model.body_mass).sum(dim=1)
    assert float(mass[1]) == pytest.approx(25.0 + LEGS_MASS, abs=1e-3)
    assert float(mass[0]) == pytest.approx(ANYMAL_B.total_mass_kg, abs=1e-3)
    # The longer shank stands the robot higher, as on MuJoCo C.
    assert (nt.base_pos_w.double() - mc.base_pos_w).abs().max() < 3e-3
    fz = nt.foot_contact_force_w[1, :, 2].sum()
    assert float(fz) == pytest.approx((25.0 + LEGS_MASS) * 9.81, rel=0.05)


def test_newton_contact_overflow_raises():
    from deepgait_warp.terrain import load_terrain

    cfg = SimConfig(backend="newton", nconmax_per_world=3, njmax_per_world=64)
    sim = Sim(load_terrain("flat_world", seed=0), 2, config=cfg, base_positions=np.array([[0.0, 0, 0], [3.0, 0, 0]]))
    with pytest.raises(SimulationError, match="overflow"):
        for _ in range(50):
            sim.step_control(sim.spawn_joint_pos)


def test_newton_is_the_cuda_default_and_mujoco_c_stays_on_cpu():
    from deepgait_warp.controller.config import default_config, with_device
    from deepgait_warp.errors import UserInputError
    from deepgait_warp.sim.backends import default_backend

    assert default_backend(None) == default_backend("cpu") == "mujoco_c"
    assert default_backend("cuda") == default_backend("cuda:1") == "newton"
    assert with_device(default_config(), "cuda").sim.backend == "newton"
    warp_cfg = default_config(sim={"backend": "mujoco_warp"})
    assert with_device(warp_cfg, "cuda").sim.backend == "mujoco_warp"  # a named engine that runs there stays
    from deepgait_warp.config import validate

    with pytest.raises(UserInputError, match="runs on 'cpu' only; use backend 'newton'"):
        validate(SimConfig(backend="mujoco_c", device="cuda"), "sim")


def test_sim_stand_cli_on_newton(capsys):
    from deepgait_warp.cli import main

    assert main(["sim", "stand", "--backend", "newton", "--terrain", "temple_ascent", "--num-envs", "8",
                 "--seconds", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["backend"] == "newton" and out["num_fallen"] == 0
    assert out["max_foot_penetration_m"] < 0.01
    assert out["base_height_min_m"] > out["stance_height_min_m"] - 0.03


def test_bench_sim_all_backends(capsys):
    from deepgait_warp.cli import main
    from deepgait_warp.sim import BACKENDS

    assert main(["bench", "sim", "--backend", "all", "--num-envs", "2", "--steps", "40", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [row["backend"] for row in out["backends"]] == list(BACKENDS)
    for row in out["backends"]:
        assert row["robot_steps_per_s"] > 0 and row["raw_mujoco_c_steps_per_s"] > 0
        assert row["ratio_vs_raw"] == pytest.approx(row["robot_steps_per_s"] / row["raw_mujoco_c_steps_per_s"])
    assert main(["bench", "sim", "--backend", "all", "--device", "cpu", "--num-envs", "0", "--steps", "4"]) == 2


def test_newton_backend_refuses_a_scene_whose_robot_collides_with_itself():
    from deepgait_warp.sim.backends.newton_mujoco import _model_maps
    from deepgait_warp.sim.world import ModelCache, ModelLayout
    from deepgait_warp.terrain import load_terrain

    cfg = SimConfig()
    m = ModelCache(load_terrain("flat_world", seed=0), cfg).get(cfg.base_mass_kg, cfg.shank_length_m)
    layout = ModelLayout.of(m)
    _model_maps(m, layout)  # the MJCF's own filter: robot geoms never collide with each other
    m.geom_conaffinity[m.geom_bodyid > 0] = 1
    with pytest.raises(RuntimeError, match="self-collision"):
        _model_maps(m, layout)
