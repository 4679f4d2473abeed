"""Whole courses (planner/course.py): waypoints, continuing episodes, where courses fail, the CLI."""

import dataclasses
import json

import pytest
import torch

from deepgait_warp.cli import main
from deepgait_warp.errors import UserInputError
from deepgait_warp.planner.config import default_config
from deepgait_warp.planner.course import GOAL_LANDING, CourseSampler, course_waypoints, failure_section
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.sections import course_sections
from deepgait_warp.planner.terrain_view import TerrainView
from deepgait_warp.terrain import load_terrain


@pytest.fixture(scope="module")
def temple_view():
    return TerrainView(load_terrain("temple_ascent", 0))


def test_waypoints_are_standing_poses_from_the_start_to_the_goal_region(temple_view):
    starts = torch.tensor([[1.0, 0.3, 0.0], [1.5, -0.4, 0.0]])
    wp, count = course_waypoints(temple_view, starts, axis=0, spacing_m=1.5, seed=7)
    assert wp.shape[0] == 2 and wp.shape[1] >= 15 and bool((count == wp.shape[1]).all())
    gaps = (wp[:, 1:, 0] - wp[:, :-1, 0])
    # forward; 1.5 m apart except where the nearest standing pose to a point lies off it (over the
    # gap field none stands between the gaps)
    assert (gaps > 0.5).all() and (gaps < 2.5).all() and (gaps - 1.5).abs().median() < 0.2
    # each robot's first waypoint a spacing ahead of its own start, not of the others'
    assert ((wp[:, 0, 0] - starts[:, 0]) > 1.0).all()
    (goal,) = temple_view.regions["goal"]
    assert ((wp[:, -1, 0] >= goal[0]) & (wp[:, -1, 0] <= goal[2])).all()
    # from the pool of standing poses, on the start's line across the course where poses stand there
    assert ((wp[:, :, 1] - starts[:, None, 1]).abs().median() < 0.2)


def test_waypoints_walk_onto_a_narrow_section_along_its_middle(temple_view):
    # starts far to either side of the bridge (|y| <= 0.35 m): its approach, the bridge and the
    # landing past it are walked from the bridge's line; the stairs and gaps from the start's own
    (bridge,) = temple_view.regions["bridge"]
    x0, y0, x1, y1 = bridge
    starts = torch.tensor([[1.5, 1.2, 0.0], [1.5, -1.0, 0.0]])
    for mode in ("spaced", "landings"):
        wp, count = course_waypoints(temple_view, starts, axis=0, spacing_m=1.5, seed=7, mode=mode)
        for i in range(2):
            kept = wp[i, :int(count[i])]
            around = (kept[:, 0] >= x0 - 0.5) & (kept[:, 0] <= x1 + 0.5)
            assert int(around.sum()) >= 2, (mode, kept[:, :2])
            assert bool((kept[around, 1].abs() <= 0.35).all()), (mode, kept[around, :2])
            before = kept[:, 0] < 9.0  # stairs up and the gap field
            assert bool(((kept[before, 1] - starts[i, 1]).abs() < 0.4).all()), (mode, kept[before, :2])


def test_landing_waypoints_chain_the_section_crossings(temple_view):
    from deepgait_warp.planner.sections import LANDING_REGIONS

    starts = torch.tensor([[1.0, 0.3, 0.0], [1.5, -0.4, 0.0]])
    wp, count = course_waypoints(temple_view, starts, axis=0, spacing_m=1.5, seed=7, mode="landings")
    landings = [r for name in LANDING_REGIONS for r in temple_view.regions.get(name, ())]
    for i in range(2):
        kept = wp[i, :int(count[i])]
        for x, y, _ in kept.tolist():
            assert any(min(r[0], r[2]) <= x <= max(r[0], r[2]) and min(r[1], r[3]) <= y <= max(r[1], r[3])
                       for r in landings)
        steps = kept[1:, 0] - kept[:-1, 0]
        assert bool((steps > 0.0).all())                # forward, no pose twice
        assert float(steps.max()) > 2.5                  # a leg crosses a whole section
        assert torch.equal(wp[i, int(count[i]):], kept[-1:].expand(wp.shape[1] - int(count[i]), 3))
    with pytest.raises(UserInputError, match="--waypoints: 'roads' is not allowed"):
        course_waypoints(temple_view, starts, axis=0, spacing_m=1.5, seed=7, mode="roads")


def test_course_starts_face_along_the_course_within_the_attitude_bounds(temple_view):
    cfg = default_config("temple_ascent", num_envs=64, seed=3, feasibility="static")
    episode = dataclasses.replace(cfg.episode, start_region="start", goal_region="")
    sampler = CourseSampler(temple_view, episode, cfg.action, seed=3, axis=0, spacing_m=1.5)
    phase, _ = sampler.sample(64)
    yaw_bound = episode.attitude_bounds_rad[2]
    # the heading that training draws around the goal's direction, here the course's: +x
    assert float(phase.yaw.abs().max()) <= yaw_bound + 1e-6
    assert float(phase.yaw.abs().max()) > 0.5 * yaw_bound  # drawn over the bounds, not all straight
    (start,) = temple_view.regions["start"]
    x = phase.position[:, 0]
    assert bool(((x >= min(start[0], start[2])) & (x <= max(start[0], start[2]))).all())


