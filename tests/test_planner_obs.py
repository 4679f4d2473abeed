"""Planner observations (shapes, frames) and initial states (never over a gap)."""

import math

import numpy as np
import pytest
import torch

from deepgait_warp.planner.config import default_config
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.observations import STATE_DIM


def test_observation_groups_and_shapes():
    env = PlannerEnv(default_config(num_envs=5, feasibility="static"))
    obs = env.get_observations()
    assert set(obs.keys()) == {"heightmap", "state"}
    assert obs["heightmap"].shape == (5, 1, 32, 32)
    assert obs["state"].shape == (5, STATE_DIM)
    # Flat ground, base ~0.47 m above it: the heightmap reads minus the base height.
    env.phase.position[:, :2] = torch.tensor([[0.0, 0.0], [1.0, 2.0], [-3.0, 5.0], [7.0, -2.0], [0.5, 0.5]])
    obs = env._observe()
    assert torch.allclose(obs["heightmap"], -(env.phase.position[:, 2]).view(5, 1, 1, 1).expand(5, 1, 32, 32), atol=1e-5)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0, math.pi - 0.01, 3 * math.pi / 2])
def test_goal_straight_ahead_reads_straight_ahead(yaw):
    env = PlannerEnv(default_config(num_envs=3, feasibility="static"))
    from deepgait_warp.frames import rotate_xy_by_yaw
    from deepgait_warp.robot.reach import start_stance_feet_xy

    env.phase.euler[:] = torch.tensor([0.0, 0.0, yaw])
    pos = env.phase.position
    env.phase.feet[..., :2] = pos[:, None, :2] + rotate_xy_by_yaw(start_stance_feet_xy("default").float().expand(3, 4, 2), env.phase.yaw)
    env.goal[:] = pos + 2.0 * torch.tensor([math.cos(yaw), math.sin(yaw), 0.0])
    s = env._observe()["state"]
    assert torch.allclose(s[:, 0:3], torch.tensor([0.0, 0.0, -1.0]).expand(3, 3), atol=1e-6)   # gravity in B
    assert torch.allclose(s[:, 24:26], torch.tensor([1.0, 0.0]).expand(3, 2), atol=1e-5)       # goal direction
    assert torch.allclose(s[:, 26], torch.full((3,), 2.0), atol=1e-5)                            # distance
    # Feet placed at the nominal footholds read the same at any yaw: LF ahead and to the left.
    feet_b = s[:, 6:18].view(3, 4, 3)
    assert (feet_b[:, 0, 0] > 0).all() and (feet_b[:, 0, 1] > 0).all()
    assert (feet_b[:, 3, 0] < 0).all() and (feet_b[:, 3, 1] < 0).all()


def test_initial_states_within_bounds():
    env = PlannerEnv(default_config(num_envs=512, feasibility="static"))
    e = env.cfg.episode
    heading = torch.atan2(env.goal[:, 1] - env.phase.position[:, 1], env.goal[:, 0] - env.phase.position[:, 0])
    err = torch.remainder(env.phase.yaw - heading + math.pi, 2 * math.pi) - math.pi
    assert (err.abs() <= e.attitude_bounds_rad[2] + 1e-5).all()
    assert (env.phase.euler[:, :2].abs() <= torch.tensor(e.attitude_bounds_rad[:2]) + 1e-6).all()
    d = (env.goal[:, :2] - env.phase.position[:, :2]).norm(dim=1)
    lo, hi = e.goal_distance_range_m
    assert ((d >= lo - 1e-4) & (d <= hi + 1e-4)).float().mean() > 0.99
    assert env.phase.contacts.all()


@pytest.mark.parametrize("terrain", ["temple_ascent", "random_stairs"])
def test_sampler_never_places_a_foot_over_a_gap(terrain):
    env = PlannerEnv(default_config(terrain, num_envs=1024, seed=1, feasibility="static"))
    view = env.view
    feet = env.phase.feet
    floor = view.floor_z_m
    assert (feet[..., 2] > floor + 1e-3).all()
    # The ground under each foot and around it (5 cm) is solid and level.
    ang = torch.arange(8) * (math.pi / 4)
    ring = torch.stack([ang.cos(), ang.sin()], -1) * 0.03
    pts = (feet[:, :, None, :2] + ring).reshape(-1, 2)
    h = view.height_at(pts).view(1024, 4, 8)
    assert (h > floor + 1e-3).all()
    assert ((h - feet[..., 2:3]).abs() <= 0.01 + 1e-6).all()
    # The feet heights match the raster.
    assert torch.allclose(view.height_at(feet[..., :2].reshape(-1, 2)).view(1024, 4), feet[..., 2])


def test_sampler_on_a_hand_made_field_of_gaps():
    from deepgait_warp.planner.episodes import EpisodeSampler
    from deepgait_warp.planner.terrain_view import TerrainView
    from deepgait_warp.terrain import make_terrain

    # 8 x 8 m: 0.8 m wide solid strips separated by 0.25 m gaps down to a 1 m deep pit floor.
    boxes = []
    x = -4.0
    while x < 4.0:
        boxes.append([x + 0.4, 0.0, -0.05, 0.4, 4.0, 0.05])
        x += 1.05
    terrain = make_terrain(np.array(boxes), floor_z_m=-1.0, bounds_xy=(-4.0, -4.0, 4.0, 4.0))
    view = TerrainView(terrain)
    cfg = default_config(num_envs=1)
    sampler = EpisodeSampler(view, cfg.episode, cfg.action, seed=0)
    phase, goal = sampler.sample(2000)
    h = view.height_at(phase.feet[..., :2].reshape(-1, 2))
    assert (h > -0.5).all()
    assert (phase.feet[..., 2] > -0.5).all()


