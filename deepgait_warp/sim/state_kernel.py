"""The robot state a policy reads, from the simulator's raw arrays in one Warp kernel.

``Sim``'s properties compute the same quantities with whole-batch torch ops (base rotation
from the quaternion, feet by forward kinematics, velocities in the base frame, contact
flags). Each of those ~60 small ops costs microseconds on a CPU, enough to make sensing the
largest part of the controller environment's overhead (docs/benchmarks.md). Here one kernel
launch, one thread per robot, reads
``qpos``, ``qvel`` and ``sensordata`` where the backend keeps them (no copies) and writes
one float32 row per robot in ``STATE_LAYOUT`` order; the caller takes views of it.

The formulas are those of ``deepgait_warp.sim.sensing`` and
``deepgait_warp.robot.kinematics.forward_kinematics`` (foot-sphere centres); a test checks
the kernel against them on random states.
"""

from __future__ import annotations

from typing import Any

import torch
import warp as wp

from deepgait_warp.columns import column_slices
from deepgait_warp.robot.anymal_b import ANYMAL_B, LEG_NAMES, LEG_SIGNS, mirror
from deepgait_warp.robot.kinematics import NOMINAL_SHANK_M
from deepgait_warp.warp_launch import RecordedLaunch

# (name, width) of the columns of one output row.
STATE_LAYOUT: tuple[tuple[str, int], ...] = (
    ("base_pos_w", 3),
    ("base_rot_w", 9),      # row-major R, base -> world
    ("lin_vel_b", 3),
    ("ang_vel_b", 3),
    ("joint_pos", 12),
    ("joint_vel", 12),
    ("feet_w", 12),         # foot-sphere centres, LF RF LH RH x y z
    ("contacts", 4),        # 1.0 / 0.0
    ("joint_torque", 12),
    ("base_collision", 1),  # 1.0 when a selected non-foot geom touches the terrain
)
STATE_WIDTH = sum(w for _, w in STATE_LAYOUT)


def state_columns() -> dict[str, slice]:
    """Name -> slice of a packed state row."""
    return column_slices(STATE_LAYOUT)


# First column of each block, as Warp constants: the kernels here and in the controller index
# rows by these names, so STATE_LAYOUT alone decides where a block sits.
_STATE = state_columns()
S_BASE_POS = wp.constant(_STATE["base_pos_w"].start)
S_BASE_ROT = wp.constant(_STATE["base_rot_w"].start)
S_LIN_VEL_B = wp.constant(_STATE["lin_vel_b"].start)
S_ANG_VEL_B = wp.constant(_STATE["ang_vel_b"].start)
S_JOINT_POS = wp.constant(_STATE["joint_pos"].start)
S_JOINT_VEL = wp.constant(_STATE["joint_vel"].start)
S_FEET = wp.constant(_STATE["feet_w"].start)
S_CONTACTS = wp.constant(_STATE["contacts"].start)
S_TORQUE = wp.constant(_STATE["joint_torque"].start)
S_COLLISION = wp.constant(_STATE["base_collision"].start)


@wp.func
def _rot_x(v: wp.vec3, a: float):
    c = wp.cos(a)
    s = wp.sin(a)
    return wp.vec3(v[0], c * v[1] - s * v[2], s * v[1] + c * v[2])


@wp.func
def _rot_y(v: wp.vec3, a: float):
    c = wp.cos(a)
    s = wp.sin(a)
    return wp.vec3(c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2])


