"""Every physics engine implements the typed ``PhysicsBackend`` protocol, layout included; the
controller's physics implements ``ControllerPhysics``; the env refuses what does not."""

import pytest
import torch

from deepgait_warp.sim import Sim
from deepgait_warp.sim.backends import BACKENDS, REGISTRY, make_backend
from deepgait_warp.sim.backends.base import PhysicsBackend
from deepgait_warp.sim.world import ModelLayout


@pytest.mark.parametrize("name", BACKENDS)
def test_every_registered_engine_implements_the_protocol(name):
    sim = Sim("flat_world", num_envs=2, backend=name, device="cpu", seed=0)
    engine = sim.backend
    assert isinstance(engine, PhysicsBackend) and engine.name == name
    assert isinstance(engine.layout, ModelLayout)
    assert engine.qpos.shape == (2, engine.layout.nq) and engine.qvel.shape == (2, engine.layout.nv)
    assert engine.sensordata.shape == (2, engine.layout.nsensordata)
    sim.step_control(sim.default_joint_pos)
    assert engine.last_core_s > 0.0
    sim.close()


def test_registry_names_the_engines_and_rejects_others():
    assert set(REGISTRY) == set(BACKENDS) and "mujoco_c" in BACKENDS
    from deepgait_warp.errors import UserInputError

    with pytest.raises(UserInputError, match="expected one of mujoco_c"):
        make_backend("bullet", None, None, 1)


def test_controller_physics_protocol():
    from deepgait_warp.controller.config import ControllerEnvConfig
    from deepgait_warp.controller.env import ControllerEnv, make_physics
    from deepgait_warp.controller.physics import ControllerPhysics

    physics = make_physics(ControllerEnvConfig(num_envs=2))
    assert isinstance(physics, ControllerPhysics)

    class NoState:
        num_envs, device, foot_point_height_m = 2, torch.device("cpu"), 0.0
        default_joint_pos = torch.zeros(12)

        def step_control(self, q):
            pass

        def reset(self, *a, **k):
            pass

    with pytest.raises(TypeError, match="does not implement ControllerPhysics"):
        ControllerEnv(ControllerEnvConfig(num_envs=2), physics=NoState())
