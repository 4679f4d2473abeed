"""The project's own "ANYmal-B-like" MJCF, generated from the published figures.

``make_robot_mjcf(base_mass_kg=..., shank_length_m=...)`` writes the model as MJCF text;
``default_model_path()`` is the shipped default copy (``robot/assets/anymal_b_like.xml``,
regenerate with ``python -m deepgait_warp.robot.model``). The figures come from
``deepgait_warp.robot.anymal_b`` (ANYbotics' "anymal_b_simple_description", BSD-3-Clause,
Copyright 2019 ANYbotics AG). This is not an official ANYbotics model.

Deviations from the source description (also listed in the file header):

- the FOOT frame is a site on the ADAPTER body (the foot link has no mass there anyway);
- the hip actuator cylinder stays a cylinder; the shin tube (ADAPTER) collision is a
  capsule r 0.015 that ends at the foot-sphere centre, so only the sphere touches the
  ground while the foot sinks less than its radius;
- joint limits are not enforced (the source's +-9.42 rad is practically free);
- the actuators are MuJoCo position servos: tau = Kp (q* - q) - Kd qdot, clipped to
  +-80 N m (the ANYdrive series elasticity and actuator network are not modelled);
- contacts: elliptic friction cones with impratio 100 (MuJoCo's default pyramidal cones with
  impratio 1 let a loaded foot creep under tangential loads well inside its friction cone;
  docs/sim.md, "Friction cones");
- collision filtering: robot geoms have contype 1 / conaffinity 0, terrain geoms
  contype 0 / conaffinity 1, so robots touch terrain only (no self- or robot-robot
  contact).

Shank length: the KFE-to-foot-frame vector in the sagittal plane (0.1, -0.32125)
(length 0.3365 m) is scaled by s = shank_length_m / 0.3365: the KFE->ADAPTER x offset,
the ADAPTER->FOOT z offset, the adapter's centre of mass and its tube all scale by s,
its transverse inertia by s^2. The foot sphere stays 0.02325 m above the foot frame.
Base mass: the base inertia scales with the mass (same shape).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deepgait_warp.errors import UserInputError
from deepgait_warp.robot.anymal_b import ANYMAL_B, JOINT_KINDS, LEG_NAMES, LEG_SIGNS, mirror

ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 0
TERRAIN_CONTYPE, TERRAIN_CONAFFINITY = 0, 1
DEFAULT_KP, DEFAULT_KD = 80.0, 2.0
TIMESTEP_S = 0.0025
# Contact models: friction cone -> the ratio of frictional to normal constraint impedance used with
# it (MuJoCo's <option cone impratio>). Elliptic cones with hard friction hold a loaded foot where
# it stands (the default); pyramidal with impratio 1 is MuJoCo's own default, kept for comparison.
IMPRATIO_OF_CONE = {"elliptic": 100.0, "pyramidal": 1.0}
FRICTION_CONES = tuple(IMPRATIO_OF_CONE)
FRICTION_CONE = "elliptic"
IMPRATIO = IMPRATIO_OF_CONE[FRICTION_CONE]

ASSET_NAME = "anymal_b_like.xml"

# Geom names (per leg L): L_hip, L_thigh, L_shank, L_tube (collision, non-foot), L_foot.
NON_FOOT_GEOMS = ("base",) + tuple(f"{leg}_{part}" for leg in LEG_NAMES for part in ("hip", "thigh", "shank", "tube"))
FOOT_GEOMS = tuple(f"{leg}_foot" for leg in LEG_NAMES)


def default_model_path() -> Path:
    return Path(__file__).resolve().parent / "assets" / ASSET_NAME


def resolve_shank_length(shank_length_m: float | None = None, shank_length_scale: float | None = None) -> float:
    """The KFE-to-foot-frame length (m) from either parameter; nominal 0.3365 m."""
    nominal = ANYMAL_B.shank_length_m
    if shank_length_m is not None and shank_length_scale is not None:
        raise UserInputError("shank_length_m / shank_length_scale: give one, not both")
    if shank_length_scale is not None:
        shank_length_m = nominal * float(shank_length_scale)
    if shank_length_m is None:
        return nominal
    if not (0.5 * nominal <= shank_length_m <= 1.5 * nominal):
        raise UserInputError(
            f"shank_length_m: {shank_length_m!r} is out of range; expected a value in "
            f"[{0.5 * nominal:.4f}, {1.5 * nominal:.4f}]")
    return float(shank_length_m)


def resolve_base_mass(base_mass_kg: float | None) -> float:
    if base_mass_kg is None:
        return ANYMAL_B.base.mass_kg
    if not (5.0 <= base_mass_kg <= 60.0):
        raise UserInputError(f"base_mass_kg: {base_mass_kg!r} is out of range; expected a value in [5, 60]")
    return float(base_mass_kg)


def _v(x) -> str:
    return " ".join(f"{float(c):.12g}" for c in x)


def _leg_xml(leg: str, s: float, kp_unused: float | None = None) -> str:
    f = ANYMAL_B
    sx, sy = LEG_SIGNS[leg]
    m = lambda xyz: mirror(xyz, leg)  # noqa: E731
    hip, thigh, shank, adapter = f.hip, f.thigh, f.shank, f.adapter
    k2a = (f.kfe_to_adapter_m[0] * s, f.kfe_to_adapter_m[1], f.kfe_to_adapter_m[2])
    foot_z = f.adapter_to_foot_m[2] * s
    sphere_z = foot_z + f.foot_sphere_above_foot_frame_m
    ad_com = (0.0, 0.0, adapter.com_m[2] * s)
    ad_inertia = (adapter.inertia_diag[0] * s * s, adapter.inertia_diag[1] * s * s, adapter.inertia_diag[2])
    return f"""
      <body name="{leg}_HIP" pos="{_v(m(f.base_to_haa_m))}">
        <joint name="{leg}_HAA" axis="1 0 0"/>
        <inertial mass="{hip.mass_kg}" pos="{_v(m(hip.com_m))}" diaginertia="{_v(hip.inertia_diag)}"/>
        <geom name="{leg}_hip" type="cylinder" size="0.08 0.05" pos="{_v(m((0.0635, -0.009, 0.0)))}" zaxis="0 1 0"/>
        <body name="{leg}_THIGH" pos="{_v(m(f.haa_to_hfe_m))}">
          <joint name="{leg}_HFE" axis="0 1 0"/>
          <inertial mass="{thigh.mass_kg}" pos="{_v(m(thigh.com_m))}" diaginertia="{_v(thigh.inertia_diag)}"/>
          <geom name="{leg}_thigh" type="box" size="0.04 0.02 0.125" pos="{_v(m((0.0, 0.035, -0.125)))}"/>
          <body name="{leg}_SHANK" pos="{_v(m(f.hfe_to_kfe_m))}">
            <joint name="{leg}_KFE" axis="0 1 0"/>
            <inertial mass="{shank.mass_kg}" pos="{_v(m(shank.com_m))}" diaginertia="{_v(shank.inertia_diag)}"/>
            <geom name="{leg}_shank" type="box" size="0.065 0.035 0.04" pos="{_v(m((0.065, -0.015, 0.01)))}"/>
            <body name="{leg}_ADAPTER" pos="{_v(m(k2a))}">
              <inertial mass="{adapter.mass_kg}" pos="{_v(ad_com)}" diaginertia="{_v(ad_inertia)}"/>
              <geom name="{leg}_tube" type="capsule" size="0.015" fromto="0 0 0 0 0 {sphere_z:.12g}"/>
              <geom name="{leg}_foot" type="sphere" size="{f.foot_radius_m}" pos="0 0 {sphere_z:.12g}" class="foot"/>
              <site name="{leg}_FOOT" pos="0 0 {foot_z:.12g}" size="0.01"/>
              <site name="{leg}_foot_centre" pos="0 0 {sphere_z:.12g}" size="0.005"/>
            </body>
          </body>
        </body>
      </body>"""


def robot_body_xml(base_mass_kg: float | None = None, shank_length_m: float | None = None,
                   shank_length_scale: float | None = None, spawn_height_m: float | None = None) -> str:
    """The robot's <body> tree (to place inside a <worldbody>)."""
    f = ANYMAL_B
    mass = resolve_base_mass(base_mass_kg)
    s = resolve_shank_length(shank_length_m, shank_length_scale) / f.shank_length_m
    ratio = mass / f.base.mass_kg
    inertia = tuple(i * ratio for i in f.base.inertia_diag)
    half = tuple(0.5 * x for x in f.base_box_size_m)
    z = f.spawn_base_height_m if spawn_height_m is None else spawn_height_m
    legs = "".join(_leg_xml(leg, s) for leg in LEG_NAMES)
    return f"""
    <body name="base" pos="0 0 {z:.6g}" childclass="robot">
      <freejoint name="root"/>
      <inertial mass="{mass:.6g}" pos="{_v(f.base.com_m)}" diaginertia="{_v(inertia)}"/>
      <geom name="base" type="box" size="{_v(half)}" pos="{_v(f.base_box_center_m)}"/>
      <site name="imu" pos="0 0 0" size="0.01"/>{legs}
    </body>"""


