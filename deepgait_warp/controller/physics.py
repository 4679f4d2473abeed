"""The controller's physics: the interface ``ControllerEnv`` drives, and its implementation on
the project's simulation core (``deepgait_warp.sim.Sim``).

``ControllerPhysics`` is the interface (a typed protocol): N robots that take joint targets,
report their state and can be reset in any subset. ``SimPhysics`` implements it on ``Sim``
(float64 properties, world-frame spawn poses on the terrain), over whichever physics engine
(``Sim``'s *backend*: MuJoCo C on the CPU, MuJoCo Warp on CUDA) runs there. The tests drive the
env with a physics-free fake of the same protocol.

Reported foot points are the foot-sphere centres, so a resting foot reads
``foot_point_height_m`` = 0.031 m (the sphere radius) above the ground.

"Non-foot body touching the terrain" is read from ``Sim.body_contact`` without the
shin-tube geoms: the tube belongs to the foot's own body (ADAPTER) and brushes the
ground when a loaded foot sinks a little into it.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import torch

from deepgait_warp.controller.observations import PackedRobotState, RobotState
from deepgait_warp.robot.anymal_b import ANYMAL_B
from deepgait_warp.robot.kinematics import forward_kinematics
from deepgait_warp.robot.model import NON_FOOT_GEOMS
from deepgait_warp.sim.state_kernel import RobotStateReader
from deepgait_warp.sim.world import SimConfig


@runtime_checkable
class ControllerPhysics(Protocol):
    """What ``ControllerEnv`` needs of the physics.

    Attributes: ``num_envs`` (N robots), ``device`` (where the tensors live),
    ``default_joint_pos`` (12,) rad in the model's joint order, ``foot_point_height_m`` (height
    of the reported foot point above the ground when a foot rests on it).
    """

    num_envs: int
    device: torch.device
    default_joint_pos: torch.Tensor
    foot_point_height_m: float

    def step_control(self, joint_targets: torch.Tensor) -> None:
        """Hold joint position targets (N, 12) rad for one control step (the PD steps inside it)."""

    def read_state(self) -> RobotState:
        """The robots' state after the last step (``observations.RobotState`` fields)."""

    def reset(self, env_ids: torch.Tensor, base_pos: torch.Tensor, base_quat_wxyz: torch.Tensor,
              joint_pos: torch.Tensor, base_mass_kg: torch.Tensor | None = None) -> None:
        """Put robots ``env_ids`` (M,) at base positions (M, 3) m, attitudes (M, 4) wxyz and joint
        angles (M, 12) rad, at rest; the others are untouched."""


POSE_POOL = 4096


class SimPhysics(ControllerPhysics):
    """``ControllerPhysics`` on ``Sim``, plus the terrain helpers the env uses when it has them
    (``height_at``, ``sample_poses``, ``stance_feet_b``)."""

    foot_point_height_m = ANYMAL_B.foot_radius_m

    def __init__(self, terrain, num_envs: int, sim_config: SimConfig, seed: int = 0,
                 base_mass_kg: float | None = None, shank_length_m: float | None = None,
                 spawn_region: str | None = None):
        from deepgait_warp.sim import Sim

        self.sim = Sim(terrain, num_envs=num_envs, seed=seed, config=sim_config,
                       base_mass_kg=base_mass_kg, shank_length_m=shank_length_m)
        self.terrain = self.sim.terrain
        self.num_envs = self.sim.num_envs
        self.device = torch.device(self.sim.device)
        self.default_joint_pos = self.sim.default_joint_pos[0].float()
        keep = [i for i, g in enumerate(NON_FOOT_GEOMS) if not g.endswith("_tube")]
        self._state_reader = RobotStateReader(self.sim, keep)
        self._raster = self.terrain.raster(0.04)
        self._rng = np.random.default_rng(seed)
        self._spawn_region = spawn_region
        self._pool = None

    def stance_feet_b(self) -> torch.Tensor:
        """(4, 3) foot-sphere centres of the default stance in the base frame."""
        q = self.sim.default_joint_pos[:1]
        return forward_kinematics(q, self.sim.shank_length_m[:1])[0].float()

    def step_control(self, joint_targets: torch.Tensor) -> None:
        self.sim.step_control(joint_targets.to(self.sim.dtype))

    def read_state(self) -> PackedRobotState:
        """The robots' state: one fresh float32 block filled by one Warp kernel
        (``deepgait_warp.sim.state_kernel``; the Sim's torch properties give the same values),
        with ``RobotState``'s fields as views made on use."""
        return PackedRobotState(self._state_reader.read())

    def reset(self, env_ids: torch.Tensor, base_pos: torch.Tensor, base_quat_wxyz: torch.Tensor,
              joint_pos: torch.Tensor, base_mass_kg: torch.Tensor | None = None) -> None:
        if env_ids.numel() == 0:
            return
        self.sim.reset(env_ids, base_position=base_pos, base_quat=base_quat_wxyz, joint_positions=joint_pos,
                       base_mass_kg=base_mass_kg)

    # -- terrain helpers for the environment -------------------------------------------------
    def height_at(self, xy: torch.Tensor) -> torch.Tensor:
        """Ground height (raster, 4 cm) at world xy (M, 2)."""
        if getattr(self.terrain, "is_plane", False):
            return torch.zeros(xy.shape[0], device=xy.device)
        h = self._raster.height_at(xy.detach().cpu().double().numpy())
        return torch.as_tensor(h, dtype=torch.float32, device=xy.device)

    def sample_poses(self, generator: torch.Generator, m: int) -> tuple[torch.Tensor, torch.Tensor]:
        """m standing spots (xy (m,2), yaw (m,)) on the terrain (in its spawn region, if one was
        given), drawn from a pool.

        The terrain's rejection sampler has a fixed cost per call whatever m is, and resets happen
        on most steps, so a pool of POSE_POOL valid poses is drawn once and indexed."""
        if self._pool is None:
            pos, yaw = self.terrain.sample_standing_poses(self._rng, POSE_POOL, region=self._spawn_region)
            self._pool = (torch.as_tensor(pos[:, :2], dtype=torch.float32, device=self.device),
                          torch.as_tensor(yaw, dtype=torch.float32, device=self.device))
        idx = torch.randint(0, POSE_POOL, (m,), device=self.device, generator=generator)
        return self._pool[0][idx], self._pool[1][idx]
