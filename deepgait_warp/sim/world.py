"""Building the simulated world: the robot model plus static terrain geoms.

Terrain representation: every terrain is a union of axis-aligned boxes; each box becomes a
static MuJoCo box geom in the world body (exact at step edges), plus a ground plane at the
pit floor (``floor_z_m``) so that a robot falling into a gap lands somewhere. A terrain
with ``is_plane`` becomes a single plane at z = 0 (its box top).

All robots share the terrain; they never touch each other (robot geoms contype 1 /
conaffinity 0, terrain contype 0 / conaffinity 1).

``ModelCache`` compiles one ``mujoco.MjModel`` per (base mass, shank length) variant.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from deepgait_warp.config import bounds
from deepgait_warp.errors import UserInputError
from deepgait_warp.robot.anymal_b import ANYMAL_B, JOINT_NAMES
from deepgait_warp.robot.model import (FOOT_GEOMS, FRICTION_CONE, FRICTION_CONES, IMPRATIO, IMPRATIO_OF_CONE, NON_FOOT_GEOMS,
                                       make_robot_mjcf,
                                       resolve_base_mass, resolve_shank_length)
from deepgait_warp.sim.backends import BACKENDS, CPU_ONLY_BACKENDS, DEFAULT_BACKEND, default_backend


@dataclass
class SimConfig:
    """Simulation settings (defaults: the paper's 400 Hz PD, 100 Hz control)."""

    backend: str = field(default=DEFAULT_BACKEND, metadata=bounds(choices=BACKENDS))
    device: str = "cpu"
    physics_dt_s: float = field(default=0.0025, metadata=bounds(0.0005, 0.01))
    decimation: int = field(default=4, metadata=bounds(1, 100))
    kp_nm_per_rad: float = field(default=400.0, metadata=bounds(0.0, 5000.0))
    kd_nms_per_rad: float = field(default=8.0, metadata=bounds(0.0, 500.0))
    effort_limit_nm: float = field(default=80.0, metadata=bounds(1.0, 1000.0))
    base_mass_kg: float = field(default=ANYMAL_B.base.mass_kg, metadata=bounds(5.0, 60.0))
    shank_length_m: float = field(default=ANYMAL_B.shank_length_m, metadata=bounds(0.17, 0.5))
    friction_cone: str = field(default=FRICTION_CONE, metadata=bounds(choices=FRICTION_CONES))
    impratio: float = field(default=IMPRATIO, metadata=bounds(1.0, 1000.0))  # frictional / normal impedance
    contact_force_threshold_n: float = field(default=1.0, metadata=bounds(0.0, 1000.0))
    num_threads: int = field(default=0, metadata=bounds(0, 256))  # mujoco_c: 0 = os.cpu_count()
    mujoco_memory_mb: float = field(default=8.0, metadata=bounds(0.5, 1024.0))  # mujoco_c arena per MjData
    warp_cpu_graph: bool = True  # mujoco_warp on the Warp CPU device: replay a captured graph
    nconmax_per_world: int = field(default=96, metadata=bounds(1, 10000))  # mujoco_warp contact buffer
    njmax_per_world: int = field(default=384, metadata=bounds(4, 40000))

    def with_friction_cone(self, cone: str) -> "SimConfig":
        """This config with contact model ``cone`` and the impratio that goes with it (IMPRATIO_OF_CONE)."""
        if cone not in IMPRATIO_OF_CONE:
            raise UserInputError(f"friction cone {cone!r}; expected one of {', '.join(FRICTION_CONES)}")
        return replace(self, friction_cone=cone, impratio=IMPRATIO_OF_CONE[cone])

    def check(self, where: str) -> None:
        if self.device != "cpu" and not self.device.startswith("cuda"):
            raise UserInputError(f"{where}.device: {self.device!r}; expected 'cpu' or 'cuda[:i]'")
        if self.backend in CPU_ONLY_BACKENDS and self.device != "cpu":
            raise UserInputError(f"{where}.device: backend {self.backend!r} runs on 'cpu' only; use backend "
                                 f"{default_backend(self.device)!r} (or 'mujoco_warp') for {self.device!r}")


def terrain_geoms(terrain) -> tuple[np.ndarray | None, bool, float]:
    """(boxes or None, ground_plane, plane_z) for a terrain (duck-typed: is_plane, boxes, floor_z_m)."""
    if getattr(terrain, "is_plane", False):
        boxes = np.asarray(getattr(terrain, "boxes", np.zeros((0, 6)))).reshape(-1, 6)
        top = float((boxes[:, 2] + boxes[:, 5]).max()) if len(boxes) else 0.0
        return None, True, top
    return np.asarray(terrain.boxes, dtype=np.float64).reshape(-1, 6), True, float(terrain.floor_z_m)


def resolve_terrain(terrain):
    """A terrain object from a name (``load_terrain``) or the object itself."""
    if not isinstance(terrain, str):
        return terrain
    from deepgait_warp.terrain import load_terrain

    return load_terrain(terrain, seed=0)


def ground_height_at(terrain, xy: np.ndarray) -> np.ndarray:
    """Exact ground height under world points xy (..., 2): top of the highest box, else the floor."""
    xy = np.asarray(xy, dtype=np.float64)
    boxes, plane, plane_z = terrain_geoms(terrain)
    flat = xy.reshape(-1, 2)
    h = np.full(len(flat), plane_z if plane else -np.inf)
    if boxes is not None and len(boxes):
        inside = ((np.abs(flat[:, None, 0] - boxes[None, :, 0]) <= boxes[None, :, 3])
                  & (np.abs(flat[:, None, 1] - boxes[None, :, 1]) <= boxes[None, :, 4]))
        top = np.where(inside, (boxes[:, 2] + boxes[:, 5])[None, :], -np.inf).max(axis=1)
        h = np.maximum(h, top)
    return h.reshape(xy.shape[:-1])


def world_mjcf(terrain, base_mass_kg: float, shank_length_m: float, cfg: SimConfig) -> str:
    boxes, plane, plane_z = terrain_geoms(terrain)
    return make_robot_mjcf(base_mass_kg, shank_length_m, kp=cfg.kp_nm_per_rad, kd=cfg.kd_nms_per_rad,
                           effort_limit_nm=cfg.effort_limit_nm, terrain_boxes=boxes, ground_plane=plane,
                           plane_z_m=plane_z, timestep_s=cfg.physics_dt_s, memory_mb=cfg.mujoco_memory_mb,
                           friction_cone=cfg.friction_cone, impratio=cfg.impratio)


@dataclass(frozen=True)
class ModelLayout:
    """Indices into qpos / qvel / sensordata of the one-robot model."""

    nq: int
    nv: int
    nu: int
    nsensordata: int
    joint_qpos: np.ndarray  # (12,) qpos index of each joint in JOINT_NAMES order
    joint_dof: np.ndarray  # (12,)
    actuator: np.ndarray  # (12,) actuator index per joint
    foot_found: np.ndarray  # (4,) sensordata index: number of foot contacts
    foot_force: np.ndarray  # (4, 3) sensordata indices: net contact force (world frame)
    foot_dist: np.ndarray  # (4, 2) sensordata indices: [number of contacts, min signed distance]
    nonfoot_found: np.ndarray  # (17,)
    torque: np.ndarray  # (12,)
    body_mass_index: int
    total_mass_kg: float

    @staticmethod
    def of(m: mujoco.MjModel) -> "ModelLayout":
        def sadr(name):
            return int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)])

        jq = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINT_NAMES])
        jd = np.array([m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINT_NAMES])
        act = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in JOINT_NAMES])
        ff = np.array([sadr(f"{g}_contact") for g in FOOT_GEOMS])
        return ModelLayout(
            nq=m.nq, nv=m.nv, nu=m.nu, nsensordata=m.nsensordata, joint_qpos=jq, joint_dof=jd, actuator=act,
            foot_found=ff, foot_force=ff[:, None] + 1 + np.arange(3)[None, :],
            foot_dist=np.array([[sadr(f"{g}_dist"), sadr(f"{g}_dist") + 1] for g in FOOT_GEOMS]),
            nonfoot_found=np.array([sadr(f"{g}_contact") for g in NON_FOOT_GEOMS]),
            torque=np.array([sadr(f"{j}_tau") for j in JOINT_NAMES]),
            body_mass_index=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base"),
            total_mass_kg=float(m.body_mass.sum()),
        )