def actuators_xml(kp: float = DEFAULT_KP, kd: float = DEFAULT_KD, effort_limit_nm: float | None = None) -> str:
    lim = ANYMAL_B.joint_effort_limit_nm if effort_limit_nm is None else effort_limit_nm
    rows = [
        f'    <position name="{leg}_{k}" joint="{leg}_{k}" kp="{kp:.6g}" kv="{kd:.6g}" '
        f'forcelimited="true" forcerange="{-lim:.6g} {lim:.6g}"/>'
        for leg in LEG_NAMES for k in JOINT_KINDS
    ]
    return "  <actuator>\n" + "\n".join(rows) + "\n  </actuator>"


def sensors_xml() -> str:
    """Sensors the sim reads: per-foot net contact force and deepest penetration, non-foot contact, actuator torque."""
    rows = [f'    <contact name="{g}_contact" geom1="{g}" data="found force" reduce="netforce"/>' for g in FOOT_GEOMS]
    rows += [f'    <contact name="{g}_dist" geom1="{g}" data="found dist" reduce="mindist"/>' for g in FOOT_GEOMS]
    rows += [f'    <contact name="{g}_contact" geom1="{g}" data="found" reduce="mindist"/>' for g in NON_FOOT_GEOMS]
    rows += [f'    <actuatorfrc name="{leg}_{k}_tau" actuator="{leg}_{k}"/>' for leg in LEG_NAMES for k in JOINT_KINDS]
    return "  <sensor>\n" + "\n".join(rows) + "\n  </sensor>"


