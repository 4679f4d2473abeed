"""The LP-search crawl (planner/search.py, issue 12): it takes what the LP accepts, looks one
phase ahead, lifts another leg where the crawl's is stuck, and crosses Temple-Ascent's gaps."""

import dataclasses
import json

import pytest
import torch

from deepgait_warp.cli import main
from deepgait_warp.frames import rotate_xy_by_yaw, wrap_angle
from deepgait_warp.planner.actions import action_names, action_value, decode_actions, num_contact_logits
from deepgait_warp.planner.baselines import HeightmapCrawl, baseline_env_config
from deepgait_warp.planner.config import default_config, load_env_terrain
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED, evaluate_policy
from deepgait_warp.planner.search import (SEARCH_MIN_GAIN_M, SEARCH_NAME, SEARCH_STEP_X_RANGE_M, SEARCH_STEP_Y_RANGE_M,
                                          SearchCrawl, search_baseline, search_env_config)
from deepgait_warp.planner.sections import select_sections, with_phase_budget
from deepgait_warp.planner.terrain_view import TerrainView
from deepgait_warp.robot.anymal_b import LEG_NAMES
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


def _env(accept, n: int = 6, seed: int = 2, turn_rad: float = 0.0, step_y_range_m=SEARCH_STEP_Y_RANGE_M,
         **search_kwargs):
    cfg = search_env_config(default_config("flat_world", num_envs=n, seed=seed), step_y_range_m=step_y_range_m)
    env = PlannerEnv(cfg, transition=Rule(accept))
    return env, SearchCrawl(cfg.action, env.max_episode_length, cfg.episode.gap_depth_m, turn_rad=turn_rad,
                            **search_kwargs).bind(env)


def _dyaw(env, actions):
    i = action_names(env.cfg.action).index("base_dyaw")
    return action_value(actions[:, i], env.cfg.action.base_dyaw_range_rad)


def _heading_error(env):
    to_goal = env.goal[:, :2] - env.phase.position[:, :2]
    return torch.remainder(torch.atan2(to_goal[:, 1], to_goal[:, 0]) - env.phase.yaw + torch.pi, 2 * torch.pi) - torch.pi


def _lifts(prev, nxt):
    return prev.contacts.all(1) & (nxt.contacts.sum(1) == 3)


def test_where_the_lp_accepts_everything_the_search_without_turning_is_the_heightmap_crawl():
    # choosing in order where nothing gains, as the heightmap crawl does (the random escape: below)
    env, search = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), escape_seed=None)
    crawl = HeightmapCrawl(env.cfg.action, env.max_episode_length, env.cfg.episode.gap_depth_m, lead_m=search.lead_m)
    obs = env.get_observations()
    for _ in range(6):  # lifts and landings
        a = search(obs)
        assert torch.equal(a, crawl(obs))
        obs, _, _, _ = env.step(a)


def test_the_search_turns_towards_the_goal_and_lands_on_the_cell_it_chose():
    env, search = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), n=16, seed=3, turn_rad=0.1)
    error = _heading_error(env)
    assert bool((error.abs() > 0.1).any())                         # some starts face away from the goal
    a = search(env.get_observations())
    assert torch.allclose(_dyaw(env, a), error.clamp(-0.1, 0.1), atol=1e-5)
    env.step(a)                                                    # lifted, turned
    obs = env.get_observations()
    leg = (~env.phase.contacts).float().argmax(1)
    assert torch.all(env.phase.contacts.sum(1) == 3)
    rows = torch.arange(env.num_envs)
    steps = torch.stack([search.spread_landing_steps(obs, int(i))[r, 0] for r, i in zip(rows, leg)])  # heightmap frame
    before = env.phase.feet[rows, leg, :2].clone()
    yaw = env.phase.yaw.clone()
    land = search(obs)
    turn = _dyaw(env, land)
    assert bool((turn.abs() > 1e-3).any())
    env.step(land)
    # the step was chosen on the heightmap of the current heading and written in the turned one:
    # the foot lands on the chosen cell (rows whose turned step stays inside the action's ranges)
    turned = rotate_xy_by_yaw(steps, -turn)
    (x_lo, x_hi), (y_lo, y_hi) = env.cfg.action.foot_step_x_range_m, env.cfg.action.foot_step_y_range_m
    inside = (turned[:, 0] >= x_lo) & (turned[:, 0] <= x_hi) & (turned[:, 1] >= y_lo) & (turned[:, 1] <= y_hi)
    assert int(inside.sum()) >= 8
    landed = env.phase.feet[rows, leg, :2]
    assert torch.allclose(landed[inside], (before + rotate_xy_by_yaw(steps, yaw))[inside], atol=1e-4)


