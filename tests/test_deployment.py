"""GP -> GC -> PD: growing plans, the touchdown rescan, the hierarchy's endings, ``deepgait run``."""

import ast
import json
from pathlib import Path

import pytest
import torch

from deepgait_warp.cli import main
from deepgait_warp.controller.phase_plan import PhasePlan
from deepgait_warp.controller.touchdowns import TouchdownTracker
from deepgait_warp.deployment.evaluate import format_table
from deepgait_warp.deployment.outcomes import FELL, INFEASIBLE, REACHED, RUNNING
from deepgait_warp.transition_status import INFEASIBLE as LP_INFEASIBLE

PACKAGE = Path(__file__).resolve().parent.parent / "deepgait_warp"


def _empty_plan(n: int, p: int) -> PhasePlan:
    return PhasePlan.build(torch.zeros(n, p, 4, 3), torch.ones(n, p, 4, dtype=torch.bool), torch.full((n, p), 1e6))


def test_write_from_grows_a_plan_and_holds_a_stance_after_the_last_phase():
    plan = _empty_plan(2, 5)
    phase_end = plan.phase_end
    rows, slot = torch.tensor([1]), torch.tensor([1])
    f1 = torch.arange(12.0).view(1, 4, 3)
    plan.write_from(rows, slot, f1, torch.tensor([[False, True, True, True]]), torch.tensor([0.4]))
    assert plan.contacts[1, 1].tolist() == [False, True, True, True]
    assert plan.contacts[1, 2:].all() and plan.contacts[0].all()          # a held stance; row 0 untouched
    assert torch.equal(plan.footholds[1, 3], f1[0])
    # The swinging LF targets its next closed foothold: the held stance's, then the next written phase's.
    assert torch.equal(plan.targets[1, 1, 0], f1[0, 0])
    f2 = f1 + 0.25
    plan.write_from(rows, torch.tensor([2]), f2, torch.ones(1, 4, dtype=torch.bool), torch.tensor([0.5]))
    assert torch.equal(plan.targets[1, 1, 0], f2[0, 0])
    assert plan.phase_end is phase_end                                    # kernels' views stay valid
    assert plan.phase_end[1, :3].tolist() == pytest.approx([1e6, 1e6 + 0.4, 1e6 + 0.9], rel=1e-6)


def test_rescan_moves_only_the_touchdowns_that_lay_in_the_rewritten_phases():
    plan = _empty_plan(1, 6)
    tracker = TouchdownTracker(1, torch.device("cpu"), dt_s=0.01, episode_length_s=10.0, window_s=0.1, radius_m=0.05,
                               skip_s=0.0, stance_height_m=0.47, min_flight_s=0.02, min_lift_m=0.01)
    # LF swings in phase 1 and lands in 2; RF swings in phase 3 and lands in 4.
    plan.contacts[0, 1, 0] = False
    plan.contacts[0, 3, 1] = False
    tracker.pointer[0] = torch.tensor([2, 6, 0, 6], dtype=torch.int32)  # LF pending, RF/RH exhausted, LH unsearched
    tracker.rescan(torch.tensor([0]), plan, torch.tensor([3]))
    assert tracker.pointer[0].tolist() == [2, 4, 0, 6]


def _hierarchy(n=2, goal_at_start=False, transition=None, max_phases=8, seed=3, controller=None, deploy_cfg=None,
               start_t_switch=None):
    from deepgait_warp.deployment.hierarchy import Hierarchy
    from deepgait_warp.controller.planned_base import PlannedBaseController
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.learning.shipped import shipped_policy_path
    from deepgait_warp.planner.policy import load_planner_policy

    policy = load_planner_policy(shipped_policy_path("planner", "flat_world"))
    cfg = env_config_for(policy.meta, "flat_world", n, seed)
    penv = PlannerEnv(cfg)
    start, goal = penv.phase.clone(), penv.goal.clone()
    if goal_at_start:
        goal = start.position.clone()
    if start_t_switch is not None:
        start.t_switch = torch.as_tensor(start_t_switch, dtype=start.t_switch.dtype)
    return Hierarchy(policy, controller or PlannedBaseController(), cfg, penv.view, transition or penv.transition,
                     start, goal, max_phases, cfg=deploy_cfg, seed=seed)


def test_a_zero_residual_over_the_planned_base_walks_like_the_planned_base_controller():
    """A residual trained with action_base planned_base is deployed over that controller: told each
    planned phase by the hierarchy, its zero residual gives the controller's own trajectory."""
    from deepgait_warp.controller.model_based import ResidualPolicy

    def zero(obs):
        return torch.zeros(obs["actor"].shape[0], 12)

    plain = _hierarchy(n=2, max_phases=6)
    residual = _hierarchy(n=2, max_phases=6, controller=ResidualPolicy(zero, 0.1, 4.0, "planned_base"))
    for _ in range(120):
        plain.step()
        residual.step()
    assert (plain.phases_used >= 1).all()
    assert torch.allclose(plain.env.state.base_pos_w, residual.env.state.base_pos_w, atol=1e-5)
    assert torch.equal(plain.phases_used, residual.phases_used)