def terrain_xml(boxes: np.ndarray | None = None, ground_plane: bool = False, plane_z_m: float = 0.0) -> str:
    """Static terrain geoms: a plane and/or axis-aligned boxes (K,6) [cx,cy,cz,hx,hy,hz]."""
    rows = []
    if ground_plane:
        rows.append(f'    <geom name="ground" type="plane" size="0 0 1" pos="0 0 {plane_z_m:.6g}" class="terrain"/>')
    if boxes is not None:
        for i, b in enumerate(np.asarray(boxes, dtype=float).reshape(-1, 6)):
            rows.append(f'    <geom name="tbox{i}" type="box" pos="{_v(b[:3])}" size="{_v(b[3:])}" class="terrain"/>')
    return "\n".join(rows)


def make_robot_mjcf(base_mass_kg: float | None = None, shank_length_m: float | None = None,
                    shank_length_scale: float | None = None, *, kp: float = DEFAULT_KP, kd: float = DEFAULT_KD,
                    effort_limit_nm: float | None = None, terrain_boxes: np.ndarray | None = None,
                    ground_plane: bool = False, plane_z_m: float = 0.0, spawn_height_m: float | None = None,
                    timestep_s: float = TIMESTEP_S, memory_mb: float = 8.0, friction_cone: str = FRICTION_CONE,
                    impratio: float = IMPRATIO) -> str:
    """The ANYmal-B-like model as MJCF text (optionally with terrain geoms in the world)."""
    if friction_cone not in FRICTION_CONES:
        raise UserInputError(f"friction cone {friction_cone!r}; expected one of {', '.join(FRICTION_CONES)}")
    mass = resolve_base_mass(base_mass_kg)
    L = resolve_shank_length(shank_length_m, shank_length_scale)
    total = mass + ANYMAL_B.total_mass_kg - ANYMAL_B.base.mass_kg
    header = f"""<!--
  ANYmal-B-like quadruped (deepgait-warp), generated by deepgait_warp.robot.model.
  NOT an official ANYbotics model. Physical figures from ANYbotics' public
  "anymal_b_simple_description" (BSD-3-Clause, Copyright 2019 ANYbotics AG; the licence
  notice applies to the figures). Written from those numbers with primitive shapes.
  Parameters: base mass {mass:.4f} kg (total {total:.4f} kg), shank length (KFE to foot
  frame) {L:.4f} m.
  Deviations: FOOT link is a site on ADAPTER; shin tube collision is a capsule ending at
  the foot-sphere centre; joint limits not enforced; position servos Kp/Kd with +-80 N m
  clipping (no series elasticity / actuator network); robots collide with terrain only.
-->"""
    return f"""{header}
<mujoco model="anymal_b_like">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep_s:.6g}" integrator="implicitfast" cone="{friction_cone}" impratio="{impratio:.6g}"/>
  <size memory="{int(memory_mb * 1024)}K"/>
  <default>
    <default class="robot">
      <geom contype="{ROBOT_CONTYPE}" conaffinity="{ROBOT_CONAFFINITY}" condim="3" friction="1 0.005 0.0001" density="0" rgba="0.8 0.5 0.2 1"/>
      <joint damping="0" armature="0"/>
      <default class="foot">
        <geom condim="3" friction="1 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
    <default class="terrain">
      <geom contype="{TERRAIN_CONTYPE}" conaffinity="{TERRAIN_CONAFFINITY}" condim="3" friction="1 0.005 0.0001" rgba="0.6 0.6 0.6 1"/>
    </default>
  </default>
  <worldbody>
{terrain_xml(terrain_boxes, ground_plane, plane_z_m)}{robot_body_xml(mass, L, None, spawn_height_m)}
  </worldbody>
{actuators_xml(kp, kd, effort_limit_nm)}
{sensors_xml()}
</mujoco>
"""


def write_default_asset(path: str | Path | None = None) -> Path:
    from deepgait_warp.io_utils import atomic_write_text

    path = default_model_path() if path is None else Path(path)
    atomic_write_text(path, make_robot_mjcf())
    return path


if __name__ == "__main__":
    print(write_default_asset())