class ModelCache:
    """Compiled MjModels per (base mass, shank length), for one terrain and config."""

    def __init__(self, terrain, cfg: SimConfig):
        self.terrain, self.cfg = terrain, cfg
        self._models: dict[tuple[float, float], mujoco.MjModel] = {}

    @staticmethod
    def key(base_mass_kg: float, shank_length_m: float) -> tuple[float, float]:
        return (resolve_base_mass(float(base_mass_kg)), resolve_shank_length(float(shank_length_m)))

    def get(self, base_mass_kg: float, shank_length_m: float) -> mujoco.MjModel:
        k = self.key(base_mass_kg, shank_length_m)
        if k not in self._models:
            self._models[k] = mujoco.MjModel.from_xml_string(world_mjcf(self.terrain, k[0], k[1], self.cfg))
        return self._models[k]


# Base height above a foot's ground, clamped so that every leg stays inside its workspace.
_MIN_LEG_HEIGHT_M, _MAX_LEG_HEIGHT_M = 0.33, 0.53


def terrain_stance(terrain, xy: np.ndarray, yaw: np.ndarray, shank_length_m: np.ndarray | float | None = None,
                   clearance_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Level base pose and joint angles standing on the terrain with the default-stance feet xy.

    The four feet keep the default stance's base-frame xy (yawed); each sphere rests on the
    exact ground height under it (+ ``clearance_m``); the base height is the mean foot ground
    plus the nominal stance height (clamped to the legs' reach); joints from the "X" IK.
    Returns (base_pos (n, 3), joint_pos (n, 12)); on flat ground it is the default stance.
    """
    import torch

    from deepgait_warp.robot.kinematics import default_stance, forward_kinematics, inverse_kinematics, nominal_stance_height_m

    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    n = len(xy)
    yaw = np.asarray(yaw, dtype=np.float64).reshape(n)
    shank = np.broadcast_to(np.asarray(ANYMAL_B.shank_length_m if shank_length_m is None else shank_length_m,
                                       dtype=np.float64), (n,)).copy()
    st = torch.as_tensor(shank)
    feet_b = forward_kinematics(default_stance(n, dtype=torch.float64), st).numpy()  # (n,4,3)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    fx = xy[:, None, 0] + c * feet_b[..., 0] - s * feet_b[..., 1]
    fy = xy[:, None, 1] + s * feet_b[..., 0] + c * feet_b[..., 1]
    g = ground_height_at(terrain, np.stack([fx, fy], axis=-1))  # (n,4)
    h0 = np.array([nominal_stance_height_m(float(v)) for v in shank])
    zb = g.mean(axis=1) + h0
    lo, hi = g.max(axis=1) + _MIN_LEG_HEIGHT_M, g.min(axis=1) + _MAX_LEG_HEIGHT_M
    zb = np.where(lo <= hi, np.clip(zb, lo, hi), 0.5 * (lo + hi)) + clearance_m
    r = ANYMAL_B.foot_radius_m
    target_z = g + r - zb[:, None] + clearance_m  # base-frame z of each sphere centre (level base)
    target = np.stack([feet_b[..., 0], feet_b[..., 1], target_z], axis=-1)
    q, _ = inverse_kinematics(torch.as_tensor(target), st)
    return np.concatenate([xy, zb[:, None]], axis=1), q.numpy()
