"""Planner episodes by terrain section (issue 12): table, geometry, baselines, CLI."""

import json

import pytest
import torch

from deepgait_warp.cli import main
from deepgait_warp.errors import UserInputError
from deepgait_warp.planner.actions import action_dim, decode_actions
from deepgait_warp.planner.baselines import ScriptedCrawl, zero_actions
from deepgait_warp.planner.config import default_config
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED, evaluate_policy
from deepgait_warp.planner.sections import (LANDING_REGIONS, Crossing, Section, section_pairs,
                                            terrain_sections)
from deepgait_warp.planner.terrain_view import TerrainView
from deepgait_warp.terrain import load_terrain
from deepgait_warp.terrain.scenario import list_scenarios

_VIEWS: dict[str, TerrainView] = {}


def _view(name: str) -> TerrainView:
    if name not in _VIEWS:
        _VIEWS[name] = TerrainView(load_terrain(name))
    return _VIEWS[name]


def _section_env(terrain: str, section: Section, n: int = 24, seed: int = 3, **overrides) -> PlannerEnv:
    cfg = default_config(terrain, num_envs=n, seed=seed, feasibility="static", **overrides)
    return PlannerEnv(cfg, view=_view(terrain), section=section)


def test_every_registered_terrain_has_sections_from_its_regions():
    for name in list_scenarios():
        terrain = load_terrain(name)
        table = terrain_sections(terrain)
        assert table, name
        # every obstacle region of the terrain is crossed by some section
        regions = {s.region for s in table.values()}
        obstacles = {r for r, rects in terrain.regions.items() if rects and r not in LANDING_REGIONS}
        assert obstacles <= regions, (name, obstacles - regions)
    assert list(terrain_sections(load_terrain("temple_ascent"))) == [
        "stairs_up", "stairs_down", "gaps", "stepping_stones", "bridge"]
    assert set(terrain_sections(load_terrain("random_stairs"))) == {"step_up", "step_down", "step_level"}
    assert list(terrain_sections(load_terrain("flat_world"))) == ["flat"]


def _along(xy: torch.Tensor, c: Crossing) -> torch.Tensor:
    """Coordinate along the crossing's walking direction (increases towards the goal)."""
    return c.direction * xy[..., c.axis]


@pytest.mark.parametrize("terrain", ["temple_ascent", "random_stairs"])
def test_episodes_start_before_the_section_and_have_goals_beyond_it(terrain):
    view = _view(terrain)
    for section in terrain_sections(view.terrain).values():
        env = _section_env(terrain, section)
        radius = env.cfg.episode.success_radius_m
        base, feet, goal = env.phase.position[:, :2], env.phase.feet[..., :2], env.goal[:, :2]
        # each episode belongs to one crossing of the section (random stairs: many cell boundaries)
        fits = []
        for c in section.crossings:
            entry, exit_ = c.direction * c.entry_m, c.direction * c.exit_m
            lat = 1 - c.axis
            ok = ((_along(feet, c) < entry).all(1)                    # every foot on the approach
                  & (_along(goal, c) - radius > exit_)                 # a success needs the base past the exit
                  & (base[:, lat] >= c.lateral_m[0]) & (base[:, lat] <= c.lateral_m[1]))
            fits.append(ok)
        assert torch.stack(fits).any(0).all(), section.name


def test_a_success_needs_a_crossing_zero_actions_never_reach_the_goal():
    section = terrain_sections(_view("temple_ascent").terrain)["bridge"]
    env = _section_env("temple_ascent", section, n=8, episode={"max_phases": 20})
    # zero actions decode to the neutral proposal: the same four feet, nothing lands or lifts
    prop, info = decode_actions(torch.zeros(8, action_dim(env.cfg.action)), env.phase, env.view.height_at, env.cfg.action)
    assert prop.contacts.all() and not info["landing"].any()
    assert torch.allclose(prop.feet, env.phase.feet)
    result = evaluate_policy(zero_actions(env.cfg.action), env.cfg, env)
    assert result["esr"] == 0.0 and result["time_out_rate"] == 1.0


def test_baselines_run_on_the_same_episodes():
    section = terrain_sections(_view("flat_world").terrain)["flat"]
    a, b = _section_env("flat_world", section, n=16), _section_env("flat_world", section, n=16)
    assert torch.equal(a.phase.position, b.phase.position) and torch.equal(a.goal, b.goal)
    # the scripted crawl walks: on Flat-World it reaches goals beyond the line it crosses
    result = evaluate_policy(ScriptedCrawl(b.cfg.action, b.max_episode_length), b.cfg, b)
    assert result["esr"] > 0.5