def test_a_short_start_phase_is_stretched_to_the_minimum_start_stance():
    """Phase 0 lasts at least start_stance_min_s after the settle (its t_switch raised to it), a
    longer one keeps its own; 0 keeps every start phase as drawn."""
    from deepgait_warp.deployment.config import DeploymentConfig

    drawn = [0.25, 0.9]
    h = _hierarchy(deploy_cfg=DeploymentConfig(start_stance_min_s=0.6), start_t_switch=drawn)
    assert h.planned.t_switch.tolist() == pytest.approx([0.6, 0.9])
    assert (h.env.plan.durations[:, 0] - h.env.plan.t0).tolist() == pytest.approx([0.6, 0.9], abs=1e-6)
    plain = _hierarchy(deploy_cfg=DeploymentConfig(start_stance_min_s=0.0), start_t_switch=drawn)
    assert plain.planned.t_switch.tolist() == pytest.approx(drawn)


def test_phase_batches_concatenate_in_order_and_in_the_first_ones_dtypes():
    from deepgait_warp.planner.state import PhaseBatch

    def batch(n, value, dtype):
        return PhaseBatch(euler=torch.full((n, 3), value, dtype=dtype), position=torch.full((n, 3), value, dtype=dtype),
                          velocity=torch.zeros(n, 3, dtype=dtype), feet=torch.zeros(n, 4, 3, dtype=dtype),
                          contacts=torch.ones(n, 4, dtype=torch.bool), t_elapsed=torch.zeros(n, dtype=dtype),
                          t_switch=torch.full((n,), value, dtype=dtype))

    both = PhaseBatch.cat([batch(2, 1.0, torch.float32), batch(3, 2.0, torch.float64)])
    assert both.num == 5 and both.position.dtype == torch.float32
    assert both.t_switch.tolist() == [1.0, 1.0, 2.0, 2.0, 2.0]


def test_a_goal_at_the_start_is_reached_at_once_without_a_fall():
    h = _hierarchy(goal_at_start=True)
    h.step()
    assert h.outcome.tolist() == [REACHED, REACHED]
    assert h.env.counting.eq(0).all()                      # ended episodes leave the metrics


def test_a_robot_that_tips_over_ends_as_fallen_with_its_cause():
    from deepgait_warp.deployment.outcomes import TIPPED_OVER
    from deepgait_warp.frames import rpy_to_quat

    h = _hierarchy()
    env = h.env
    ids = torch.tensor([0])
    rolled = rpy_to_quat(torch.tensor([[1.25, 0.0, 0.0]]))                 # 72 deg, past the 60 deg limit
    env.physics.reset(ids, env.state.base_pos_w[:1].clone(), rolled, env.state.joint_pos[:1].clone())
    env.state = env.physics.read_state()
    h.step()
    assert h.outcome.tolist() == [FELL, RUNNING]
    assert h.fall_cause.tolist() == [TIPPED_OVER, -1]


def test_rejected_proposals_become_stances_and_end_the_episode_as_infeasible():
    def reject_all(prev, nxt):
        return torch.full((prev.num,), LP_INFEASIBLE, dtype=torch.long)

    h = _hierarchy(transition=reject_all)
    out = h.run()
    assert out["outcome"].tolist() == [INFEASIBLE, INFEASIBLE]
    k = h.cfg.max_rejections
    assert out["rejections"].tolist() == [k, k]
    # Every phase written after the start is the all-feet fallback stance: the robots stood.
    assert h.env.plan.contacts[:, : k + 1].all()
    assert int(h.env.tracking_summary()["falls"]) == 0


def _stand_with_planned_pitch(controller, pitch_rad: float, seconds: float = 1.5) -> float:
    """A robot standing on all four feet, its planned base pitched by ``pitch_rad`` for every phase:
    the measured pitch after ``seconds``."""
    from deepgait_warp.frames import matrix_to_rpy

    h = _hierarchy(n=1, controller=controller)
    env, act = h.env, h.act
    rows = torch.tensor([0])
    euler = matrix_to_rpy(env.state.base_rot_w).clone()
    euler[:, 1] = pitch_rad
    base = env.state.base_pos_w.clone()
    for slot, t_s in ((0, 0.0), (1, 1e3)):
        act.set_phase_base(rows, torch.tensor([slot]), base, euler, torch.tensor([t_s]))
    obs = env.get_observations()
    with torch.no_grad():
        for _ in range(int(seconds / env.dt)):
            obs, _, _, _ = env.step(act(obs))
    return float(matrix_to_rpy(env.state.base_rot_w)[0, 1])