def test_the_deployed_gait_lays_its_feet_wider_and_leads_along_the_heading_only():
    """``stance_half_width_m`` widens the nominal stance; ``side_lead_max_m`` 0 leads a landing foot
    along the base heading however far the goal lies to the side (DEPLOYED_SEARCH_OPTIONS)."""
    env, usual = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), n=16, seed=3)
    wide = SearchCrawl(env.cfg.action, env.max_episode_length, env.cfg.episode.gap_depth_m, lead_m=0.2,
                       stance_half_width_m=0.157, side_lead_max_m=0.0).bind(env)
    state = env.get_observations()["state"]
    goal_dir = state[:, 24:26]
    assert bool((goal_dir[:, 1].abs() > 0.2).any())                 # some goals lie well to the side
    n = state.shape[0]
    feet_y = torch.zeros(n, 4, 3)                                   # a level base over a centred stance
    flat = state.clone()
    flat[:, 0:3] = torch.tensor([0.0, 0.0, -1.0])                   # gravity straight down the base z
    for leg in range(4):
        side = 1.0 if leg in (0, 2) else -1.0                        # LF, LH on the left
        nominal = wide.nominal_foothold(flat, feet_y, leg)
        assert torch.allclose(nominal[:, 1], torch.full((n,), side * 0.157), atol=1e-5)
        assert torch.allclose(nominal[:, 0], wide.stance_offsets[leg, 0] + 0.2 * goal_dir[:, 0], atol=1e-5)
        towards_goal = usual.nominal_foothold(flat, feet_y, leg)
        assert torch.allclose(towards_goal[:, 1], usual.stance_offsets[leg, 1] + usual.lead_m * goal_dir[:, 1], atol=1e-5)


def test_t_elapsed_s_and_t_switch_s_time_every_proposed_phase_but_the_slow_lifts():
    """``t_elapsed_s``, ``t_switch_s`` set each proposal's timing; the slow lifts keep their own
    t_switch. Without them the phases are timed by the action ranges' middle."""
    env, timed = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), n=8, seed=3, t_elapsed_s=0.25,
                      t_switch_s=0.55)
    names = action_names(env.cfg.action)
    te, ts = names.index("t_elapsed"), names.index("t_switch")
    obs = env.get_observations()
    for _ in range(4):                      # lifts and landings
        a = timed(obs)
        elapsed = action_value(a[:, te], env.cfg.action.t_elapsed_range_s)
        switch = action_value(a[:, ts], env.cfg.action.t_switch_range_s)
        slow = torch.isclose(a[:, ts], torch.full_like(a[:, ts], timed.slow_t_switch))
        assert torch.allclose(elapsed, torch.full_like(elapsed, 0.25), atol=1e-5)
        assert torch.allclose(switch[~slow], torch.full_like(switch[~slow], 0.55), atol=1e-5)
        obs, _, dones, _ = env.step(a)
        assert not dones.any()
    env2, usual = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), n=8, seed=3)
    a = usual(env2.get_observations())
    middle = sum(env2.cfg.action.t_elapsed_range_s) / 2
    assert torch.allclose(action_value(a[:, te], env2.cfg.action.t_elapsed_range_s), torch.full((8,), middle), atol=1e-5)


def test_lift_timing_times_the_three_foot_phases_alone():
    """``lift_t_elapsed_s``, ``lift_t_switch_s`` time the lifts' three-foot phases (but the slow
    variants' t_switch); the landings keep ``t_elapsed_s``, ``t_switch_s`` (here the ranges' middle)."""
    env, timed = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), n=8, seed=3, lift_t_elapsed_s=0.2,
                      lift_t_switch_s=0.4)
    names = action_names(env.cfg.action)
    te, ts = names.index("t_elapsed"), names.index("t_switch")
    middle = sum(env.cfg.action.t_elapsed_range_s) / 2
    obs = env.get_observations()
    kinds = set()
    for _ in range(4):                      # lifts and landings
        lifting = env.phase.contacts.all(1)
        a = timed(obs)
        elapsed = action_value(a[:, te], env.cfg.action.t_elapsed_range_s)
        switch = action_value(a[:, ts], env.cfg.action.t_switch_range_s)
        slow = torch.isclose(a[:, ts], torch.full_like(a[:, ts], timed.slow_t_switch))
        want_elapsed = torch.where(lifting, 0.2, middle)
        want_switch = torch.where(lifting, 0.4, middle)
        assert torch.allclose(elapsed, want_elapsed, atol=1e-5)
        assert torch.allclose(switch[~slow], want_switch[~slow], atol=1e-5)
        kinds.update(lifting.tolist())
        obs, _, dones, _ = env.step(a)
        assert not dones.any()
    assert kinds == {True, False}


