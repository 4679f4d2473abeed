"""Robots held in the (terrain-adapted) default stance by the PD stand still for 5 s.

Flat ground, a random_stairs tread, across a random_stairs step edge (front and hind feet
on different treads) and on temple_ascent's stepping stones: base height within 3 cm of the
nominal stance height above the feet's ground, no falls, foot penetration under 1 cm; on every
physics backend.
"""

import numpy as np
import pytest
import torch

from deepgait_warp.robot.kinematics import default_stance, forward_kinematics, nominal_stance_height_m
from deepgait_warp.sim import BACKENDS, Sim
from deepgait_warp.sim.world import ground_height_at
from deepgait_warp.terrain import load_terrain

NOMINAL = nominal_stance_height_m()


def feet_ground(terrain, pos, yaw):
    fb = forward_kinematics(default_stance(len(pos), dtype=torch.float64)).numpy()
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    fx = pos[:, None, 0] + c * fb[..., 0] - s * fb[..., 1]
    fy = pos[:, None, 1] + s * fb[..., 0] + c * fb[..., 1]
    return ground_height_at(terrain, np.stack([fx, fy], -1))


def stand(terrain, pos, yaw, backend, seconds=5.0):
    sim = Sim(terrain, len(pos), base_positions=pos, base_yaws=yaw, backend=backend)
    g = torch.as_tensor(feet_ground(terrain, pos, yaw).mean(axis=1), dtype=sim.dtype)
    hmin = torch.full((len(pos),), 9.0, dtype=sim.dtype)
    hmax = -hmin.clone()
    pen = torch.zeros(len(pos), dtype=sim.dtype)
    collided = torch.zeros(len(pos), dtype=torch.bool)
    for i in range(int(round(seconds / sim.control_dt_s))):
        sim.step_control(sim.spawn_joint_pos)
        if i >= 10:  # after the 5 mm spawn drop has settled (0.1 s)
            h = sim.base_pos_w[:, 2] - g
            hmin, hmax = torch.minimum(hmin, h), torch.maximum(hmax, h)
        pen = torch.maximum(pen, sim.foot_penetration_m.max(dim=1).values)
        collided |= sim.base_collision
    out = dict(hmin=hmin, hmax=hmax, pen=pen, collided=collided, contact=sim.foot_contact.clone(),
               upright=sim.base_rotmat_w[:, 2, 2].clone())
    sim.close()
    return out


def check(r):
    assert (r["hmin"] > NOMINAL - 0.03).all(), r["hmin"]
    assert (r["hmax"] < NOMINAL + 0.03).all(), r["hmax"]
    assert not r["collided"].any()
    assert (r["pen"] < 0.01).all(), r["pen"]
    assert r["contact"].all()
    assert (r["upright"] > 0.99).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_stand_flat(backend):
    t = load_terrain("flat_world", seed=0)
    pos, yaw = t.sample_standing_poses(np.random.default_rng(0), 8)
    check(stand(t, pos, yaw, backend))


def _poses(t, n_want, accept, region=None, seed=0, n_draw=600):
    pos, yaw = t.sample_standing_poses(np.random.default_rng(seed), n_draw, region=region)
    g = feet_ground(t, pos, yaw)
    keep = np.flatnonzero(accept(g))[:n_want]
    assert len(keep) >= 2, "not enough matching poses"
    return pos[keep], yaw[keep], g[keep]


@pytest.mark.parametrize("backend", BACKENDS)
def test_stand_on_random_stairs_tread(backend):
    t = load_terrain("random_stairs", seed=0)
    pos, yaw, g = _poses(t, 6, lambda g: np.ptp(g, axis=1) < 1e-9)
    assert (g[:, 0] > t.floor_z_m + 0.1).all()
    check(stand(t, pos, yaw, backend))


@pytest.mark.parametrize("backend", BACKENDS)
def test_stand_across_a_step_edge(backend):
    t = load_terrain("random_stairs", seed=0)

    def across(g):
        front, hind = g[:, :2], g[:, 2:]
        return ((np.ptp(front, axis=1) < 1e-9) & (np.ptp(hind, axis=1) < 1e-9)
                & (np.abs(front[:, 0] - hind[:, 0]) > 0.04) & (np.abs(front[:, 0] - hind[:, 0]) < 0.065))

    # Steps up to 6.5 cm: higher ones need the base lowered below the nominal height (the
    # downhill legs would be over-stretched, see sim.world.terrain_stance).
    pos, yaw, g = _poses(t, 6, across, n_draw=4000)
    assert (np.abs(g[:, 0] - g[:, 2]) > 0.04).all()  # front and hind feet on different treads
    check(stand(t, pos, yaw, backend))


@pytest.mark.parametrize("backend", BACKENDS)
def test_stand_on_temple_stepping_stones(backend):
    t = load_terrain("temple_ascent", seed=0)
    pos, yaw = t.sample_standing_poses(np.random.default_rng(0), 6, region="stepping_stones")
    g = feet_ground(t, pos, yaw)
    assert (g > t.floor_z_m + 0.1).all()  # every foot on a stone, not in the pit
    check(stand(t, pos, yaw, backend))
