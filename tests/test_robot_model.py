"""The generated ANYmal-B-like MJCF: mass, names, parameters, shipped asset."""

import mujoco
import numpy as np
import pytest

from deepgait_warp.errors import UserInputError
from deepgait_warp.robot.anymal_b import ANYMAL_B, JOINT_NAMES
from deepgait_warp.robot.model import default_model_path, make_robot_mjcf

LEGS_MASS = ANYMAL_B.total_mass_kg - ANYMAL_B.base.mass_kg


def _model(**kw):
    return mujoco.MjModel.from_xml_string(make_robot_mjcf(**kw))


def _site(m, d, name):
    return d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)].copy()


def test_default_model_mass_joints_feet():
    m = _model()
    assert m.body_mass.sum() == pytest.approx(30.4214, abs=1e-3)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.dof_jntid[i]) for i in range(6, m.nv)]
    assert tuple(names) == JOINT_NAMES
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)] == list(JOINT_NAMES)
    for leg in ("LF", "RF", "LH", "RH"):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE and m.geom_size[g, 0] == pytest.approx(0.031)
    assert np.allclose(m.actuator_forcerange, [[-80.0, 80.0]] * 12)
    assert m.opt.timestep == pytest.approx(0.0025)


def test_shipped_asset_is_the_generated_default():
    path = default_model_path()
    text = path.read_text()
    assert text == make_robot_mjcf()
    assert "ANYmal-B-like" in text and "BSD-3-Clause" in text and "NOT an official ANYbotics model" in text
    assert "Deviations" in text
    assert mujoco.MjModel.from_xml_path(str(path)).nu == 12


@pytest.mark.parametrize("mass", [12.0, 16.7935, 25.0])
def test_base_mass_parameter(mass):
    m = _model(base_mass_kg=mass)
    assert m.body_mass.sum() == pytest.approx(mass + LEGS_MASS, abs=1e-4)


@pytest.mark.parametrize("shank", [0.30, 0.3365, 0.40])
def test_shank_length_moves_the_foot_at_zero_angles(shank):
    m = _model(shank_length_m=shank)
    d = mujoco.MjData(m)
    d.qpos[:] = 0.0
    d.qpos[3] = 1.0  # base at the origin, identity orientation
    mujoco.mj_kinematics(m, d)
    s = shank / ANYMAL_B.shank_length_m
    want_x = 0.277 + 0.0635 + 0.1 * s
    want_z = -0.25 - 0.32125 * s
    p = _site(m, d, "LF_FOOT")
    assert p == pytest.approx([want_x, 0.246, want_z], abs=1e-7)
    assert _site(m, d, "RH_FOOT") == pytest.approx([-want_x, -0.246, want_z], abs=1e-7)
    # KFE-to-foot distance in the sagittal plane is the parameter.
    kfe = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "LF_SHANK")]
    assert np.hypot(p[0] - kfe[0], p[2] - kfe[2]) == pytest.approx(shank, abs=1e-7)
    assert m.body_mass.sum() == pytest.approx(ANYMAL_B.total_mass_kg, abs=1e-4)


def test_shank_scale_and_bad_values():
    a = make_robot_mjcf(shank_length_scale=1.1)
    b = make_robot_mjcf(shank_length_m=ANYMAL_B.shank_length_m * 1.1)
    assert a == b
    with pytest.raises(UserInputError):
        make_robot_mjcf(shank_length_m=0.05)
    with pytest.raises(UserInputError):
        make_robot_mjcf(base_mass_kg=-1.0)
    with pytest.raises(UserInputError):
        make_robot_mjcf(shank_length_m=0.3, shank_length_scale=1.0)


def test_collision_filter_robot_touches_terrain_only():
    m = _model(ground_plane=True)
    robot = m.geom_bodyid > 0
    assert np.all(m.geom_contype[robot] == 1) and np.all(m.geom_conaffinity[robot] == 0)
    assert np.all(m.geom_contype[~robot] == 0) and np.all(m.geom_conaffinity[~robot] == 1)