@wp.kernel
def _robot_state(qpos: wp.array2d(dtype=Any), qvel: wp.array2d(dtype=Any),
                 sensordata: wp.array2d(dtype=Any), shank_length: wp.array(dtype=Any),
                 joint_q: wp.array(dtype=wp.int32), joint_d: wp.array(dtype=wp.int32),
                 torque_sd: wp.array(dtype=wp.int32), collision_sd: wp.array(dtype=wp.int32),
                 foot_sd0: int, o_haa: wp.array(dtype=wp.vec3), o_hfe: wp.array(dtype=wp.vec3),
                 o_kfe: wp.array(dtype=wp.vec3), shank_xy: wp.array(dtype=wp.vec2), shank_z: float,
                 sphere_above_frame: float, nominal_shank: float, contact_threshold: float,
                 out: wp.array2d(dtype=wp.float32)):
    i = wp.tid()
    pos = wp.vec3(float(qpos[i, 0]), float(qpos[i, 1]), float(qpos[i, 2]))
    # MuJoCo quaternions are w x y z; Warp's are x y z w.
    q = wp.normalize(wp.quat(float(qpos[i, 4]), float(qpos[i, 5]), float(qpos[i, 6]), float(qpos[i, 3])))
    rot = wp.quat_to_matrix(q)
    v_w = wp.vec3(float(qvel[i, 0]), float(qvel[i, 1]), float(qvel[i, 2]))
    v_b = wp.transpose(rot) * v_w
    for k in range(3):
        out[i, S_BASE_POS + k] = pos[k]
        out[i, S_LIN_VEL_B + k] = v_b[k]
        out[i, S_ANG_VEL_B + k] = float(qvel[i, 3 + k])  # the free joint's angular velocity is in the body frame
        for j in range(3):
            out[i, S_BASE_ROT + 3 * k + j] = rot[k, j]
    for j in range(12):
        out[i, S_JOINT_POS + j] = float(qpos[i, joint_q[j]])
        out[i, S_JOINT_VEL + j] = float(qvel[i, joint_d[j]])
        out[i, S_TORQUE + j] = float(sensordata[i, torque_sd[j]])
    scale = float(shank_length[i]) / nominal_shank
    for leg in range(4):
        s = wp.vec3(shank_xy[leg][0] * scale, shank_xy[leg][1], shank_z * scale + sphere_above_frame)
        p = o_kfe[leg] + _rot_y(s, float(qpos[i, joint_q[3 * leg + 2]]))
        p = o_hfe[leg] + _rot_y(p, float(qpos[i, joint_q[3 * leg + 1]]))
        p = o_haa[leg] + _rot_x(p, float(qpos[i, joint_q[3 * leg]]))
        foot = pos + rot * p
        for k in range(3):
            out[i, S_FEET + 3 * leg + k] = foot[k]
        b = foot_sd0 + 4 * leg
        force = wp.vec3(float(sensordata[i, b + 1]), float(sensordata[i, b + 2]), float(sensordata[i, b + 3]))
        touching = float(sensordata[i, b]) > 0.0 and wp.length(force) > contact_threshold
        out[i, S_CONTACTS + leg] = wp.where(touching, 1.0, 0.0)
    hit = float(0.0)
    for j in range(collision_sd.shape[0]):
        if float(sensordata[i, collision_sd[j]]) > 0.0:
            hit = 1.0
    out[i, S_COLLISION] = hit


def _leg_constants(device):
    f = ANYMAL_B

    def per_leg(xyz):
        return wp.array([mirror(xyz, leg) for leg in LEG_NAMES], dtype=wp.vec3, device=device)

    shank_xy = [(f.kfe_to_adapter_m[0] * LEG_SIGNS[leg][0], f.kfe_to_adapter_m[1] * LEG_SIGNS[leg][1])
                for leg in LEG_NAMES]
    return (per_leg(f.base_to_haa_m), per_leg(f.haa_to_hfe_m), per_leg(f.hfe_to_kfe_m),
            wp.array(shank_xy, dtype=wp.vec2, device=device), float(f.adapter_to_foot_m[2]),
            float(f.foot_sphere_above_foot_frame_m))


class RobotStateReader:
    """Reads a ``Sim``'s robots into an (N, STATE_WIDTH) float32 tensor with one kernel launch.

    ``collision_geoms``: indices into ``Sim.body_contact``'s geoms that count as a base
    collision (the controller leaves the shin tubes out).
    """

    def __init__(self, sim, collision_geoms):
        backend = sim.backend
        self.num_envs = sim.num_envs
        self.device = torch.device(sim.device)
        wp.init()
        wdev = wp.device_from_torch(self.device)
        self._wdev = wdev
        # The backend's arrays are updated in place by every step and reset, so their Warp
        # views are made once.
        # float64 (MuJoCo C) or float32 (MuJoCo Warp): the kernel is generic over the dtype.
        self._qpos = wp.from_torch(backend.qpos)
        self._qvel = wp.from_torch(backend.qvel)
        self._sd = wp.from_torch(backend.sensordata)
        self._shank = wp.from_torch(sim.shank_length_m)
        # Column indices straight from the backend's model layout (the Sim's slices derive from it).
        lay = sim._layout

        def ints(idx) -> wp.array:
            return wp.array([int(i) for i in idx], dtype=wp.int32, device=wdev)

        self._joint_q, self._joint_d, self._torque = ints(lay.joint_qpos), ints(lay.joint_dof), ints(lay.torque)
        self._collision = ints([lay.nonfoot_found[int(g)] for g in collision_geoms])
        self._foot0 = int(sim._sd_foot.start)
        self._legs = _leg_constants(wdev)
        self._threshold = float(sim.cfg.contact_force_threshold_n)
        # Every input is a persistent array, so the launch is recorded once and replayed.
        self._out = torch.zeros(self.num_envs, STATE_WIDTH, dtype=torch.float32, device=self.device)
        o_haa, o_hfe, o_kfe, shank_xy, shank_z, sphere = self._legs
        self._launch = RecordedLaunch(_robot_state, self.num_envs, wdev)
        self._args = [self._qpos, self._qvel, self._sd, self._shank, self._joint_q, self._joint_d, self._torque,
                      self._collision, self._foot0, o_haa, o_hfe, o_kfe, shank_xy, shank_z, sphere,
                      float(NOMINAL_SHANK_M), self._threshold, wp.from_torch(self._out)]

    def read(self) -> torch.Tensor:
        """A fresh (N, STATE_WIDTH) float32 tensor (columns: ``state_columns()``)."""
        self._launch(self._args)
        return self._out.clone()