def test_where_the_lp_refuses_every_turn_the_search_goes_straight():
    env, search = _env(lambda prev, nxt: wrap_angle(nxt.yaw - prev.yaw).abs() < 1e-4, n=16, seed=3, turn_rad=0.1)
    assert bool((_heading_error(env).abs() > 1e-3).all())
    obs = env.get_observations()
    for _ in range(4):
        a = search(obs)
        assert torch.all(_dyaw(env, a).abs() < 1e-4)
        obs, _, dones, _ = env.step(a)
        assert not dones.any()


def test_a_lift_the_lp_refuses_at_the_neutral_base_is_retried_slower():
    # lifts only at a switch time above 0.7 s (the slow variant decodes to 0.8 s)
    env, search = _env(lambda prev, nxt: ~_lifts(prev, nxt) | (nxt.t_switch > 0.7))
    a = search(env.get_observations())
    ts = action_names(env.cfg.action).index("t_switch")
    assert torch.all(a[:, ts] == search.slow_t_switch)
    _, _, dones, _ = env.step(a)
    assert not dones.any() and torch.all(env.last_info["status"] == FEASIBLE)


def test_a_lift_the_lp_refuses_at_the_neutral_height_is_retried_from_a_lower_base():
    # lifts only where the base comes down by more than 4 cm (the lowered variant: 6 cm)
    def accept(prev, nxt):
        return ~_lifts(prev, nxt) | (nxt.position[:, 2] < prev.position[:, 2] - 0.04)

    env, search = _env(accept)
    a = search(env.get_observations())
    _, _, dones, _ = env.step(a)
    assert not dones.any() and torch.all(env.last_info["status"] == FEASIBLE)
    # without the lowered variants the envs whose neutral base stays higher are refused
    plain_env, plain = _env(accept)
    plain.lowered_base = None
    _, _, refused, _ = plain_env.step(plain(plain_env.get_observations()))
    h = action_names(env.cfg.action).index("base_height")
    assert bool(refused.any()) and torch.all(a[refused, h] == search.lowered_base), (refused, a[:, h])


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


# Lateral steps within which some of LH's landing candidates stay within ``_lh_lands_short``'s 0.2 m.
SHORT_STEP_Y_RANGE_M = (-0.1, 0.1)


def _lh_lands_short(prev, nxt):
    """Every transition, but LH only lands within 0.2 m of where it lifted off."""
    landing_lh = (prev.contacts.sum(1) == 3) & nxt.contacts.all(1) & ~prev.contacts[:, LH]
    return ~landing_lh | ((nxt.feet[:, LH, :2] - prev.feet[:, LH, :2]).norm(dim=-1) < 0.2)


def test_a_lift_whose_landings_gain_too_little_gives_way_to_another_leg_s():
    env, search = _env(_lh_lands_short, step_y_range_m=SHORT_STEP_Y_RANGE_M)
    search.min_gain_m = 0.25
    obs = env.get_observations()
    obs, _, dones, _ = env.step(search(obs))
    assert not dones.any() and torch.all(env.phase.contacts[:, LH]) and torch.all(env.phase.contacts.sum(1) == 3)
    assert search.other_leg_lifts == env.num_envs
    # the landing then gains at least min_gain_m towards the goal
    before = env.phase.clone()
    _, _, dones, _ = env.step(search(env.get_observations()))
    assert not dones.any() and torch.all(env.last_info["status"] == FEASIBLE)
    landed = ~before.contacts
    to_goal = env.goal[:, :2] - before.position[:, :2]
    gain = ((env.phase.feet[..., :2] - before.feet[..., :2])[landed] * (to_goal / to_goal.norm(dim=-1, keepdim=True))).sum(-1)
    assert torch.all(gain >= 0.25 - 1e-4), gain


