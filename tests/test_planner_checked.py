"""LP-checked retries of a learned planner (planner/checked.py, issue 12): a refused proposal is
replaced by the first feasible action drawn around the policy's own; the same draws as the
deployment's retries; seeded; the section table and the course report carry the row."""

import json

import pytest
import torch

from deepgait_warp.cli import main
from deepgait_warp.planner.actions import action_names
from deepgait_warp.planner.checked import CHECKED_NAME, CheckedPlanner, draw_candidates, first_feasible
from deepgait_warp.planner.config import default_config
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE


class Rule:
    """A transition check accepting what ``accept(prev, nxt)`` (N,) bool says, counting its cases."""

    def __init__(self, accept):
        self.accept = accept
        self.cases = 0

    def __call__(self, prev, nxt):
        self.cases += prev.num
        return torch.where(self.accept(prev, nxt), FEASIBLE, INFEASIBLE).to(torch.int64)


def _only_forward_bases(prev, nxt):
    """Accept only proposals whose base moves forward (base frame x) by more than 2 cm."""
    step = nxt.position[:, :2] - prev.position[:, :2]
    forward = step[:, 0] * torch.cos(prev.yaw) + step[:, 1] * torch.sin(prev.yaw)
    return forward > 0.02


class Constant:
    """A 'policy' proposing one fixed action for every environment."""

    def __init__(self, action):
        self.action = action

    def __call__(self, obs):
        return self.action.expand(obs["state"].shape[0], -1).clone()


def _env(accept, n=8, seed=3):
    cfg = default_config("flat_world", num_envs=n, seed=seed)
    return PlannerEnv(cfg, transition=Rule(accept))


def _backwards_action(env):
    """Four feet kept, the base offset action at its backward end: refused by ``_only_forward_bases``."""
    names = action_names(env.cfg.action)
    a = torch.zeros(len(names))
    a[0] = 1.0                               # contact logits: keep all four feet (config 0)
    a[names.index("base_offset_x")] = -1.0
    return a


def test_draws_are_k_per_row_around_the_rows_actions_and_first_feasible_finds_the_first():
    actions = torch.arange(12.0).view(3, 4)
    src, cand = draw_candidates(actions, torch.tensor([0, 2]), 5, 0.0, torch.Generator().manual_seed(0))
    assert src.tolist() == [0] * 5 + [2] * 5
    assert torch.equal(cand, actions[src])                  # zero noise: the rows' own actions
    found, index = first_feasible(torch.tensor([[False, True, True], [False, False, False]]))
    assert found.tolist() == [True, False]
    assert int(index[0]) == 1


def test_a_refused_mean_is_replaced_by_a_feasible_draw_and_the_env_accepts_it():
    env = _env(_only_forward_bases)
    policy = Constant(_backwards_action(env))
    obs = env.get_observations()
    start = env.phase.clone()
    refused_plain = env.transition(env.phase, _decoded(env, policy(obs)))
    assert bool((refused_plain == INFEASIBLE).all())          # the policy alone would end every episode
    checked = CheckedPlanner(policy, candidates=32, noise=1.0, seed=0).bind(env)
    actions = checked(obs)
    _, _, dones, _ = env.step(actions)
    accepted = env.last_info["status"] == FEASIBLE
    assert int(accepted.sum()) == checked.rescued > 0
    assert bool((dones.bool() == ~accepted).all())
    kept = accepted & ~dones.bool()
    assert bool(_only_forward_bases(start.select(kept.nonzero().squeeze(1)),
                                    env.phase.select(kept.nonzero().squeeze(1))).all())  # the draw the env took


def test_no_feasible_draw_leaves_the_mean_and_a_feasible_mean_costs_one_check():
    env = _env(lambda prev, nxt: torch.zeros(prev.num, dtype=torch.bool))
    policy = Constant(_backwards_action(env))
    checked = CheckedPlanner(policy, candidates=4, noise=0.5).bind(env)
    obs = env.get_observations()
    assert torch.equal(checked(obs), policy(obs))
    assert checked.lp_cases == env.num_envs * (1 + 4) and checked.rescued == 0

    env = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool))
    checked = CheckedPlanner(policy, candidates=4, noise=0.5).bind(env)
    assert torch.equal(checked(env.get_observations()), policy(obs))
    assert checked.lp_cases == env.num_envs


def test_the_same_seed_gives_the_same_retries():
    picks = []
    for _ in range(2):
        env = _env(_only_forward_bases)
        checked = CheckedPlanner(Constant(_backwards_action(env)), candidates=8, noise=1.0, seed=5).bind(env)
        picks.append(checked(env.get_observations()))
    assert torch.equal(picks[0], picks[1])
    env = _env(_only_forward_bases)
    other = CheckedPlanner(Constant(_backwards_action(env)), candidates=8, noise=1.0, seed=6).bind(env)
    assert not torch.equal(picks[0], other(env.get_observations()))


def test_an_unbound_checked_planner_says_so():
    env = _env(_only_forward_bases)
    with pytest.raises(RuntimeError, match="bind"):
        CheckedPlanner(Constant(_backwards_action(env)))(env.get_observations())


def _decoded(env, actions):
    from deepgait_warp.planner.actions import decode_actions

    return decode_actions(actions, env.phase, env.view.height_at, env.cfg.action)[0]