@pytest.mark.parametrize("mode", ["lp", "static"])
def test_starts_on_stairs_can_stand_still(mode):
    # With the feet on two or three treads, the nominal height above their mean lies beyond the
    # lowest foot's reach: such starts could not even stand still (measured: 5 of the 14 failed
    # Temple-Ascent episodes of the shipped policy ended on their first proposal). The sampler
    # clamps the base into every foot's reach (in the base frame, tilted with the feet) and redraws
    # starts that cannot stand still.
    from deepgait_warp.planner.support import reach_box

    env = PlannerEnv(default_config("temple_ascent", num_envs=256, seed=0, feasibility=mode,
                                    episode={"start_region": "stairs", "goal_region": "stairs"}))
    ph = env.phase
    spread = ph.feet[..., 2].amax(1) - ph.feet[..., 2].amin(1)
    assert (spread > 0.2).any()                       # stances across two risers are in the sample
    lower, upper = reach_box(ph.feet, ph.contacts, ph.rotation())
    base_height = torch.einsum("nj,nj->n", ph.rotation()[:, :, 2], ph.position)  # (Rᵀ·p)_z
    assert ((base_height >= lower[:, 2] - 1e-5) & (base_height <= upper[:, 2] + 1e-5)).all()
    # the base tilts with the feet: nose up where the front feet stand higher
    front_minus_hind = ph.feet[:, :2, 2].mean(1) - ph.feet[:, 2:, 2].mean(1)
    steep = front_minus_hind.abs() > 0.1
    assert steep.any() and (torch.sign(ph.euler[steep, 1]) == -torch.sign(front_minus_hind[steep])).all()
    assert (env.transition(ph, ph) == 0).all()


def test_sampler_redraws_starts_the_stand_check_rejects():
    from deepgait_warp.planner.episodes import EpisodeSampler

    env = PlannerEnv(default_config("flat_world", num_envs=1, seed=0, feasibility="static"))
    calls = []

    def reject_left_half(prev, nxt):   # a stand-in rule: only starts with y >= 0 "can stand"
        calls.append(prev.position.shape[0])
        return (prev.position[:, 1] < 0).long()

    cfg = env.cfg
    sampler = EpisodeSampler(env.view, cfg.episode, cfg.action, seed=1, stand_check=reject_left_half)
    phase, _ = sampler.sample(200)
    assert (phase.position[:, 1] >= 0).all()
    assert calls[0] == 200 and len(calls) > 1 and all(c < 200 for c in calls[1:])   # only redrawn rows re-checked


def test_focus_regions_shift_training_starts_but_not_the_evaluation():
    from deepgait_warp.planner.evaluate import env_config_for

    def share_on_gaps(env):
        x = env.phase.position[:, 0]
        return float(((x > 6.8) & (x < 9.5)).float().mean())

    base = PlannerEnv(default_config("temple_ascent", num_envs=512, seed=0, feasibility="static"))
    focus = {"focus_regions": "gaps", "focus_share": 0.8}
    cfg = default_config("temple_ascent", num_envs=512, seed=0, feasibility="static", episode=focus)
    assert cfg.episode.course_axis == "x"                      # merged into the terrain defaults
    assert share_on_gaps(PlannerEnv(cfg)) > 2 * share_on_gaps(base) + 0.1
    # A policy trained with the curriculum is evaluated on the paper's start distribution.
    from deepgait_warp.config import to_dict

    meta = {"env_config": to_dict(cfg)}
    ev = env_config_for(meta, "temple_ascent", 512, 0, feasibility="static")
    assert ev.episode.focus_share == 0.0 and ev.episode.course_axis == "x"


def test_starts_stand_on_the_stepping_stones():
    """The start sampler moves a foot that would stand off a stone to the nearest flat foothold
    within reach of its draw, so episodes can start on the stepping stones (it gave up before)."""
    terrain_env = PlannerEnv(default_config("temple_ascent", num_envs=32, seed=0, feasibility="lp",
                                            episode={"start_region": "stepping_stones",
                                                     "goal_region": "stepping_stones"}))
    ph = terrain_env.phase
    (stones,) = terrain_env.view.regions["stepping_stones"]
    on_field = (ph.feet[..., 0] >= stones[0]) & (ph.feet[..., 0] <= stones[2])
    assert on_field.any()
    # every foot stands on a stone top (the pit lies a metre below), on flat ground
    assert (ph.feet[..., 2] > 0.6).all()
    ring = terrain_env.view.height_at((ph.feet[..., None, :2] + 0.04 * torch.tensor(
        [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])).reshape(-1, 2)).view(32, 4, 4)
    assert ((ring - ph.feet[..., 2:3]).abs() <= 0.01).all()
    assert (terrain_env.transition(ph, ph) == 0).all()  # and can stand still