def test_where_no_leg_s_landing_gains_enough_the_crawl_s_leg_lifts_as_without_the_rule():
    # with the random escape off (it is tested below)
    env, search = _env(_lh_lands_short, step_y_range_m=SHORT_STEP_Y_RANGE_M, escape_seed=None)
    plain = _env(_lh_lands_short, step_y_range_m=SHORT_STEP_Y_RANGE_M, escape_seed=None)[1]
    plain.min_gain_m, search.min_gain_m = 0.0, 5.0
    obs = env.get_observations()
    assert torch.equal(search(obs), plain(obs))
    obs, _, dones, _ = env.step(search(obs))
    assert not dones.any() and torch.all(~env.phase.contacts[:, LH])


def _landing_gains(env, before, actions):
    """Each env's gain (m) towards the goal of the foot that ``actions`` lands from ``before``."""
    proposal, _ = decode_actions(actions, before, env.view.height_at, env.cfg.action)
    to_goal = env.goal[:, :2] - before.position[:, :2]
    moved = (proposal.feet[..., :2] - before.feet[..., :2])[~before.contacts]
    return (moved * (to_goal / to_goal.norm(dim=-1, keepdim=True))).sum(-1)


def test_a_landing_takes_the_first_feasible_step_that_gains_enough():
    env, search = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool))
    env.step(search(env.get_observations()))
    before, obs = env.phase.clone(), env.get_observations()
    search.min_gain_m = 0.0
    nearest = _landing_gains(env, before, search(obs))
    search.min_gain_m = 0.3
    actions = search(obs)
    gains = _landing_gains(env, before, actions)
    assert bool((nearest < 0.3).any()), nearest          # the nominal step falls short somewhere
    assert torch.all(gains >= 0.3 - 1e-4), gains
    _, _, dones, _ = env.step(actions)
    assert not dones.any() and torch.all(env.phase.contacts.all(1))


def test_where_nothing_gains_the_search_escapes_at_random_reproducibly():
    env, _ = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), n=16)

    def searches():
        out = [SearchCrawl(env.cfg.action, env.max_episode_length, env.cfg.episode.gap_depth_m, turn_rad=0.0,
                           escape_seed=seed).bind(env) for seed in (None, 5, 5, 6)]
        for search in out:
            search.min_gain_m = 10.0                      # no candidate gains that much
        return out

    lifts = [search(env.get_observations()) for search in searches()]
    ordered, drawn, drawn_again, other_seed = lifts
    k = num_contact_logits(env.cfg.action)
    assert len(set(ordered[:, :k].argmax(1).tolist())) == 1     # in order: the crawl's leg everywhere
    assert len(set(drawn[:, :k].argmax(1).tolist())) > 1        # escaping: lifts of other legs too
    assert torch.equal(drawn, drawn_again) and not torch.equal(drawn, other_seed)
    env.step(drawn)
    assert torch.all(env.phase.contacts.sum(1) == 3)
    landings = [search(env.get_observations()) for search in searches()]
    ordered, drawn, drawn_again, other_seed = landings
    assert not torch.equal(ordered, drawn)
    assert torch.equal(drawn, drawn_again) and not torch.equal(drawn, other_seed)


def _long_landing(env, actions):
    """``actions`` with the landing foot's step set to the longest the action allows."""
    names = action_names(env.cfg.action)
    out = actions.clone()
    for row, leg in enumerate((~env.phase.contacts).float().argmax(1).tolist()):
        out[row, names.index(f"{LEG_NAMES[leg]}_step_x")] = 1.0
    return out


@pytest.mark.parametrize("longest_m", [None, 0.35])
def test_nearest_feasible_labels_keep_the_actor_s_choice_where_the_lp_allows_it(longest_m):
    def accept(prev, nxt):
        landing = (prev.contacts.sum(1) == 3) & nxt.contacts.all(1)
        step = (nxt.feet[..., :2] - prev.feet[..., :2]).norm(dim=-1).amax(1)
        return ~landing | (step <= (longest_m or 1e3))

    env, search = _env(accept)
    env.step(search(env.get_observations()))
    before, obs = env.phase.clone(), env.get_observations()
    first = search(obs)
    label = search.nearest_feasible(obs, _long_landing(env, first))
    assert search.prefer is None
    first_gain, label_gain = _landing_gains(env, before, first), _landing_gains(env, before, label)
    assert torch.all(label_gain >= first_gain - 1e-4), (first_gain, label_gain)
    if longest_m is None:
        assert torch.all(label_gain > first_gain + 0.05), (first_gain, label_gain)
    else:
        # the longest step is refused: the label is the feasible step nearest to it
        moved = (decode_actions(label, before, env.view.height_at, env.cfg.action)[0].feet - before.feet)[..., :2]
        assert torch.all(moved.norm(dim=-1).amax(1) <= longest_m + 1e-4)
    _, _, dones, _ = env.step(label)
    assert not dones.any() and torch.all(env.last_info["status"] == FEASIBLE)