def test_section_table_has_the_retry_row_and_the_cli_refuses_retries_without_sections(capsys):
    code = main(["eval", "planner", "--terrain", "flat_world", "--section", "flat", "--episodes", "4",
                 "--no-baselines", "--retries", "4", "--lookahead", "2", "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    names = [r["policy"] for r in result["rows"]]
    assert names == ["policy", CHECKED_NAME]
    assert result["retries"] == 4 and result["retry_noise"] == pytest.approx(0.3) and result["lookahead"] == 2
    # where the mean is never refused the retries never act: every plain success is one with retries
    assert result["rows"][1]["esr"] >= result["rows"][0]["esr"]
    assert main(["eval", "planner", "--terrain", "flat_world", "--retries", "4"]) == 2
    assert main(["eval", "planner", "--terrain", "flat_world", "--section", "flat", "--retry-noise", "5"]) == 2
    assert main(["eval", "planner", "--terrain", "flat_world", "--section", "flat", "--lookahead", "2"]) == 2
    err = capsys.readouterr().err
    assert "--retries: only with --section" in err and "expected a number 0.0 to 2.0" in err
    assert "--lookahead: only with --retries" in err


def test_the_lookahead_avoids_a_feasible_dead_end_the_plain_retries_walk_into():
    env = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool))
    names = action_names(env.cfg.action)
    low, high = torch.zeros(len(names)), torch.zeros(len(names))
    low[0] = high[0] = 1.0                                    # keep all four feet
    low[names.index("base_height")], high[names.index("base_height")] = -1.0, 1.0
    n = env.num_envs
    z_low = _decoded(env, low.expand(n, -1)).position[:, 2]
    z_high = _decoded(env, high.expand(n, -1)).position[:, 2]
    threshold = 0.5 * (float(z_low.max()) + float(z_high.min()))
    assert float(z_low.max()) < threshold < float(z_high.min())
    assert bool((env.phase.position[:, 2] > threshold).all())

    def from_high_bases(prev, nxt):       # a lowered base is reached, but nothing goes on from it
        return prev.position[:, 2] > threshold

    outcomes = {}
    for lookahead in (None, 0):
        env = _env(from_high_bases)
        checked = CheckedPlanner(Constant(low), candidates=32, noise=1.0, seed=1, lookahead=lookahead).bind(env)
        obs = env.get_observations()
        obs, _, dones, _ = env.step(checked(obs))
        assert not bool(dones.any())                           # every first proposal is feasible
        _, _, dones, _ = env.step(checked(obs))
        outcomes[lookahead] = dones.bool()
    assert bool(outcomes[None].all())                          # the mean lowered the base: a dead end
    assert not bool(outcomes[0].any())                         # the lookahead took a draw that goes on


def test_plot_plan_draws_the_policy_with_its_retries(tmp_path, capsys):
    out = tmp_path / "plan.png"
    assert main(["plot", "plan", "--terrain", "flat_world", "--out", str(out), "--retries", "4",
                 "--lookahead", "1"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", "plan", "--terrain", "flat_world", "--out", str(tmp_path / "b.png"), "--retries", "4",
                 "--baseline", "zero actions"]) == 2
    assert "not with --baseline" in capsys.readouterr().err
    assert not (tmp_path / "b.png").exists()


@pytest.mark.parametrize("lookahead, depth", [(0, 1), (2, 1), (2, 2), (1, 3)])
def test_a_passing_mean_costs_one_check_and_its_lookahead_tree(lookahead, depth):
    env = _env(lambda prev, nxt: torch.ones(prev.num, dtype=torch.bool))
    policy = Constant(_backwards_action(env))
    checked = CheckedPlanner(policy, candidates=4, noise=0.5, lookahead=lookahead, depth=depth).bind(env)
    assert torch.equal(checked(env.get_observations()), policy(env.get_observations()))
    per_env = sum((1 + lookahead) ** d for d in range(depth + 1))   # the mean, then each level's draws
    assert checked.lp_cases == env.num_envs * per_env and checked.rescued == 0


# The shipped checked Temple-Ascent planner (deepgait_warp/policies/checked/, a clone of the LP-search
# crawl) with the retry settings docs/results.md reports (K 64, noise 0.25, lookahead 4 x 2): floors
# under its figures on this test's 32 episodes of held-out seed 7; the plain policy crosses neither.
CHECKED_ESR_FLOORS = {"gaps": 0.8, "stepping_stones": 0.55}


@pytest.mark.slow
def test_the_shipped_checked_planner_crosses_the_gaps_and_stepping_stones():
    from deepgait_warp.learning.shipped import POLICY_DIR
    from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED, evaluate_sections
    from deepgait_warp.planner.policy import load_planner_policy

    policy = load_planner_policy(POLICY_DIR / "checked" / "planner_temple_ascent.pt")
    for section, floor in CHECKED_ESR_FLOORS.items():
        result = evaluate_sections(policy, policy.meta, "temple_ascent", section, 32, SECTION_EVAL_SEED,
                                   baselines=False, retries=64, retry_noise=0.25, lookahead=4, lookahead_depth=2)
        esr = {r["policy"]: r["esr"] for r in result["rows"]}
        assert esr[CHECKED_NAME] >= floor, (section, esr)
        assert esr["policy"] <= 0.1, (section, esr)
