"""``Sim``: N ANYmal-B-like robots on one terrain, PD-controlled, batched torch sensing.

    from deepgait_warp.sim import Sim
    sim = Sim("random_stairs", num_envs=256)                 # backend "mujoco_c" on CPU
    sim.step_control(sim.default_joint_pos)                  # 4 physics steps of 2.5 ms
    sim.foot_contact, sim.base_pos_w, sim.foot_pos_w         # (N,4) bool, (N,3), (N,4,3)
    sim.reset([3, 7], base_position=..., base_yaw=..., joint_positions=...)

See docs/sim.md for frames, timing of the sensor values and the backends.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from deepgait_warp.config import validate
from deepgait_warp.errors import UserInputError
from deepgait_warp.robot.kinematics import default_stance, nominal_stance_height_m
from deepgait_warp import frames
from deepgait_warp.sim import sensing
from deepgait_warp.sim.backends import make_backend
from deepgait_warp.sim.pd import PDGains
from deepgait_warp.sim.world import BACKENDS, SimConfig, ground_height_at, resolve_terrain, terrain_stance

SPAWN_CLEARANCE_M = 0.005


def _ids(env_ids, n: int) -> np.ndarray:
    if env_ids is None:
        return np.arange(n)
    if isinstance(env_ids, torch.Tensor):
        if env_ids.dtype == torch.bool:
            env_ids = torch.nonzero(env_ids).flatten()
        env_ids = env_ids.cpu().numpy()
    ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
    if len(ids) and (ids.min() < 0 or ids.max() >= n):
        raise UserInputError(f"env_ids: values must be in [0, {n - 1}], got min {ids.min()} max {ids.max()}")
    return ids


class Sim:
    """N robots on one terrain (see module doc)."""

    def __init__(self, terrain="flat_world", num_envs: int = 1, backend: str | None = None, device: str | None = None,
                 config: SimConfig | None = None, *, base_positions=None, base_yaws=None, seed: int = 0,
                 spawn_region: str | None = None, base_mass_kg=None, shank_length_m=None):
        cfg = config if config is not None else SimConfig()
        if backend is not None:
            cfg = dataclasses.replace(cfg, backend=backend)
        if device is not None:
            cfg = dataclasses.replace(cfg, device=device)
        if cfg.backend not in BACKENDS:
            raise UserInputError(f"backend: {cfg.backend!r} is unknown; expected one of {', '.join(BACKENDS)}")
        validate(cfg, "sim")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs <= 0:
            raise UserInputError(f"num_envs: {num_envs!r}; expected a positive integer")
        self.cfg = cfg
        self.num_envs = n = int(num_envs)
        self.terrain = resolve_terrain(terrain)
        self.gains = PDGains(cfg.kp_nm_per_rad, cfg.kd_nms_per_rad, cfg.effort_limit_nm)
        self.backend = make_backend(cfg.backend, self.terrain, cfg, n)
        self.device = self.backend.device
        self.dtype = self.backend.qpos.dtype
        lay = self.backend.layout
        self._layout = lay
        self.control_dt_s = cfg.physics_dt_s * cfg.decimation
        self.time_s = 0.0
        self._cache: dict[str, torch.Tensor] = {}  # derived sensing, valid until the next step/reset
        self._jq = self._slice_or_index(lay.joint_qpos)
        self._jd = self._slice_or_index(lay.joint_dof)
        self._act = self._slice_or_index(lay.actuator)
        self._ctrl = torch.zeros(n, lay.nu, dtype=self.dtype, device=self.device)
        self.default_joint_pos = default_stance(n, device=self.device, dtype=self.dtype)
        self.base_mass_kg = torch.full((n,), cfg.base_mass_kg, dtype=self.dtype, device=self.device)
        self.shank_length_m = torch.full((n,), cfg.shank_length_m, dtype=self.dtype, device=self.device)
        # Sensor blocks are contiguous in the generated model: read them as slices/views
        # (advanced indexing of small tensors costs far more per call than a view).
        f0, d0 = int(lay.foot_found[0]), int(lay.foot_dist[0, 0])
        assert np.array_equal(lay.foot_found, f0 + 4 * np.arange(4)), "foot sensors not contiguous"
        assert np.array_equal(lay.foot_dist[:, 0], d0 + 2 * np.arange(4)), "foot dist sensors not contiguous"
        self._sd_foot = slice(f0, f0 + 16)
        self._sd_dist = slice(d0, d0 + 8)
        self._sd_nonfoot = self._slice_or_index(lay.nonfoot_found)
        self._sd_tau = self._slice_or_index(lay.torque)
        # Spawn poses.
        if base_positions is None:
            pos, yaw = self.terrain.sample_standing_poses(np.random.default_rng(seed), n, region=spawn_region)
            pos = np.asarray(pos, dtype=np.float64).copy()
            base_yaws = yaw if base_yaws is None else base_yaws
        else:
            pos = np.asarray(base_positions, dtype=np.float64).reshape(n, 3).copy()
        self.spawn_ground_z_m = torch.as_tensor(pos[:, 2], dtype=self.dtype, device=self.device)
        yaws = np.zeros(n) if base_yaws is None else np.asarray(base_yaws, dtype=np.float64).reshape(n)
        self.spawn_yaw_rad = torch.as_tensor(yaws, dtype=self.dtype, device=self.device)
        ids = np.arange(n)
        if base_mass_kg is not None or shank_length_m is not None:
            self.set_robot_params(ids, base_mass_kg, shank_length_m, _refresh=False)
        spawn, q_spawn = terrain_stance(self.terrain, pos[:, :2], yaws, self.shank_length_m.cpu().numpy(),
                                        clearance_m=SPAWN_CLEARANCE_M)
        self.spawn_pos_w = torch.as_tensor(spawn, dtype=self.dtype, device=self.device)
        self.spawn_joint_pos = torch.as_tensor(q_spawn, dtype=self.dtype, device=self.device)
        self.reset(ids)

    # ------------------------------------------------------------------ helpers
    def _slice_or_index(self, idx: np.ndarray):
        idx = np.asarray(idx)
        if np.all(np.diff(idx) == 1):
            return slice(int(idx[0]), int(idx[-1]) + 1)
        return torch.as_tensor(idx, device=self.device)

    def _t(self, x, shape=None) -> torch.Tensor:
        t = torch.as_tensor(x, dtype=self.dtype, device=self.device)
        return t if shape is None else t.expand(shape) if t.ndim < len(shape) else t.reshape(shape)

    def stance_height_m(self) -> torch.Tensor:
        """(N,) base height above flat ground of the default stance for each robot's shank."""
        vals = {float(s): nominal_stance_height_m(float(s)) for s in self.shank_length_m.cpu().numpy()}
        return torch.tensor([vals[float(s)] for s in self.shank_length_m.cpu().numpy()], dtype=self.dtype,
                            device=self.device)

    # ------------------------------------------------------------------ stepping
    def step_control(self, joint_targets: torch.Tensor) -> None:
        """Hold ``joint_targets`` (N, 12) rad (JOINT_NAMES order) for ``decimation`` physics steps."""
        jt = torch.as_tensor(joint_targets, device=self.device)
        if jt.shape != (self.num_envs, 12):
            raise ValueError(f"joint_targets: shape {tuple(jt.shape)}; expected ({self.num_envs}, 12)")
        self._ctrl[:, self._act] = jt.to(self.dtype)
        self._cache.clear()
        self.backend.step(self._ctrl, self.cfg.decimation)
        self.time_s += self.control_dt_s

    # ------------------------------------------------------------------ resets
    def set_robot_params(self, env_ids, base_mass_kg=None, shank_length_m=None, _refresh: bool = True) -> None:
        """Change base mass (kg) and/or shank length (m, KFE to foot frame) of robots ``env_ids``."""
        ids = _ids(env_ids, self.num_envs)
        if len(ids) == 0:
            return
        self._cache.clear()
        it = torch.as_tensor(ids, device=self.device)
        if base_mass_kg is not None:
            self.base_mass_kg[it] = self._t(base_mass_kg, (len(ids),))
        if shank_length_m is not None:
            self.shank_length_m[it] = self._t(shank_length_m, (len(ids),))
        self.backend.set_params(ids, self.base_mass_kg[it].cpu().numpy(), self.shank_length_m[it].cpu().numpy())
        if _refresh:
            self.backend.refresh(ids, self._ctrl)

    def reset(self, env_ids=None, base_position=None, base_yaw=None, base_quat=None, joint_positions=None,
              joint_velocities=None, base_lin_vel_w=None, base_ang_vel_b=None, base_mass_kg=None,
              shank_length_m=None) -> None:
        """Reset robots ``env_ids`` (indices, bool mask or None = all); the others are untouched.

        Defaults: spawn position, yaw and (terrain-adapted) stance, zero velocities, unchanged
        mass and shank length. ``base_position`` (k, 3) world; ``base_yaw`` (k,) rad or ``base_quat``
        (k, 4) wxyz; ``joint_positions`` (k, 12) also become the held PD targets.
        """
        ids = _ids(env_ids, self.num_envs)
        k = len(ids)
        if k == 0:
            return
        self._cache.clear()
        it = torch.as_tensor(ids, device=self.device)
        if base_mass_kg is not None or shank_length_m is not None:
            self.set_robot_params(ids, base_mass_kg, shank_length_m, _refresh=False)
        pos = self.spawn_pos_w[it] if base_position is None else self._t(base_position, (k, 3))
        if base_quat is not None:
            quat = self._t(base_quat, (k, 4))
            quat = quat / quat.norm(dim=-1, keepdim=True)
        else:
            yaw = self.spawn_yaw_rad[it] if base_yaw is None else self._t(base_yaw, (k,))
            quat = frames.yaw_to_quat(yaw)
        q = self.spawn_joint_pos[it] if joint_positions is None else self._t(joint_positions, (k, 12))
        qd = torch.zeros(k, 12, dtype=self.dtype, device=self.device) if joint_velocities is None \
            else self._t(joint_velocities, (k, 12))
        lay = self._layout
        qpos = torch.zeros(k, lay.nq, dtype=self.dtype, device=self.device)
        qvel = torch.zeros(k, lay.nv, dtype=self.dtype, device=self.device)
        qpos[:, 0:3], qpos[:, 3:7] = pos, quat
        qpos[:, self._jq] = q
        if base_lin_vel_w is not None:
            qvel[:, 0:3] = self._t(base_lin_vel_w, (k, 3))
        if base_ang_vel_b is not None:
            qvel[:, 3:6] = self._t(base_ang_vel_b, (k, 3))
        qvel[:, self._jd] = qd
        self.backend.set_state(ids, qpos, qvel)
        ctrl_rows = self._ctrl[it]
        ctrl_rows[:, self._act] = q
        self._ctrl[it] = ctrl_rows
        self.backend.refresh(ids, self._ctrl)

    # ------------------------------------------------------------------ sensing (all (N, ...) torch on self.device)
    @property
    def base_pos_w(self) -> torch.Tensor:
        """(N, 3) base frame origin, world."""
        return self.backend.qpos[:, 0:3]

    @property
    def base_quat_w(self) -> torch.Tensor:
        """(N, 4) base orientation, wxyz, base -> world."""
        return self.backend.qpos[:, 3:7]

    def _cached(self, key: str, fn):
        val = self._cache.get(key)
        if val is None:
            val = self._cache[key] = fn()
        return val

    @property
    def base_rotmat_w(self) -> torch.Tensor:
        """(N, 3, 3) base -> world rotation (computed once per step; clone before modifying)."""
        return self._cached("R", lambda: frames.quat_to_matrix(self.base_quat_w))

    @property
    def base_lin_vel_w(self) -> torch.Tensor:
        """(N, 3) base origin linear velocity, world frame."""
        return self.backend.qvel[:, 0:3]

    @property
    def base_ang_vel_b(self) -> torch.Tensor:
        """(N, 3) base angular velocity, base frame."""
        return self.backend.qvel[:, 3:6]

    @property
    def base_lin_vel_b(self) -> torch.Tensor:
        return self._cached("vb", lambda: frames.world_to_base(self.base_rotmat_w, self.base_lin_vel_w))

    @property
    def base_ang_vel_w(self) -> torch.Tensor:
        return self._cached("ww", lambda: frames.base_to_world(self.base_rotmat_w, self.base_ang_vel_b))

    @property
    def joint_pos(self) -> torch.Tensor:
        """(N, 12) rad, JOINT_NAMES order."""
        return self.backend.qpos[:, self._jq]

    @property
    def joint_vel(self) -> torch.Tensor:
        return self.backend.qvel[:, self._jd]

    @property
    def joint_targets(self) -> torch.Tensor:
        """(N, 12) the PD targets being held."""
        return self._ctrl[:, self._act]

    @property
    def joint_torque(self) -> torch.Tensor:
        """(N, 12) N m applied by the PD during the last physics step (after clipping)."""
        return self.backend.sensordata[:, self._sd_tau]

    @property
    def foot_pos_w(self) -> torch.Tensor:
        """(N, 4, 3) foot-sphere centres, world (LF, RF, LH, RH)."""
        return self._cached("fw", lambda: self.base_pos_w.unsqueeze(1)
                            + torch.matmul(self.foot_pos_b, self.base_rotmat_w.transpose(1, 2)))

    @property
    def foot_pos_b(self) -> torch.Tensor:
        """(N, 4, 3) foot-sphere centres, base frame."""
        from deepgait_warp.robot.kinematics import forward_kinematics

        return self._cached("fb", lambda: forward_kinematics(self.joint_pos, self.shank_length_m))

    @property
    def foot_contact_force_w(self) -> torch.Tensor:
        """(N, 4, 3) net contact force of the terrain on each foot, world frame, N."""
        return -self._foot_block()[..., 1:4]

    def _foot_block(self) -> torch.Tensor:
        return self.backend.sensordata[:, self._sd_foot].reshape(self.num_envs, 4, 4)

    @property
    def foot_contact_force(self) -> torch.Tensor:
        """(N, 4) magnitude of the net foot contact force, N."""
        return self._foot_block()[..., 1:4].norm(dim=-1)

    @property
    def foot_contact(self) -> torch.Tensor:
        """(N, 4) bool: the foot sphere touches terrain with more than ``contact_force_threshold_n``."""
        blk = self._foot_block()
        return sensing.contact_flags(blk[..., 0], blk[..., 1:4].norm(dim=-1), self.cfg.contact_force_threshold_n)

    @property
    def foot_penetration_m(self) -> torch.Tensor:
        """(N, 4) deepest penetration of each foot sphere into terrain (>= 0, m), exact geometry."""
        blk = self.backend.sensordata[:, self._sd_dist].reshape(self.num_envs, 4, 2)
        found, dist = blk[..., 0], blk[..., 1]
        return torch.where(found > 0, (-dist).clamp_min(0.0), torch.zeros_like(dist))

    @property
    def body_contact(self) -> torch.Tensor:
        """(N, 17) bool: non-foot geoms (base, then per leg hip, thigh, shank, tube) touching terrain."""
        return self.backend.sensordata[:, self._sd_nonfoot] > 0

    @property
    def base_collision(self) -> torch.Tensor:
        """(N,) bool: any non-foot part of the robot touches terrain."""
        return self.body_contact.any(dim=-1)

    def ground_height_under_base(self) -> torch.Tensor:
        """(N,) exact terrain height under the base origin (CPU numpy work, not for hot paths)."""
        h = ground_height_at(self.terrain, self.base_pos_w[:, :2].detach().cpu().numpy())
        return torch.as_tensor(h, dtype=self.dtype, device=self.device)

    def close(self) -> None:
        close = getattr(self.backend, "close", None)
        if close:
            close()