def test_the_planned_base_controller_pitches_the_base_as_planned():
    """On a flight the planner pitches its base with the ground; the controller follows (default),
    and level only when told to."""
    from deepgait_warp.controller.planned_base import PlannedBaseController

    planned = 0.15
    followed = _stand_with_planned_pitch(PlannedBaseController(), planned)
    level = _stand_with_planned_pitch(PlannedBaseController(follow_planned_attitude=False), planned)
    assert followed == pytest.approx(planned, abs=0.05)
    assert abs(level) < 0.03


def test_a_proposal_rejected_from_the_measured_phase_is_checked_on_the_plan_near_it():
    """Rejected from the measured phase, feasible from the planned one: taken when the measured base
    lies within reference_tolerance_m of the planned one, and counted; farther off, still rejected."""
    import dataclasses

    from deepgait_warp.transition_status import FEASIBLE

    def from_plan_only(prev, nxt):   # feasible only from a base exactly where the plan put it
        near = torch.cdist(prev.position.double(), planned.position.double()).min(dim=1).values < 1e-6
        return torch.where(near, FEASIBLE, LP_INFEASIBLE)

    h = _hierarchy(n=3, transition=from_plan_only)
    planned = h.planned.clone()
    tol = h.cfg.reference_tolerance_m
    offset = torch.tensor([0.5 * tol, 0.9 * tol, 1.5 * tol])
    measured = dataclasses.replace(planned.clone(), position=planned.position + torch.stack(
        [offset, torch.zeros(3), torch.zeros(3)], 1).to(planned.position))
    rows = torch.arange(3)
    assert not bool((h.transition(measured, planned) == FEASIBLE).any())
    accepted = h._check(planned, measured, planned, rows)
    assert accepted.tolist() == [True, True, False]
    assert h.reference_accepts.tolist() == [1, 1, 0]
    # Feasible from the measured phase: accepted, not counted as taken on the plan.
    assert h._check(planned, planned.clone(), planned, rows).tolist() == [True, True, True]
    assert h.reference_accepts.tolist() == [1, 1, 0]


def test_a_planner_bound_to_the_lp_plans_again_under_the_planned_base_where_the_measured_one_is_refused():
    """A planner that plans against the LP and found nothing from the measured phase plans again from
    the measured feet under the planned base (within reference_tolerance_m); its proposal, feasible
    from there, is taken and counted. Farther off, or with replan_from_reference off, nothing."""
    import dataclasses

    from deepgait_warp.deployment.config import DeploymentConfig
    from deepgait_warp.planner.actions import action_dim
    from deepgait_warp.transition_status import FEASIBLE

    def from_plan_only(prev, nxt):   # feasible only from a base exactly where the plan put it
        near = torch.cdist(prev.position.double(), planned.position.double()).min(dim=1).values < 1e-6
        return torch.where(near, FEASIBLE, LP_INFEASIBLE)

    class Bound:
        def __init__(self, action_cfg):
            self.action_cfg, self.contexts = action_cfg, []

        def bind(self, context):
            self.contexts.append(context)
            return self

        def __call__(self, obs):
            return torch.zeros(obs["state"].shape[0], action_dim(self.action_cfg))

    h = _hierarchy(n=3, transition=from_plan_only)
    h.planner_policy = planner = Bound(h.planner_cfg.action)
    planned = h.planned.clone()
    tol = h.cfg.reference_tolerance_m
    shift = torch.stack([torch.tensor([0.5 * tol, 0.9 * tol, 1.5 * tol]), torch.zeros(3), torch.zeros(3)], 1)
    measured = dataclasses.replace(planned.clone(), position=planned.position + shift.to(planned.position))
    proposal = planned.clone()
    accepted = h._replan_from_reference(planned, measured, measured, proposal, torch.zeros(3, dtype=torch.bool),
                                        torch.arange(3))
    assert accepted.tolist() == [True, True, False]
    assert h.reference_accepts.tolist() == [1, 1, 0]
    (context,) = planner.contexts
    assert torch.equal(context.phase.position, planned.position[:2])      # the planned base ...
    assert torch.equal(context.phase.feet, measured.feet[:2])              # ... over the measured feet
    # the zero action's proposal (all feet down) replaced the refused one; the far robot's is untouched
    assert bool(proposal.contacts[:2].all()) and torch.equal(proposal.position[2], planned.position[2])
    # In the replan loop: refused everywhere, the planner is bound twice per replan (measured, then
    # planned base); with the option off once.
    for on in (True, False):
        h = _hierarchy(n=2, transition=lambda prev, nxt: torch.full((prev.num,), LP_INFEASIBLE, dtype=torch.long),
                       deploy_cfg=DeploymentConfig(replan_from_reference=on))
        h.planner_policy = planner = Bound(h.planner_cfg.action)
        assert h.run()["outcome"].tolist() == [INFEASIBLE, INFEASIBLE]
        assert len(planner.contexts) == (2 if on else 1) * h.replan_calls