def test_nothing_feasible_proposes_the_first_candidate_and_the_env_refuses_it():
    env, search = _env(lambda prev, nxt: torch.zeros(prev.num, dtype=torch.bool))
    crawl = HeightmapCrawl(env.cfg.action, env.max_episode_length, env.cfg.episode.gap_depth_m, lead_m=search.lead_m)
    obs = env.get_observations()
    a = search(obs)
    assert torch.equal(a, crawl(obs))
    _, _, dones, _ = env.step(a)
    assert dones.all() and torch.all(env.last_info["status"] == INFEASIBLE)


def test_a_planning_context_observes_its_phases_as_the_env_does():
    from deepgait_warp.planner.search import PlanningContext

    cfg = default_config("temple_ascent", num_envs=5, seed=1)
    env = PlannerEnv(cfg)
    rows = torch.tensor([3, 0])
    context = PlanningContext(env.phase.select(rows), env.goal[rows], env.episode_length_buf[rows], env.view, cfg,
                              env.transition, env.max_episode_length)
    ours = context.observe(context.phase, context.goal, context.episode_length_buf)
    theirs = env.get_observations()[rows]                 # what the env's planner sees of those rows
    assert context.num_envs == 2
    assert torch.equal(ours["heightmap"], theirs["heightmap"]) and torch.equal(ours["state"], theirs["state"])


def test_the_search_needs_its_env():
    cfg = default_config("flat_world", num_envs=2)
    search = SearchCrawl(cfg.action, 50, cfg.episode.gap_depth_m)
    env = PlannerEnv(cfg)
    with pytest.raises(RuntimeError, match="bind"):
        search(env.get_observations())


def test_the_search_env_differs_only_in_its_step_ranges_and_draws_the_same_episodes():
    cfg = default_config("temple_ascent", num_envs=16, seed=SECTION_EVAL_SEED)
    search_cfg = search_env_config(cfg)
    assert search_cfg.action.foot_step_x_range_m == SEARCH_STEP_X_RANGE_M
    assert search_cfg.action.foot_step_y_range_m == SEARCH_STEP_Y_RANGE_M
    assert dataclasses.replace(search_cfg.action, foot_step_x_range_m=cfg.action.foot_step_x_range_m,
                               foot_step_y_range_m=cfg.action.foot_step_y_range_m) == baseline_env_config(cfg).action
    view = TerrainView(load_env_terrain(cfg))
    (section,) = select_sections(view.terrain, "gaps")
    a, b = PlannerEnv(baseline_env_config(cfg), view=view, section=section), PlannerEnv(search_cfg, view=view, section=section)
    assert torch.equal(a.phase.feet, b.phase.feet) and torch.equal(a.goal, b.goal)


def test_the_search_baseline_flag_is_refused_where_it_has_no_table(capsys):
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--search-baseline"]) == 2
    assert "--search-baseline: only with --section, --sections or --course" in capsys.readouterr().err
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--course", "--search-baseline",
                 "--no-baselines"]) == 2
    assert "not with --no-baselines" in capsys.readouterr().err
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--section", "gaps", "--search-baseline",
                 "--no-baselines"]) == 2
    assert "not with --no-baselines" in capsys.readouterr().err


def _held_out_section(name: str, episodes: int = 12):
    """(env config with the section's phase budget, terrain view, section) of Temple-Ascent's
    section ``name``, on the held-out evaluation seed."""
    cfg = default_config("temple_ascent", num_envs=episodes, seed=SECTION_EVAL_SEED)
    view = TerrainView(load_env_terrain(cfg))
    (section,) = select_sections(view.terrain, name)
    return with_phase_budget(cfg, section), view, section


