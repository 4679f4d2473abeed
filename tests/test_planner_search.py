"""The LP-search crawl (planner/search.py, issue 12): it takes what the LP accepts, looks one
phase ahead, lifts another leg where the crawl's is stuck, and crosses Temple-Ascent's gaps."""

import dataclasses

import pytest
import torch

from deepgait_warp.cli import main
from deepgait_warp.planner.actions import action_names
from deepgait_warp.planner.baselines import HeightmapCrawl, baseline_env_config
from deepgait_warp.planner.config import default_config, load_env_terrain
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED, evaluate_policy
from deepgait_warp.planner.search import SEARCH_STEP_X_RANGE_M, SearchCrawl, search_baseline, search_env_config
from deepgait_warp.planner.sections import select_sections, with_phase_budget
from deepgait_warp.planner.terrain_view import TerrainView
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE

LH = 2


class Rule:
    """A transition check that accepts what ``accept(prev, nxt)`` (N,) bool says."""

    def __init__(self, accept):
        self.accept = accept
        self.calls = 0

    def __call__(self, prev, nxt):
        self.calls += 1
        return torch.where(self.accept(prev, nxt), FEASIBLE, INFEASIBLE).to(torch.int64)


def _env(accept, n: int = 6, seed: int = 2):
    cfg = search_env_config(default_config("flat_world", num_envs=n, seed=seed))
    env = PlannerEnv(cfg, transition=Rule(accept))
    return env, SearchCrawl(cfg.action, env.max_episode_length, cfg.episode.gap_depth_m).bind(env)


def _lifts(prev, nxt):
    return prev.contacts.all(1) & (nxt.contacts.sum(1) == 3)


def test_where_the_lp_accepts_everything_the_search_is_the_heightmap_crawl():
    env, search = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool))
    crawl = HeightmapCrawl(env.cfg.action, env.max_episode_length, env.cfg.episode.gap_depth_m, lead_m=search.lead_m)
    obs = env.get_observations()
    for _ in range(6):  # lifts and landings
        a = search(obs)
        assert torch.equal(a, crawl(obs))
        obs, _, _, _ = env.step(a)


def test_a_lift_the_lp_refuses_at_the_neutral_base_is_retried_slower():
    # lifts only at a switch time above 0.7 s (the slow variant decodes to 0.8 s)
    env, search = _env(lambda prev, nxt: ~_lifts(prev, nxt) | (nxt.t_switch > 0.7))
    a = search(env.get_observations())
    ts = action_names(env.cfg.action).index("t_switch")
    assert torch.all(a[:, ts] == search.slow_t_switch)
    _, _, dones, _ = env.step(a)
    assert not dones.any() and torch.all(env.last_info["status"] == FEASIBLE)


def test_the_search_looks_one_phase_ahead_for_a_lift_that_leaves_a_landing_open():
    # every lift is accepted, but a landing only after a slow (t_switch > 0.7 s) three-foot phase
    def accept(prev, nxt):
        landing = (prev.contacts.sum(1) == 3) & nxt.contacts.all(1)
        return ~landing | (prev.t_switch > 0.7)

    env, search = _env(accept)
    obs = env.get_observations()
    a = search(obs)
    ts = action_names(env.cfg.action).index("t_switch")
    assert torch.all(a[:, ts] == search.slow_t_switch)  # the neutral lift would be accepted too
    obs, _, dones, _ = env.step(a)
    obs, _, dones, _ = env.step(search(obs))
    assert not dones.any() and torch.all(env.last_info["status"] == FEASIBLE)


def test_where_the_crawl_s_leg_cannot_lift_another_one_does():
    env, search = _env(lambda prev, nxt: ~(_lifts(prev, nxt) & ~nxt.contacts[:, LH]))
    obs = env.get_observations()
    a = search(obs)
    _, _, dones, _ = env.step(a)
    assert not dones.any()
    proposal = env.last_info["proposal"]
    assert torch.all(proposal.contacts[:, LH]) and torch.all(proposal.contacts.sum(1) == 3)
    assert search.other_leg_lifts == env.num_envs


def test_nothing_feasible_proposes_the_first_candidate_and_the_env_refuses_it():
    env, search = _env(lambda prev, nxt: torch.zeros(prev.num, dtype=torch.bool))
    crawl = HeightmapCrawl(env.cfg.action, env.max_episode_length, env.cfg.episode.gap_depth_m, lead_m=search.lead_m)
    obs = env.get_observations()
    a = search(obs)
    assert torch.equal(a, crawl(obs))
    _, _, dones, _ = env.step(a)
    assert dones.all() and torch.all(env.last_info["status"] == INFEASIBLE)


def test_the_search_needs_its_env():
    cfg = default_config("flat_world", num_envs=2)
    search = SearchCrawl(cfg.action, 50, cfg.episode.gap_depth_m)
    env = PlannerEnv(cfg)
    with pytest.raises(RuntimeError, match="bind"):
        search(env.get_observations())


def test_the_search_env_differs_only_in_its_step_range_and_draws_the_same_episodes():
    cfg = default_config("temple_ascent", num_envs=16, seed=SECTION_EVAL_SEED)
    search_cfg = search_env_config(cfg)
    assert search_cfg.action.foot_step_x_range_m == SEARCH_STEP_X_RANGE_M
    assert dataclasses.replace(search_cfg.action, foot_step_x_range_m=cfg.action.foot_step_x_range_m) == \
        baseline_env_config(cfg).action
    view = TerrainView(load_env_terrain(cfg))
    (section,) = select_sections(view.terrain, "gaps")
    a, b = PlannerEnv(baseline_env_config(cfg), view=view, section=section), PlannerEnv(search_cfg, view=view, section=section)
    assert torch.equal(a.phase.feet, b.phase.feet) and torch.equal(a.goal, b.goal)


def test_the_search_baseline_flag_is_refused_where_it_has_no_table(capsys):
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--course", "--search-baseline"]) == 2
    assert "--search-baseline: only with --section or --sections" in capsys.readouterr().err
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--section", "gaps", "--search-baseline",
                 "--no-baselines"]) == 2
    assert "not with --no-baselines" in capsys.readouterr().err


@pytest.mark.slow
def test_the_search_crawl_crosses_temple_ascent_s_gaps_where_the_heightmap_crawl_does_not():
    cfg = default_config("temple_ascent", num_envs=12, seed=SECTION_EVAL_SEED)
    view = TerrainView(load_env_terrain(cfg))
    (section,) = select_sections(view.terrain, "gaps")
    cfg = with_phase_budget(cfg, section)
    search, search_cfg = search_baseline(cfg, cfg.episode.max_phases)
    found = evaluate_policy(search, search_cfg, PlannerEnv(search_cfg, view=view, section=section))
    crawl_cfg = baseline_env_config(cfg)
    crawl = HeightmapCrawl(crawl_cfg.action, crawl_cfg.episode.max_phases, crawl_cfg.episode.gap_depth_m)
    blind = evaluate_policy(crawl, crawl_cfg, PlannerEnv(crawl_cfg, view=view, section=section))
    assert found["esr"] >= 0.25, found
    assert blind["esr"] == 0.0, blind
    assert found["infeasible_rate"] <= 0.1, found