def test_a_row_restarts_a_planners_own_random_draws_for_physics_and_for_the_planner_only_run():
    """The planner-only ESR beside a physics row walks the same episodes with the same draws: a
    planner with random choices of its own (the search's escapes) is reseeded before each run."""
    from deepgait_warp.controller.planned_base import PlannedBaseController
    from deepgait_warp.deployment.evaluate import run_row
    from deepgait_warp.planner.baselines import zero_actions
    from deepgait_warp.planner.config import default_config
    from deepgait_warp.planner.env import PlannerEnv

    cfg = default_config("flat_world", num_envs=2, seed=3)
    stand = zero_actions(cfg.action)
    calls = []

    class Reseeded:
        def reseed(self):
            calls.append(len(calls))

        def __call__(self, obs):
            return stand(obs)

    penv = PlannerEnv(cfg)
    row = run_row(Reseeded(), PlannedBaseController(), cfg, penv.view, None, 2, 3)
    assert len(calls) == 2 and row["planner_only_esr"] == 0.0


def test_each_terrain_is_deployed_with_its_planner_and_temple_ascent_with_the_random_stairs_one(tmp_path):
    from deepgait_warp.deployment.config import deployed_planner_path
    from deepgait_warp.errors import UserInputError

    assert deployed_planner_path(None, "flat_world").name == "planner_flat_world.pt"
    assert deployed_planner_path(None, "random_stairs").name == "planner_random_stairs.pt"
    assert deployed_planner_path(None, "temple_ascent").name == "planner_random_stairs.pt"
    given = tmp_path / "mine.pt"
    given.write_bytes(b"")
    assert deployed_planner_path(str(given), "temple_ascent") == given
    with pytest.raises(UserInputError, match="--planner-policy: 'missing.pt' does not exist"):
        deployed_planner_path("missing.pt", "temple_ascent")


def test_the_planner_walks_the_robots_on_their_measured_state():
    h = _hierarchy(n=4, max_phases=12)
    start_dist = (h.env.state.base_pos_w[:, :2] - h.goal[:, :2]).norm(dim=1)
    for _ in range(250):
        h.step()
    assert (h.phases_used >= 3).all()                     # replanned at every phase switch
    assert (~h.env.plan.contacts).any()                    # feet were lifted
    assert int((h.rejections < h.phases_used).sum()) == 4  # proposals were accepted
    walking = h.outcome != FELL
    dist = (h.env.state.base_pos_w[:, :2] - h.goal[:, :2]).norm(dim=1)
    assert bool(walking.any()) and (dist[walking] < start_dist[walking]).all()
    assert (h.outcome[walking] == RUNNING).any() or (h.outcome == REACHED).any()


def _deploy_bound_planner(planner, cfg, penv, steps: int = 150):
    """Deploy ``planner`` (one that plans against its env) on ``penv``'s episodes; at every replan
    check that it was bound to the replanned robots' measured phases. Returns (hierarchy, LP cases
    the deployment's transition check was asked)."""
    from deepgait_warp.controller.planned_base import PlannedBaseController
    from deepgait_warp.deployment.hierarchy import Hierarchy
    from deepgait_warp.planner.search import PlanningContext

    bound = []
    bind = planner.bind
    planner.bind = lambda context: bound.append(context) or bind(context)
    calls = []

    def transition(prev, nxt):
        calls.append(prev.num)
        return penv.transition(prev, nxt)

    h = Hierarchy(planner, PlannedBaseController(), cfg, penv.view, transition, penv.phase.clone(), penv.goal.clone(),
                  10, seed=4)
    for _ in range(steps):
        before, binds = h.phases_used.clone(), len(bound)
        h.step()
        if len(bound) > binds and bool((h.phases_used > before).any()):
            context = bound[binds]          # the step's first: its robots as measured
            rows = (h.phases_used > before).nonzero().squeeze(1)
            assert isinstance(context, PlanningContext) and context.num_envs == rows.numel()
            # its phases are the robots' as measured when they entered their phase
            measured = h.env.state.base_pos_w[rows]
            assert float((context.phase.position - measured).norm(dim=1).max()) < 0.05
            assert torch.equal(context.episode_length_buf, before[rows])
    assert bound and (h.phases_used >= 2).all()
    return h, sum(calls)


