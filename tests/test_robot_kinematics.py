"""Batched torch leg kinematics against MuJoCo's own forward kinematics on the same model."""


import mujoco
import numpy as np
import pytest
import torch

from deepgait_warp.robot.anymal_b import ANYMAL_B, LEG_NAMES
from deepgait_warp.robot.kinematics import (default_stance, forward_kinematics, inverse_kinematics,
                                            nominal_stance_height_m)
from deepgait_warp.robot.model import make_robot_mjcf


def _mujoco_feet(m, d, q, site="foot_centre"):
    d.qpos[:] = 0.0
    d.qpos[3] = 1.0
    d.qpos[7:] = q
    mujoco.mj_kinematics(m, d)
    return np.stack([d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{l}_{site}")] for l in LEG_NAMES])


@pytest.mark.parametrize("shank", [None, 0.29, 0.3365, 0.40])
def test_fk_matches_mujoco(shank):
    m = mujoco.MjModel.from_xml_string(make_robot_mjcf(shank_length_m=shank))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.5, 1.5, (40, 12))
    ours = forward_kinematics(torch.tensor(q), shank).numpy()
    ours_frame = forward_kinematics(torch.tensor(q), shank, point="frame").numpy()
    for i in range(len(q)):
        assert np.abs(ours[i] - _mujoco_feet(m, d, q[i])).max() < 1e-7
        assert np.abs(ours_frame[i] - _mujoco_feet(m, d, q[i], "FOOT")).max() < 1e-7


def test_fk_per_robot_shank_lengths():
    q = default_stance(3, dtype=torch.float64)
    L = torch.tensor([0.30, 0.3365, 0.40], dtype=torch.float64)
    batched = forward_kinematics(q, L)
    for i in range(3):
        assert torch.allclose(batched[i], forward_kinematics(q[i:i + 1], float(L[i]))[0])


def test_default_stance_is_x_configuration():
    q = default_stance(1, dtype=torch.float64)[0].reshape(4, 3)
    assert torch.allclose(q[:2, 1], torch.tensor([0.4, 0.4], dtype=torch.float64))
    assert torch.allclose(q[:2, 2], torch.tensor([-0.8, -0.8], dtype=torch.float64))
    assert torch.allclose(q[2:, 1], torch.tensor([-0.4, -0.4], dtype=torch.float64))
    assert torch.allclose(q[2:, 2], torch.tensor([0.8, 0.8], dtype=torch.float64))
    p = forward_kinematics(default_stance(1, dtype=torch.float64))[0]
    assert p[:, 2].numpy() == pytest.approx([-0.4658] * 4, abs=1e-3)
    assert nominal_stance_height_m() == pytest.approx(0.497, abs=2e-3)


@pytest.mark.parametrize("shank", [None, 0.30, 0.40])
def test_ik_round_trip_keeps_knee_configuration(shank):
    rng = np.random.default_rng(2)
    q = default_stance(200, dtype=torch.float64) + torch.tensor(rng.uniform(-0.35, 0.35, (200, 12)))
    p = forward_kinematics(q, shank)
    q2, ok = inverse_kinematics(p, shank)
    assert ok.all()
    assert (q2 - q).abs().max() < 1e-9
    assert (q2.reshape(-1, 4, 3)[:, :2, 2] < 0).all() and (q2.reshape(-1, 4, 3)[:, 2:, 2] > 0).all()


def test_ik_flags_unreachable_targets():
    p = forward_kinematics(default_stance(1, dtype=torch.float64))
    p[0, 0, 2] = -2.0  # 2 m below the base: out of reach
    q, ok = inverse_kinematics(p)
    assert ok[0].tolist() == [False, True, True, True]
    assert torch.isfinite(q).all()


def test_standing_workspace_within_reach():
    # Standing workspace: default stance +-0.3 rad HAA, +-0.5 HFE, +-0.2 KFE (knee bent >= 0.6 rad).
    from deepgait_warp.robot import reach

    rng = np.random.default_rng(3)
    n = 2000
    dq = np.concatenate([rng.uniform(-0.3, 0.3, (n, 4, 1)), rng.uniform(-0.5, 0.5, (n, 4, 1)),
                         rng.uniform(-0.2, 0.2, (n, 4, 1))], axis=-1).reshape(n, 12)
    q = default_stance(n, dtype=torch.float64) + torch.tensor(dq)
    contact = forward_kinematics(q, point="centre")
    contact[..., 2] -= ANYMAL_B.foot_radius_m  # bottom of the foot sphere
    level = torch.eye(3, dtype=torch.float64).expand(n, 3, 3)
    assert reach.feet_within_reach(level, torch.zeros(n, 3, dtype=torch.float64), contact,
                                   torch.ones(n, 4, dtype=torch.bool)).all()
    # A straight leg (knee bent 0.05 rad) reaches past the ball: the limit is not vacuous.
    q = default_stance(1, dtype=torch.float64)
    q[0, 1], q[0, 2] = 0.0, -0.05
    straight = forward_kinematics(q)
    straight[..., 2] -= ANYMAL_B.foot_radius_m
    assert not bool(reach.feet_within_reach(level[:1], torch.zeros(1, 3, dtype=torch.float64), straight,
                                            torch.tensor([[True, False, False, False]]))[0])