@pytest.mark.slow
def test_the_search_crawl_walks_the_same_courses_as_the_policy(capsys):
    assert main(["eval", "planner", "--terrain", "temple_ascent", "--course", "--episodes", "2",
                 "--search-baseline", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    search = result["baselines"][SEARCH_NAME]
    assert search["courses"] == 2 and search["waypoints"] == result["waypoints"]
    assert search["mean_waypoints"] == result["mean_waypoints"]
    # it climbs the stairs, where the scripted crawl is refused at the first riser
    assert search["mean_waypoints_reached"] > result["baselines"]["scripted crawl"]["mean_waypoints_reached"]


@pytest.mark.slow
def test_the_search_crawl_crosses_temple_ascent_s_gaps_where_the_heightmap_crawl_does_not():
    cfg, view, section = _held_out_section("gaps")
    search, search_cfg = search_baseline(cfg, cfg.episode.max_phases)
    found = evaluate_policy(search, search_cfg, PlannerEnv(search_cfg, view=view, section=section))
    crawl_cfg = baseline_env_config(cfg)
    crawl = HeightmapCrawl(crawl_cfg.action, crawl_cfg.episode.max_phases, crawl_cfg.episode.gap_depth_m)
    blind = evaluate_policy(crawl, crawl_cfg, PlannerEnv(crawl_cfg, view=view, section=section))
    assert found["esr"] >= 0.75, found      # measured 11 of 12
    assert blind["esr"] == 0.0, blind
    assert found["infeasible_rate"] <= 0.25, found


@pytest.mark.slow
def test_on_the_stepping_stones_the_search_moves_on_where_a_foot_would_step_in_place():
    cfg, view, section = _held_out_section("stepping_stones")
    search, search_cfg = search_baseline(cfg, cfg.episode.max_phases)
    assert search.min_gain_m == SEARCH_MIN_GAIN_M > 0.0
    moving_on = evaluate_policy(search, search_cfg, PlannerEnv(search_cfg, view=view, section=section))
    search.min_gain_m = 0.0
    in_place = evaluate_policy(search, search_cfg, PlannerEnv(search_cfg, view=view, section=section))
    # measured on these 12 episodes: 8 crossings with the rule (3 where only the lift followed it),
    # none without (docs/results.md)
    assert moving_on["esr"] >= 6 / 12 and moving_on["esr"] > in_place["esr"], (moving_on, in_place)
    assert moving_on["infeasible_rate"] <= 0.1, moving_on


def test_reseed_restarts_the_escape_draws():
    """Two runs of the same episodes (physics, then the planner-only MDP) draw the same escapes."""
    _, search = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), escape_seed=5)
    usable = torch.ones(64, 8, dtype=torch.bool)
    first = search._random_usable(usable)
    later = search._random_usable(usable)
    search.reseed()
    assert torch.equal(search._random_usable(usable), first)
    assert not torch.equal(later, first)


def test_search_options_parse_by_name_and_every_name_is_a_constructor_option():
    import inspect

    from deepgait_warp.errors import UserInputError
    from deepgait_warp.planner.search import SEARCH_OPTION_FIELDS, parse_search_options

    assert parse_search_options("-") == {}
    assert parse_search_options("lift_t_elapsed_s=0.3,lead_m=0.15") == {"lift_t_elapsed_s": 0.3, "lead_m": 0.15}
    with pytest.raises(UserInputError, match="'moon' is unknown; expected one of t_elapsed_s"):
        parse_search_options("moon=1")
    with pytest.raises(UserInputError, match="lead_m: 'far' is not a number"):
        parse_search_options("lead_m=far")
    assert set(SEARCH_OPTION_FIELDS) <= set(inspect.signature(SearchCrawl).parameters)



def test_the_base_turns_no_further_from_its_stance_than_stance_yaw_max_rad():
    """With ``stance_yaw_max_rad`` the turned heading stays within it of the feet's own heading
    (hind centre to front centre), however large ``turn_rad`` and the heading error are."""
    from deepgait_warp.planner.search import stance_heading

    env, search = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool), n=16, seed=3, turn_rad=0.5,
                       stance_yaw_max_rad=0.1)
    error = _heading_error(env)
    assert bool((error.abs() > 0.2).any())
    obs = env.get_observations()
    for _ in range(6):                      # lifts and landings
        a = search(obs)
        new_yaw = env.phase.yaw + _dyaw(env, a)
        assert torch.all(wrap_angle(new_yaw - stance_heading(env.phase.feet)).abs() <= 0.1 + 1e-4)
        obs, _, dones, _ = env.step(a)
        assert not dones.any()
    unbound = SearchCrawl(env.cfg.action, env.max_episode_length, env.cfg.episode.gap_depth_m, turn_rad=0.5).bind(env)
    assert bool((_dyaw(env, unbound(obs)).abs() > 0.1 + 1e-3).any())