def test_a_deployed_search_crawl_plans_against_the_robots_measured_phases_and_the_lp():
    """The LP-search crawl needs its env; in deployment it is bound, at every replan, to the
    replanned robots' measured phases, their goals and phases used, and checks its candidates with
    the deployment's own transition check."""
    from deepgait_warp.deployment.evaluate import planner_env_config, planner_for
    from deepgait_warp.planner.config import default_config
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.search import SearchCrawl

    cfg = planner_env_config("search_crawl", default_config("flat_world", num_envs=3, seed=4))
    penv = PlannerEnv(cfg)
    search = planner_for("search_crawl", None, cfg.action, 10, cfg.episode.gap_depth_m)
    assert isinstance(search, SearchCrawl)
    # deployed with the gait the controller carries (planner/search.py: DEPLOYED_SEARCH_OPTIONS)
    assert search.lead_m == 0.2 and search.side_lead_max_m == 0.0 and search.turn_rad == 0.25
    assert torch.allclose(search.stance_offsets[:, 1].abs(), torch.full((4,), 0.157), atol=1e-3)
    h, lp_cases = _deploy_bound_planner(search, cfg, penv)
    assert search.lp_cases > 10 * int(h.phases_used.sum())   # candidates and look ahead, not one check per phase
    assert lp_cases >= search.lp_cases


def test_a_deployed_checked_planner_retries_against_the_robots_measured_phases():
    """The learned planner with LP-checked retries (``--retries``) is bound, at every replan, to the
    replanned robots' measured phases, and asks the deployment's own LP before it proposes."""
    from deepgait_warp.learning.shipped import shipped_policy_path
    from deepgait_warp.planner.checked import CheckedPlanner
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.policy import load_planner_policy

    policy = load_planner_policy(shipped_policy_path("planner", "flat_world"))
    cfg = env_config_for(policy.meta, "flat_world", 3, 4)
    checked = CheckedPlanner(policy, candidates=4, noise=0.15, seed=4, lookahead=1)
    h, lp_cases = _deploy_bound_planner(checked, cfg, PlannerEnv(cfg))
    # the mean and its one-phase lookahead are checked before the proposal, through the deployment's LP
    assert checked.lp_cases >= 2 * int(h.phases_used.sum()) - h.num_envs
    assert lp_cases >= checked.lp_cases