def test_a_walk_gets_the_training_episodes_phases_per_metre():
    from deepgait_warp.planner.sections import phases_for_walk

    # training: 50 phases for goals up to 2 m away, less the 0.5 m success radius
    assert phases_for_walk(1.5, 50, (1.0, 2.0), 0.5) == 50
    assert phases_for_walk(2.4, 50, (1.0, 2.0), 0.5) == 80
    assert phases_for_walk(0.3, 50, (1.0, 2.0), 0.5) == 50   # never below the training budget
    # a tensor of walks, the same rule element by element (float32 walks as the course measures them included)
    walks = torch.tensor([[1.5, 2.4], [0.3, 3.0]], dtype=torch.float64)
    assert phases_for_walk(walks, 50, (1.0, 2.0), 0.5).tolist() == [[50, 80], [50, 100]]
    legs = torch.rand(6, 5, generator=torch.Generator().manual_seed(0)) * 4.0
    assert phases_for_walk(legs, 50, (1.0, 2.0), 0.5).tolist() == [
        [phases_for_walk(float(d), 50, (1.0, 2.0), 0.5) for d in row] for row in legs]


def test_a_longer_leg_gets_its_lengths_phase_budget_beyond_the_envs_episode():
    """Standing still on legs 2.4 m long times out after the sections' budget for 2.4 m (80 phases),
    not after the env's 50-phase episode: the course renews the episode within the leg."""
    from deepgait_warp.planner.baselines import zero_actions
    from deepgait_warp.planner.course import run_courses

    cfg = default_config("temple_ascent", num_envs=3, seed=7, feasibility="static")
    cfg = dataclasses.replace(cfg, episode=dataclasses.replace(cfg.episode, start_region="start", goal_region=""))
    result = run_courses(zero_actions(cfg.action), cfg, spacing_m=2.4)
    assert result["endings"] == {"time out": 3} and result["mean_waypoints_reached"] == 0.0
    # 2.2-2.4 m to the first waypoints: 74-80 phases (a 50-phase episode ended every course at 50)
    assert result["phase_budget_per_leg_max"] >= 70 and result["mean_phases"] >= 70, result


def test_a_failure_is_named_by_the_next_section_not_yet_crossed(temple_view):
    sections = course_sections(temple_view.terrain, "x")
    by_exit = sorted((max(c.entry_m, c.exit_m), s.name) for s in sections for c in s.crossings)
    first_exit, first = by_exit[0]
    assert failure_section(sections, 0.5, 0) == first == "stairs_up"
    assert failure_section(sections, first_exit + 0.01, 0) == by_exit[1][1]
    assert failure_section(sections, by_exit[-1][0] + 0.1, 0) == GOAL_LANDING


def test_continue_from_keeps_the_phase_and_restarts_the_budget():
    env = PlannerEnv(default_config("flat_world", num_envs=4, seed=0, feasibility="static"))
    env.episode_length_buf[:] = 7
    before = env.phase.position.clone()
    goal = torch.tensor([[9.0, 9.0, 0.0]] * 2)
    env.continue_from(torch.tensor([1, 3]), None, goal)
    assert torch.equal(env.phase.position, before)
    assert env.episode_length_buf.tolist() == [7, 0, 7, 0]
    assert torch.equal(env.goal[[1, 3]], goal)
    # the observation sees the new goal: direction and distance of goal 9,9 from the base
    dist = env.get_observations()["state"][:, 26]
    assert bool((dist[[1, 3]] > dist[[0, 2]]).all())


def test_courses_cli_reports_every_course_and_draws_where_they_end(tmp_path, capsys):
    out = tmp_path / "course.png"
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--course", "--episodes", "4",
                 "--plot", str(out), "--retries", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["courses"] == 4 and result["seed"] == 7 and result["waypoints"] >= 15
    failed = sum(result["failures_by_section"].values())
    assert failed + round(result["completed_rate"] * 4) == 4
    assert sum(result["endings"].values()) == failed
    # one record per course: where it ended, heading for which waypoint
    records = result["records"]
    assert len(records) == 4
    for name, count in result["failures_by_section"].items():
        assert sum(r["section"] == name for r in records) == count
    for r in records:
        assert r["completed"] or (r["ending"] in ("infeasible", "solver failed", "time out")
                                  and len(r["end_xy_m"]) == 2 and r["end_to_waypoint_m"] >= 0.0)
    # each leg its length's budget by the sections' phases per metre: 50 for 1.5 m legs, more in the gap field
    assert result["phase_budget_per_leg_min"] == 50 and 60 <= result["phase_budget_per_leg_max"] <= 120
    # starts face along the course: the shipped planner climbs the first stairs on most courses
    assert result["failures_by_section"]["stairs_up"] <= 1
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the baselines walk the same courses: same starts, same waypoints
    assert set(result["baselines"]) == {"zero actions", "scripted crawl", "heightmap crawl"}  # no search unless asked
    zero = result["baselines"]["zero actions"]
    assert zero["completed_rate"] == 0.0 and zero["waypoints"] == result["waypoints"]
    assert zero["endings"] == {"time out": 4}  # standing still reaches no waypoint
    # the policy with LP-checked retries on the same courses gets at least as far as without
    checked = result["with_retries"]
    assert checked["retries"] == 2 and checked["waypoints"] == result["waypoints"]
    assert checked["mean_waypoints_reached"] >= result["mean_waypoints_reached"]


def test_course_options_are_checked(capsys):
    assert main(["eval", "planner", "--terrain", "flat_world", "--course"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'flat_world' has no course" in err[0] and "temple_ascent" in err[0]
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--plot", "x.png"]) == 2
    assert "only with --course" in capsys.readouterr().err
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--waypoints", "landings"]) == 2
    assert "only with --course" in capsys.readouterr().err
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--course", "--plot", "x.jpg"]) == 2
    assert "must end in .png" in capsys.readouterr().err
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--course", "--spacing", "9"]) == 2
    assert "--spacing" in capsys.readouterr().err