def test_a_section_without_standing_room_is_named():
    terrain = _view("temple_ascent").terrain
    nowhere = Section("nowhere", "pit", (Crossing(0, +1, 60.0, 61.0, (-2.0, 2.0)),))
    import numpy as np

    with pytest.raises(UserInputError, match="section 'nowhere'.*no valid standing start"):
        section_pairs(terrain, nowhere, np.random.default_rng(0))


def test_unknown_section_exits_2_naming_the_allowed_ones(capsys):
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--section", "bogus"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("deepgait: error:")
    assert "'bogus'" in err[0] and "stairs_up" in err[0] and "bridge" in err[0]
    assert main(["eval", "planner", "--terrain", "flat_world", "--no-baselines"]) == 2
    assert "--no-baselines" in capsys.readouterr().err


def test_section_table_as_json_on_a_held_out_seed(capsys):
    assert main(["eval", "planner", "--terrain", "flat_world", "--section", "flat", "--episodes", "4",
                 "--feasibility", "static", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["seed"] == SECTION_EVAL_SEED != result["training_seed"] == 0
    assert [r["policy"] for r in result["rows"]] == ["policy", "zero actions", "scripted crawl", "heightmap crawl"]
    for row in result["rows"]:
        assert row["section"] == "flat" and row["episodes"] == 4
        ends = row["esr"] + row["infeasible_rate"] + row["solver_failed_rate"] + row["time_out_rate"]
        assert abs(ends - 1.0) < 1e-6 and row["phase_budget"] >= 50 and "mean_phases_to_goal" in row
    # without --section the mixed ESR keeps its seed 0
    assert main(["eval", "planner", "--terrain", "flat_world", "--episodes", "4", "--feasibility", "static",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["seed"] == 0


# Regression floors for the shipped planners, per section (held-out seed, LP transitions). They
# sit a few points under the measured figures at 300 episodes (docs/results.md, "Stairs in the
# LP": 100 % flat; Random-Stairs steps up / down / level 99.7 / 100 / 100 % after its fine-tuning
# under the base-frame CoM box, "The Random-Stairs planner fine-tuned on crossings"; Temple-Ascent stairs up / down and bridge 98.0 / 96.0 / 95.7 %
# with 0.45 m steps, "The LP-search crawl cloned into the Temple-Ascent planner"),
# so a change that costs a policy its crossings fails CI. Temple-Ascent's gaps and stepping
# stones are at 0 % and have no floor yet.
SECTION_ESR_FLOORS = {
    "flat_world": {"flat": 0.95},
    "random_stairs": {"step_up": 0.95, "step_down": 0.95, "step_level": 0.95},
    "temple_ascent": {"stairs_up": 0.92, "stairs_down": 0.92, "bridge": 0.92},
}


@pytest.mark.slow
@pytest.mark.parametrize("terrain", sorted(SECTION_ESR_FLOORS))
def test_shipped_planners_cross_their_sections(terrain):
    from deepgait_warp.planner.evaluate import evaluate_sections
    from deepgait_warp.learning.shipped import resolve_policy
    from deepgait_warp.planner.policy import load_planner_policy

    policy = load_planner_policy(resolve_policy(None, "planner", terrain))
    esr = {}
    for section in SECTION_ESR_FLOORS[terrain]:
        result = evaluate_sections(policy, policy.meta, terrain, section, 100, SECTION_EVAL_SEED, baselines=True)
        esr |= {(r["section"], r["policy"]): r["esr"] for r in result["rows"]}
    for section, floor in SECTION_ESR_FLOORS[terrain].items():
        assert esr[(section, "policy")] >= floor, (terrain, section, esr[(section, "policy")])
        # a success needs motion: standing still never crosses, and the policy beats it
        assert esr[(section, "zero actions")] == 0.0


# The heightmap crawl (planner/baselines.py), the model-based planner, in its own decoding (the
# base tilted with the ground): floors under its figures (docs/results.md, "Stairs in the LP":
# 61.0 / 63.7 / 63.3 % at 300 episodes, seed 7; stairs down 53 % on this test's 100 episodes).
CRAWL_ESR_FLOORS = {"stairs_up": 0.45, "stairs_down": 0.45, "bridge": 0.45}


@pytest.mark.slow
def test_the_heightmap_crawl_climbs_and_descends_temple_ascents_stairs():
    """With the LP's CoM box turning with the base and the base tilted with the ground, a scripted
    planner crosses the flights of stairs that no planner crossed with the level box (0 %)."""
    from deepgait_warp.planner.baselines import HeightmapCrawl, baseline_env_config
    from deepgait_warp.planner.config import load_env_terrain
    from deepgait_warp.planner.sections import select_sections, with_phase_budget

    for name, floor in CRAWL_ESR_FLOORS.items():
        cfg = baseline_env_config(default_config("temple_ascent", num_envs=100, seed=SECTION_EVAL_SEED))
        (section,) = select_sections(load_env_terrain(cfg), name)
        cfg = with_phase_budget(cfg, section)
        crawl = HeightmapCrawl(cfg.action, cfg.episode.max_phases, cfg.episode.gap_depth_m)
        result = evaluate_policy(crawl, cfg, PlannerEnv(cfg, section=section))
        assert result["esr"] >= floor, (name, result["esr"])


@pytest.mark.slow
def test_the_shipped_random_stairs_planner_crosses_steps_on_a_layout_it_never_saw():
    """Held-out terrain: layout 3 (the policy trained on layout 0). Measured 99.3 / 100 / 100 % (up /
    down / level, 300 episodes, seed 7) after the fine-tuning on crossings (docs/results.md); the
    floor sits under it."""
    from deepgait_warp.planner.evaluate import evaluate_sections
    from deepgait_warp.learning.shipped import resolve_policy
    from deepgait_warp.planner.policy import load_planner_policy

    policy = load_planner_policy(resolve_policy(None, "planner", "random_stairs"))
    from deepgait_warp.learning.run_config import env_table_of

    assert env_table_of(policy.meta, "planner")["terrain_seed"] == 0
    result = evaluate_sections(policy, policy.meta, "random_stairs", "all", 100, SECTION_EVAL_SEED,
                               baselines=False, terrain_seed=3)
    assert result["terrain_seed"] == 3
    esr = {r["section"]: r["esr"] for r in result["rows"]}
    assert set(esr) == {"step_up", "step_down", "step_level"}
    assert min(esr.values()) >= 0.95, esr


def test_training_draws_a_share_of_its_episodes_as_crossings():
    """episode.section_share: that share of episodes starts on a section's approach with its goal
    beyond the exit; the rest are the usual 1-2 m episodes. Evaluation draws none of them."""
    from deepgait_warp.config import to_dict
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.sections import terrain_sections

    terrain = load_terrain("temple_ascent")
    gaps = terrain_sections(terrain)["gaps"]
    (crossing,) = gaps.crossings
    n = 200
    cfg = default_config("temple_ascent", num_envs=n, seed=5, feasibility="static",
                         episode={"section_share": 0.5, "sections": "gaps"})
    env = PlannerEnv(cfg, view=_view("temple_ascent"))
    along = crossing.axis
    before = (env.phase.position[:, along] - crossing.entry_m) * crossing.direction < 0
    beyond = (env.goal[:, along] - crossing.exit_m) * crossing.direction > 0
    crossing_share = float((before & beyond).double().mean())
    assert 0.35 < crossing_share < 0.65, crossing_share
    distance = (env.goal[:, :2] - env.phase.position[:, :2]).norm(dim=1)
    assert bool((distance[~(before & beyond)] <= cfg.episode.goal_distance_range_m[1] + 0.01).all())
    assert env_config_for({"env_config": to_dict(cfg)}, "temple_ascent", 4, 0).episode.section_share == 0.0


def test_an_unknown_training_section_is_named():
    cfg = default_config("temple_ascent", num_envs=4, seed=5, feasibility="static",
                         episode={"section_share": 0.5, "sections": "gapz"})
    with pytest.raises(UserInputError, match="gapz"):
        PlannerEnv(cfg, view=_view("temple_ascent"))


def test_evaluation_keeps_the_default_phase_budget_whatever_the_training_used():
    from deepgait_warp.config import to_dict
    from deepgait_warp.planner.evaluate import env_config_for

    trained = default_config("temple_ascent", episode={"section_share": 0.5, "max_phases": 150})
    cfg = env_config_for({"env_config": to_dict(trained)}, "temple_ascent", 4, 0)
    assert cfg.episode.max_phases == default_config("temple_ascent").episode.max_phases
    assert cfg.episode.section_share == 0.0


def _crawl_obs(gap_x_m=None):
    """One robot, level, in the crawl's own stance, LF lifted, goal straight ahead; the ground 0.5 m under the base, with a
    gap (ground 1 m under the base) over base-frame x in gap_x_m."""
    from tensordict import TensorDict

    from deepgait_warp.robot.reach import start_stance_feet_xy

    state = torch.zeros(1, 29)
    state[0, 0:3] = torch.tensor([0.0, 0.0, -1.0])  # gravity in the base frame
    feet = torch.cat([start_stance_feet_xy("reach").float(), torch.full((4, 1), -0.5)], -1)
    state[0, 6:18] = feet.reshape(12)
    state[0, 18:22] = torch.tensor([0.0, 1.0, 1.0, 1.0])  # LF in the air
    state[0, 24:26] = torch.tensor([1.0, 0.0])
    hmap = torch.full((1, 1, 32, 32), -0.5)
    centres = (torch.arange(32) - 15.5) * 0.04
    if gap_x_m is not None:
        inside = (centres >= gap_x_m[0]) & (centres <= gap_x_m[1])
        hmap[0, 0, inside, :] = -1.0
    return TensorDict({"heightmap": hmap, "state": state}, batch_size=[1]), feet, centres


def test_the_heightmap_crawl_steps_short_of_a_gap_onto_flat_ground():
    from deepgait_warp.planner.baselines import LEAD_M, HeightmapCrawl
    from deepgait_warp.planner.config import ActionConfig

    crawl = HeightmapCrawl(ActionConfig(), max_phases=50, gap_depth_m=0.2)
    obs, feet, centres = _crawl_obs()
    nominal = torch.tensor([feet[0, 0] + LEAD_M, feet[0, 1]]) - feet[0, :2]
    step = crawl.landing_steps(obs, 0, torch.zeros(1, 2))[0]
    assert (step - nominal).norm() <= 0.02 * 2**0.5 + 1e-6  # flat: the grid step nearest the nominal one
    # a gap under the nominal foothold (and 8 cm either side): the foot lands on flat ground beside it
    target_x = float(feet[0, 0] + nominal[0])
    gap = (target_x - 0.08, target_x + 0.08)
    obs, _, _ = _crawl_obs(gap)
    step = crawl.landing_steps(obs, 0, torch.zeros(1, 2))[0]
    landing_x = float(feet[0, 0] + step[0])
    cell = int(torch.argmin((centres - landing_x).abs()))
    for neighbour in (cell - 1, cell, cell + 1):  # the cell and its neighbours are ground, not gap
        assert not gap[0] <= float(centres[neighbour]) <= gap[1]
    # the blind crawl would have stepped into it
    blind = ScriptedCrawl(ActionConfig(), max_phases=50)
    assert blind.landing_steps(obs, 0, nominal[None])[0].tolist() == nominal.tolist()


def test_terrain_variants_load_as_variants_of_a_registered_terrain():
    from pathlib import Path

    from deepgait_warp.terrain.scenario import SCENARIO_DIR, load_scenario, scenario_names

    files = sorted((SCENARIO_DIR / "variants").glob("*.toml"))
    assert len(files) >= 6
    for path in files:
        scenario = load_scenario(str(path))
        assert scenario.kind in scenario_names(), path.name  # a variant of a registered terrain
        default = load_scenario(scenario.kind)
        assert scenario.config != default.config, path.name  # it changes something
        assert Path(path).stem.startswith(scenario.kind)


def test_held_out_layouts_and_variants_reach_the_section_table(capsys):
    from deepgait_warp.terrain.scenario import SCENARIO_DIR

    variants = SCENARIO_DIR / "variants"
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--section", "bridge", "--episodes", "4",
                 "--feasibility", "static", "--no-baselines", "--terrain-seed", "3", "--json",
                 "--terrain-file", str(variants / "temple_ascent_risers_0.18.toml")]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["terrain_seed"] == 3 and result["terrain_file"].endswith("temple_ascent_risers_0.18.toml")
    # a variant of another terrain, or no file at all: one line, exit 2
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--terrain-file",
                 str(variants / "random_stairs_steps_0.20.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "random_stairs scenario" in err[0] and "temple_ascent" in err[0]
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--terrain-file", "nowhere.toml"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_the_heightmap_crawl_reads_feet_in_the_heightmap_s_yaw_frame():
    """Feet come in the full base frame; the heightmap is yaw-aligned: a tilted base's feet are
    turned back by the roll and pitch the observed gravity gives."""
    from deepgait_warp.planner.baselines import _yaw_frame_from_base
    from deepgait_warp.frames import rpy_to_matrix

    rot = rpy_to_matrix(torch.tensor([[0.1, -0.07, 0.4]]))
    foot_world = torch.tensor([[[0.3, 0.2, -0.5]]])
    state = torch.zeros(1, 29)
    state[0, :3] = rot[0].T @ torch.tensor([0.0, 0.0, -1.0])
    foot_base = torch.einsum("nji,nkj->nki", rot, foot_world)
    yaw_only = rpy_to_matrix(torch.tensor([[0.0, 0.0, 0.4]]))
    expected = torch.einsum("nji,nkj->nki", yaw_only, foot_world)
    torch.testing.assert_close(_yaw_frame_from_base(state, foot_base), expected, atol=1e-6, rtol=0)


def test_plot_plan_draws_a_crossing_of_one_section(tmp_path, capsys):
    out = tmp_path / "bridge.png"
    assert main(["plot", "plan", "--terrain", "flat_world", "--section", "flat", "--out", str(out),
                 "--feasibility", "static"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "phases" in capsys.readouterr().out
    assert main(["plot", "plan", "--terrain", "flat_world", "--section", "all", "--out", str(out)]) == 2
    assert "one section" in capsys.readouterr().err
    assert main(["plot", "plan", "--terrain", "flat_world", "--section", "bogus", "--out", str(out)]) == 2
    assert "'bogus'" in capsys.readouterr().err


def test_plot_plan_draws_a_baseline_and_refuses_an_unknown_one(tmp_path, capsys):
    out = tmp_path / "crawl.png"
    for baseline in ("heightmap crawl", "LP-search crawl"):
        out.unlink(missing_ok=True)
        assert main(["plot", "plan", "--terrain", "flat_world", "--section", "flat", "--baseline", baseline,
                     "--out", str(out), "--feasibility", "static"]) == 0
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "success" in capsys.readouterr().out
    assert main(["plot", "plan", "--terrain", "flat_world", "--baseline", "teleport", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'teleport' is not a baseline" in err[0] and "'heightmap crawl'" in err[0]


def test_every_section_gets_its_own_phase_budget():
    """The budget of a section comes from its own crossings, whatever ran before it (the baselines
    run in their own config: it must not leak into the next section's)."""
    from deepgait_warp.planner.config import load_env_terrain
    from deepgait_warp.planner.evaluate import evaluate_sections
    from deepgait_warp.planner.sections import phase_budget, select_sections

    cfg = default_config("temple_ascent")
    ep = cfg.episode
    expected = {s.name: phase_budget(s, ep.max_phases, ep.goal_distance_range_m, ep.success_radius_m)
                for s in select_sections(load_env_terrain(cfg), "all")}
    result = evaluate_sections(zero_actions(cfg.action), None, "temple_ascent", "all", 2, SECTION_EVAL_SEED,
                               feasibility="static")
    assert {r["section"]: r["phase_budget"] for r in result["rows"]} == expected
    assert max(expected.values()) < 200


def test_an_episode_span_runs_from_the_farthest_start_to_the_farthest_goal_either_way():
    from deepgait_warp.planner.sections import APPROACH_M, BEYOND_M, Crossing, Section

    forward = Crossing(axis=0, direction=+1, entry_m=2.0, exit_m=3.0, lateral_m=(-0.35, 0.35))
    backward = Crossing(axis=0, direction=-1, entry_m=3.0, exit_m=2.0, lateral_m=(-2.0, 2.0))
    section = Section("s", "r", (forward, backward))
    assert section.episode_span_m(forward) == pytest.approx((2.0 - APPROACH_M[1], 3.0 + BEYOND_M[1]))
    assert section.episode_span_m(backward) == pytest.approx((2.0 - BEYOND_M[1], 3.0 + APPROACH_M[1]))
    # less the side margins (the bridge: 5 cm either side of its middle); a strip narrower than the
    # two margins: its middle line
    assert forward.episode_lateral_m == pytest.approx((-0.05, 0.05))
    assert backward.episode_lateral_m == pytest.approx((-1.7, 1.7))
    narrow = Crossing(axis=1, direction=+1, entry_m=0.0, exit_m=1.0, lateral_m=(0.75, 1.25))
    assert narrow.episode_lateral_m == (1.0, 1.0)