def test_run_names_the_planners_retries_in_its_table(capsys):
    assert main(["run", "--terrain", "flat_world", "--episodes", "2", "--seed", "3", "--retries", "4",
                 "--retry-noise", "0.2", "--lookahead", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["planner_retries"] == {"retries": 4, "retry_noise": 0.2, "lookahead": 1, "lookahead_depth": 1}
    assert 0.0 <= result["rows"][0]["planner_only_esr"] <= 1.0
    assert "with 4 LP-checked retries (noise 0.2, lookahead 1 x 1)" in format_table(result)


def test_planner_and_controller_meet_only_in_deployment():
    def imports(folder: str) -> set[str]:
        found = set()
        for path in (PACKAGE / folder).glob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module:
                    found.add(node.module)
                elif isinstance(node, ast.Import):
                    found |= {a.name for a in node.names}
        return found

    planner, controller = imports("planner"), imports("controller")
    assert not {m for m in planner if m.startswith(("deepgait_warp.controller", "deepgait_warp.deployment",
                                                     "deepgait_warp.sim"))}
    assert not {m for m in controller if m.startswith(("deepgait_warp.planner", "deepgait_warp.deployment"))}
    deployment = imports("deployment")
    assert any(m.startswith("deepgait_warp.planner") for m in deployment)
    assert any(m.startswith("deepgait_warp.controller") for m in deployment)


@pytest.mark.parametrize("argv, message", [
    (["--planner", "astar"], "--planner: 'astar' is not allowed"),
    (["--controller", "pid"], "--controller: 'pid' is not allowed"),
    (["--controller", "policy"], "--controller policy: needs --controller-policy FILE"),
    (["--terrain", "temple_ascent", "--section", "moat"], "--section: unknown section 'moat'"),
    (["--payload-kg", "50"], "--payload-kg: 50 is out of range"),
    (["--shank-scale", "1.5"], "--shank-scale: 1.5 is out of range"),
    (["--episodes", "0"], "--episodes"),
    (["--table", "--payload-kg", "5"], "--table: --payload-kg cannot be combined with it"),
    (["--table", "--planner", "heightmap_crawl", "--record", "x.gif"], "--table: --planner, --record cannot be"),
    (["--table", "--terrain", "moon"], "--terrain: 'moon' is not a terrain"),
    (["--table", "--section", "flat"], "--section: not allowed with argument --table"),
    (["--table", "--friction-cone", "pyramidal"], "--table: --friction-cone cannot be combined with it"),
    (["--replan-window", "0"], "--replan-window: 0 is out of range"),
    (["--replan-window", "51"], "--replan-window: 51 is out of range; expected 1 to 50"),
    (["--retries", "4", "--planner", "heightmap_crawl"], "--retries: the learned planner's retries"),
    (["--lookahead", "2"], "--lookahead: only with --retries K"),
    (["--retries", "300"], "--retries: 300 is out of range"),
    (["--table", "--retries", "4"], "--table: --retries cannot be combined with it"),
])
def test_run_rejects_bad_input_in_one_line(argv, message, capsys):
    assert main(["run", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_run_refuses_a_controller_policy_that_is_a_planner(capsys):
    from deepgait_warp.learning.shipped import shipped_policy_path

    argv = ["run", "--controller", "policy", "--controller-policy", str(shipped_policy_path("planner", "flat_world"))]
    assert main(argv) == 2
    assert "planner" in capsys.readouterr().err


def test_run_writes_its_table_and_result(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--terrain", "flat_world", "--episodes", "2", "--seed", "3", "--out", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    row = result["rows"][0]
    assert (row["planner"], row["controller"], row["episodes"]) == ("policy", "planned_base", 2)
    assert 0.0 <= row["esr"] <= 1.0 and 0.0 <= row["planner_only_esr"] <= 1.0
    assert row["esr"] + row["fell_rate"] + row["infeasible_rate"] + row["time_out_rate"] == pytest.approx(1.0)
    assert row["fell_tipped_over_rate"] + row["fell_body_contact_rate"] == pytest.approx(row["fell_rate"])
    assert json.loads((out / "result.json").read_text())["rows"] == result["rows"]
    table = (out / "table.md").read_text()
    assert "| all episodes | policy | planned_base | 2 |" in table
    assert (result["friction_cone"], result["impratio"]) == ("elliptic", 100.0)
    assert "elliptic friction cones (impratio 100)" in table


def test_run_takes_the_contact_model_it_is_given():
    from deepgait_warp.deployment.commands import _controller_config

    assert (_controller_config(0.0, 40.0).sim.friction_cone, _controller_config(0.0, 40.0).sim.impratio) == ("elliptic", 100.0)
    soft = _controller_config(0.0, 40.0, friction_cone="pyramidal").sim
    assert (soft.friction_cone, soft.impratio) == ("pyramidal", 1.0)


def test_run_records_a_gif_and_a_trajectory_file(tmp_path, capsys):
    import numpy as np

    gif, npz = tmp_path / "rec" / "walk.gif", tmp_path / "rec" / "walk.npz"
    argv = ["run", "--terrain", "flat_world", "--episodes", "2", "--seed", "3", "--record", str(gif),
            "--record-robots", "1", "--trajectory", str(npz)]
    assert main(argv) == 0
    assert gif.read_bytes()[:6] == b"GIF89a" and gif.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    data = np.load(npz)
    t, n = data["time_s"].shape[0], 2
    assert data["base_pos_w"].shape == (t, n, 3) and data["contacts"].shape == (t, n, 4) and t > 100
    assert np.all(np.diff(data["time_s"]) > 0)
    assert int(data["terrain_seed"]) == 0
    # the plot command reads it back: one robot's walk over the terrain
    png = tmp_path / "rec" / "walk_robot1.png"
    assert main(["plot", "trajectory", "--file", str(npz), "--robot", "1", "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert not list(tmp_path.rglob("*.tmp*"))


def test_plot_trajectory_refuses_what_is_not_a_trajectory_file(tmp_path, capsys):
    import numpy as np

    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    for path, message in ((tmp_path / "missing.npz", "is not a trajectory file (.npz, written by deepgait run"),
                          (other, "is not a trajectory file of version")):
        assert main(["plot", "trajectory", "--file", str(path), "--out", str(tmp_path / "p.png")]) == 2
        assert message in capsys.readouterr().err
    assert main(["plot", "trajectory", "--file", str(other), "--out", str(tmp_path / "p.jpg")]) == 2
    assert "--out: " in capsys.readouterr().err and not list(tmp_path.glob("p.*"))


def test_a_measured_episode_has_one_phase_per_held_touchdown():
    """``measured_episode``: a foot counts as touched down once its contact holds for
    TOUCHDOWN_HOLD_S; a brush of the ground in a swing does not; samples after the episode ended
    (a respawned robot) are left out."""
    import numpy as np

    from deepgait_warp.deployment.outcomes import REACHED
    from deepgait_warp.deployment.recording import TOUCHDOWN_HOLD_S, measured_episode

    t = 40
    dt = TOUCHDOWN_HOLD_S / 5
    contacts = np.ones((t, 1, 4), bool)
    contacts[5:15, 0, 2] = False        # LH swings, touches down at 15 and holds
    contacts[20:30, 0, 0] = False       # LF swings ...
    contacts[24, 0, 0] = True           # ... brushing the ground once on the way
    running = np.ones((t, 1), bool)
    running[36:] = False                # ended; what follows is a respawn
    contacts[37, 0, 1] = False
    feet = np.zeros((t, 1, 4, 3))
    feet[..., 2] = 0.031
    feet[15:, 0, 2, 0] = 0.3            # LH's new foothold
    data = {"time_s": np.arange(t) * dt, "base_pos_w": np.zeros((t, 1, 3)), "feet_w": feet,
            "contacts": contacts, "running": running, "goal_w": np.ones((1, 3)), "outcome": np.array([REACHED])}
    run = measured_episode(data, 0, foot_radius_m=0.031)
    landings = [np.flatnonzero(p["landing"]).tolist() for p in run["phases"][1:]]
    assert landings == [[2], [0]] and run["outcome"] == "reached"
    assert run["phases"][1]["feet"][2, 0] == 0.3 and abs(run["phases"][1]["feet"][2, 2]) < 1e-9
    assert run["phases"][0]["config"] == "4"


@pytest.mark.parametrize("flag, value, message", [
    ("--record", "walk.avi", "--record: 'walk.avi' must end in .mp4 or .gif"),
    ("--trajectory", "walk.csv", "--trajectory: 'walk.csv' must end in .npz"),
    ("--record", "{file}/walk.gif", "cannot be written"),
])
def test_run_refuses_recordings_it_cannot_write_before_any_work(flag, value, message, tmp_path, capsys):
    (tmp_path / "a_file").write_text("not a folder")
    assert main(["run", flag, value.format(file=tmp_path / "a_file")]) == 2
    assert message in capsys.readouterr().err


def test_table_iii_has_a_column_per_robot_variant_and_baseline_half():
    from deepgait_warp.deployment.table import BASELINE_HALVES, VARIANTS, format_table_iii

    def row(variant, planner, controller, esr):
        return {"terrain": "random_stairs", "section": "step_up", "variant": variant, "planner": planner,
                "controller": controller, "esr": esr, "planner_only_esr": 0.9}

    rows = [row(v.name, "policy", "planned_base", 0.8 - 0.1 * i) for i, v in enumerate(VARIANTS)]
    rows += [row("nominal", "heightmap_crawl", "planned_base", 0.55), row("nominal", "policy", "model_based", 0.05)]
    table = {"seed": 7, "episodes": 16, "joint_torque_limit_nm": 40.0, "variants": [v.__dict__ for v in VARIANTS],
             "rows": rows}
    lines = format_table_iii(table).splitlines()
    header = [c.strip() for c in lines[2].strip("|").split("|")]
    assert header == ["terrain", "section", *(v.name for v in VARIANTS), *(h[2] for h in BASELINE_HALVES),
                      "planner-only (MDP)"]
    assert lines[4] == "| random_stairs | step_up | 80 | 70 | 60 | 50 | 40 | 55 | 5 | 90 |"


@pytest.mark.slow
def test_run_table_writes_table_iii_for_a_terrain(tmp_path, capsys):
    out = tmp_path / "table"
    assert main(["run", "--table", "--terrain", "flat_world", "--episodes", "1", "--out", str(out), "--json"]) == 0
    table = json.loads(capsys.readouterr().out)
    pairs = {(r["variant"], r["planner"], r["controller"]) for r in table["rows"]}
    assert pairs == {("nominal", "policy", "planned_base"), ("nominal", "heightmap_crawl", "planned_base"),
                     ("nominal", "policy", "model_based"), ("+5 kg", "policy", "planned_base"),
                     ("+10 kg", "policy", "planned_base"), ("shank -10 %", "policy", "planned_base"),
                     ("shank +10 %", "policy", "planned_base")}
    assert json.loads((out / "table.json").read_text())["rows"] == table["rows"]
    assert (out / "table.md").read_text().count("| flat_world | flat |") == 1


@pytest.mark.slow
def test_the_deployed_hierarchy_crosses_temple_ascents_bridge(capsys):
    """A regression guard in physics: held-out seed 7, the planner deployed on Temple-Ascent over the
    planned-base controller (32 episodes: 96.9 %, docs/results.md); 8 here, at least 5 must cross."""
    assert main(["run", "--terrain", "temple_ascent", "--section", "bridge", "--episodes", "8", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    row = result["rows"][0]
    assert Path(result["planner_policy"]).name == "planner_random_stairs.pt"
    assert row["esr"] >= 5 / 8, row


def test_the_planned_base_kernel_computes_the_torch_reference_in_deployment():
    from test_controller_model_based import TwinController

    from deepgait_warp.controller.planned_base import PlannedBaseController

    h = _hierarchy(n=4, max_phases=10, controller=TwinController(PlannedBaseController))
    for _ in range(200):
        h.step()
    assert (h.phases_used >= 2).all() and h.act.steps >= 200
    assert h.act.worst_rad < 1e-4


def _record_waits(h):
    """Wrap ``h._replan``: per call, the steps each planned robot waited since it entered its phase."""
    waits = []
    replan = h._replan

    def recording(rows):
        waits.append((h.steps_taken - h._switch_step[rows]).tolist())
        replan(rows)

    h._replan = recording
    measure = h._measure_at_switch
    h._switch_step = torch.full((h.num_envs,), -1, dtype=torch.long)

    def measuring(rows):
        h._switch_step[rows] = h.steps_taken
        measure(rows)

    h._measure_at_switch = measuring
    return waits


@pytest.mark.parametrize("window", [1, 4])
def test_replans_are_batched_over_the_window_from_each_robots_switch_instant(window):
    from deepgait_warp.deployment.config import DeploymentConfig

    h = _hierarchy(n=8, max_phases=12)
    h.cfg = DeploymentConfig(replan_window_steps=window)
    waits = _record_waits(h)
    for _ in range(300):
        h.step()
    flat = [w for call in waits for w in call]
    assert len(flat) >= 16 and max(flat) <= window - 1 and min(flat) >= 0
    if window > 1:
        assert any(len(call) >= 2 for call in waits)                    # robots planned together
        assert len(waits) < len(flat)


def test_a_robot_whose_phase_ends_within_the_window_is_planned_before_it_ends():
    """With the longest window, phases end before it does: each robot's next phase is still written
    before its current one ends, so no active robot ever walks into the held stance."""
    from deepgait_warp.deployment.config import DeploymentConfig

    h = _hierarchy(n=8, max_phases=12)
    h.cfg = DeploymentConfig(replan_window_steps=50)
    waits = _record_waits(h)
    for _ in range(300):
        h.step()
        idx, _, _, _ = h.env.plan.query(h.env.time_s)
        assert not bool((h.active & (idx > h.written - 1)).any())
    assert sum(len(call) for call in waits) >= 16


def test_the_sweep_script_starts_from_the_deployed_controllers_defaults():
    """``-`` is the controller `deepgait run` deploys; a setting changes only the fields it names;
    an unknown name is refused with the names allowed."""
    from deepgait_warp.controller.planned_base import PlannedBaseController
    from deepgait_warp.errors import UserInputError

    sweep = _script("sweep_deployment")
    deployed = PlannedBaseController()
    default = sweep.build_controller(sweep.parse_setting("-"))
    assert default.cfg == deployed.cfg and default.support_weight == deployed.support_weight
    changed = sweep.build_controller(sweep.parse_setting("press_m=0.02,support_weight=0.3"))
    assert changed.cfg.press_m == 0.02 and changed.support_weight == 0.3
    assert changed.cfg.swing_horizontal_share == deployed.cfg.swing_horizontal_share
    with pytest.raises(UserInputError, match="'moon' is not a field; expected one of"):
        sweep.parse_setting("moon=1")
    # the search's own options, over the deployed ones
    search = sweep.parse_setting("t_switch_s=0.4,lead_m=0.15")["search"]
    assert search == {"t_switch_s": 0.4, "lead_m": 0.15}


def _script(name: str):
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_rejection_diagnosis_puts_back_one_planned_quantity_at_a_time():
    import dataclasses

    from deepgait_warp.planner.state import PhaseBatch

    diagnose = _script("diagnose_deployment_rejections")

    def phase(v: float) -> PhaseBatch:
        return PhaseBatch(euler=torch.full((2, 3), v), position=torch.full((2, 3), v), velocity=torch.full((2, 3), v),
                          feet=torch.full((2, 4, 3), v), contacts=torch.ones(2, 4, dtype=torch.bool),
                          t_elapsed=torch.full((2,), v), t_switch=torch.full((2,), v))

    measured, planned = phase(1.0), phase(2.0)
    parts = {"position": {"position"}, "height": {"position"}, "velocity": {"velocity"}, "euler": {"euler"},
             "feet": {"feet"}, "base": {"position", "euler", "velocity"}}
    assert set(parts) == set(diagnose.FIXES)
    for name, changed in parts.items():
        out = diagnose._swap(measured, planned, name)
        for f in dataclasses.fields(PhaseBatch):
            assert torch.equal(getattr(out, f.name), getattr(measured, f.name)) == (f.name not in changed), (name, f.name)
    height = diagnose._swap(measured, planned, "height").position
    assert torch.equal(height[:, :2], measured.position[:, :2]) and torch.equal(height[:, 2], planned.position[:, 2])


def test_the_fall_diagnosis_takes_search_options_for_the_search_only(monkeypatch, capsys):
    """``--search`` names the search crawl's options; beside another planner, or with a name that
    is not one, it exits 2 with one line."""
    diagnose = _script("diagnose_falls")
    for argv, message in ((["--search", "lead_m=0.2"], "--search: needs --planner search_crawl"),
                          (["--planner", "search_crawl", "--search", "moon=1"], "search option 'moon' is unknown")):
        monkeypatch.setattr("sys.argv", ["diagnose_falls.py", *argv])
        with pytest.raises(SystemExit) as exit_info:
            diagnose.main()
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err
