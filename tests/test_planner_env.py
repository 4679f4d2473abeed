"""Planner env: hand-made steps (accept, infeasible end, success, time-out, batched resets)."""


import pytest
import torch

from deepgait_warp.planner.actions import CONTACT_TABLE, action_dim, decode_actions, encode_example
from deepgait_warp.planner.config import default_config
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.transition import TransitionCheck
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE


def _lp_available() -> bool:
    try:
        import deepgait_warp.feasibility  # noqa: F401
        return True
    except ImportError:
        return False


MODES = ["static"] + (["lp"] if _lp_available() else [])


def make(n=8, feasibility="static", terrain="flat_world", **kw):
    return PlannerEnv(default_config(terrain, num_envs=n, seed=3, feasibility=feasibility, **kw))


@pytest.mark.parametrize("mode", MODES)
def test_feasible_proposal_becomes_the_state(mode):
    env = make(feasibility=mode)
    a = encode_example(env.cfg.action, 0, n=env.num_envs)
    proposal, _ = decode_actions(a, env.phase, env.view.height_at, env.cfg.action)
    obs, rew, dones, extras = env.step(a)
    assert (env.last_info["status"] == FEASIBLE).all()
    assert not dones.any() and not extras["time_outs"].any()
    assert torch.allclose(env.phase.position, proposal.position)
    assert torch.allclose(env.phase.feet, proposal.feet)
    assert (env.episode_length_buf == 1).all()
    assert obs["heightmap"].shape == (env.num_envs, 1, 32, 32)


@pytest.mark.parametrize("mode", MODES)
def test_lift_then_step_keeps_stance_feet_fixed(mode):
    env = make(feasibility=mode)
    feet0 = env.phase.feet.clone()
    env.step(encode_example(env.cfg.action, 1, n=env.num_envs))          # lift LF
    assert (env.last_info["status"] == FEASIBLE).all()
    assert torch.equal(env.phase.contacts, CONTACT_TABLE[1].expand(env.num_envs, 4))
    assert torch.equal(env.phase.feet, feet0)                             # nobody moved yet
    env.step(encode_example(env.cfg.action, 0, n=env.num_envs))  # LF lands 0.1 m ahead
    assert (env.last_info["status"] == FEASIBLE).all()
    assert torch.equal(env.phase.feet[:, 1:], feet0[:, 1:])               # stance feet did not slide
    yaw = env.phase.yaw
    fwd = torch.stack([yaw.cos(), yaw.sin()], -1)
    moved = ((env.phase.feet[:, 0, :2] - feet0[:, 0, :2]) * fwd).sum(-1)
    assert torch.allclose(moved, torch.full_like(moved, 0.1), atol=1e-4)   # mid of [-0.1, 0.3]


@pytest.mark.parametrize("mode", MODES)
def test_infeasible_proposal_ends_the_episode_with_the_penalty(mode):
    env = make(feasibility=mode)
    # Env 0's LF foot 1.5 m from the body: no zero-action proposal can be reached from it.
    env.phase.feet[0, 0, :2] += torch.tensor([1.5, 0.0])
    before = env.phase.clone()
    goal0 = env.goal.clone()
    a = encode_example(env.cfg.action, 0, n=env.num_envs)
    _, rew, dones, extras = env.step(a)
    status = env.last_info["status"]
    assert status[0] == INFEASIBLE
    assert (status[1:] == FEASIBLE).all()
    assert dones[0] and not extras["time_outs"][0] and not dones[1:].any()
    assert rew[0] <= -env.cfg.reward.infeasible + 1e-6
    assert extras["episode"]["infeasible"].tolist() == [1.0]
    assert extras["episode"]["success"].tolist() == [0.0]
    # Env 0 was reset (new start and goal), the others kept their goals.
    assert env.episode_length_buf[0] == 0 and (env.episode_length_buf[1:] == 1).all()
    assert not torch.equal(env.goal[0], goal0[0]) and torch.equal(env.goal[1:], goal0[1:])
    assert not torch.equal(env.phase.feet[0], before.feet[0])


def test_solver_failure_is_counted_apart():
    class Failing(TransitionCheck):
        def __call__(self, prev, nxt):
            s = super().__call__(prev, nxt)
            s[1] = 2
            return s

    env = PlannerEnv(default_config(num_envs=4, feasibility="static"), transition=Failing("static"))
    _, rew, dones, extras = env.step(encode_example(env.cfg.action, 0, n=4))
    assert dones[1] and extras["episode"]["solver_failed"].tolist() == [1.0]
    assert extras["episode"]["infeasible"].tolist() == [0.0]
    assert rew[1] <= -env.cfg.reward.solver_failed + 1e-6


@pytest.mark.parametrize("mode", MODES)
def test_reaching_the_goal_ends_with_success(mode):
    env = make(feasibility=mode)
    a = encode_example(env.cfg.action, 0, n=env.num_envs)
    proposal, _ = decode_actions(a, env.phase, env.view.height_at, env.cfg.action)
    env.goal[:2] = proposal.position[:2] + torch.tensor([0.3, 0.0, 0.0])   # 0.3 m < 0.5 m: success
    _, rew, dones, extras = env.step(a)
    assert dones[:2].all() and not dones[2:].any()
    assert env.last_info["reached"][:2].all()
    assert not extras["time_outs"].any()
    assert (rew[:2] >= env.cfg.reward.success - 1.0).all()
    assert extras["episode"]["success"].tolist() == [1.0, 1.0]


def test_time_out_after_max_phases():
    env = make(n=4)
    env.episode_length_buf[:] = env.max_episode_length - 1
    _, _, dones, extras = env.step(encode_example(env.cfg.action, 0, n=4))
    assert dones.all() and extras["time_outs"].all()
    assert extras["episode"]["time_out"].tolist() == [1.0] * 4
    assert (env.episode_length_buf == 0).all()


def test_random_actions_run_batched_and_finite():
    env = make(n=64, terrain="temple_ascent")
    obs = env.get_observations()
    gen = torch.Generator().manual_seed(0)
    for _ in range(20):
        obs, rew, dones, extras = env.step(torch.randn(64, action_dim(env.cfg.action), generator=gen))
        assert torch.isfinite(rew).all() and torch.isfinite(obs["state"]).all()
        assert torch.isfinite(obs["heightmap"]).all()
    assert env.num_actions == 24


def test_two_contact_option_adds_two_logits():
    env = make(n=4, action={"allow_two_contact": True})
    assert env.num_actions == 26
    a = torch.zeros(4, 26)
    a[:, 5] = 1.0                                   # swing LF + RH
    env.step(a)
    assert env.last_info["config_index"].tolist() == [5] * 4


def test_three_to_three_reads_as_touch_down_unless_allowed():
    env = make(n=4)
    env.step(encode_example(env.cfg.action, 1, n=4))                      # swing LF
    a = encode_example(env.cfg.action, 4, n=4)                            # ask for swing RH
    prop, info = decode_actions(a, env.phase, env.view.height_at, env.cfg.action)
    assert info["config_index"].tolist() == [0] * 4 and prop.contacts.all()
    assert info["landing"][:, 0].all() and not info["landing"][:, 1:].any()
    cfg3 = default_config(num_envs=4, action={"allow_three_to_three": True}).action
    prop, info = decode_actions(a, env.phase, env.view.height_at, cfg3)
    assert info["config_index"].tolist() == [4] * 4
    assert prop.contacts.tolist() == [[True, True, True, False]] * 4


def test_planner_imports_no_simulator():
    import subprocess
    import sys

    code = ("import sys, deepgait_warp.planner.env, deepgait_warp.planner.commands, deepgait_warp.planner.evaluate;"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('newton', 'mujoco', 'mujoco_warp')];"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == ""


@pytest.mark.parametrize("stance", ["hfe", "default"])
def test_neutral_base_is_balanced_and_reachable(stance):
    """From 4 feet, stay or lift any one foot with zero offsets: the neutral base passes the static
    check. From the wide default stance a lift can need a CoM shift beyond the LP's (inscribed,
    conservative) CoM box of all four feet (the lifting foot carries the base until it lifts):
    rare, and then the neutral base keeps every foot in reach and gives up balance margin, but
    never leaves the support polygon."""
    from deepgait_warp.planner.support import support_margin_m
    from deepgait_warp.planner import static_check as sc

    n = 256
    env = make(n=n, episode={"start_stance": stance})
    failures = 0
    for ci in range(5):
        a = encode_example(env.cfg.action, ci, n=n)
        prop, _ = decode_actions(a, env.phase, env.view.height_at, env.cfg.action)
        bad = sc.static_check(env.phase, prop) != FEASIBLE
        failures += int(bad.sum())
        assert bool(sc._reach_ok(prop, prop.contacts)[bad].all())
        assert bool((support_margin_m(prop.position[bad, :2], prop.feet[bad, :, :2], prop.contacts[bad]) > 0).all())
    assert failures == 0 if stance == "hfe" else failures <= 0.01 * 5 * n


def test_a_lift_keeps_its_base_in_the_lifting_foots_reach():
    """The lifting foot carries the base until it lifts: with ``neutral_base_reach = "both_phases"``
    the zero-offset lift's base lies in the reach box of all four feet, so the LP's kinematic rows
    of the old stance hold at the proposal; with "stance" (the older decoding) only the three
    remaining feet bound it, and from the wide default stance some lifts leave the fourth's box."""
    import dataclasses

    from deepgait_warp.planner import static_check as sc

    n = 256
    outside = {}
    for reach in ("both_phases", "stance"):
        env = make(n=n, episode={"start_stance": "default"})
        cfg = dataclasses.replace(env.cfg.action, neutral_base_reach=reach)
        outside[reach] = 0
        for ci in range(1, 5):
            prop, _ = decode_actions(encode_example(cfg, ci, n=n), env.phase, env.view.height_at, cfg)
            outside[reach] += int((~sc._reach_ok(prop, env.phase.contacts)).sum())
    assert outside["both_phases"] <= 0.01 * 4 * n < outside["stance"], outside


def _start_feet_local_xy(env: PlannerEnv) -> torch.Tensor:
    """(N,4,2) start feet relative to the base, in the base's heading frame (m)."""
    from deepgait_warp.frames import rotate_xy_by_yaw

    rel = env.phase.feet[..., :2] - env.phase.position[:, None, :2]
    return rotate_xy_by_yaw(rel, -env.phase.yaw)


@pytest.mark.parametrize("stance", ["default", "hfe"])
def test_starts_stand_around_the_configured_stance(stance):
    from deepgait_warp.robot.reach import start_stance_feet_xy

    env = make(64, episode={"start_stance": stance})
    local = _start_feet_local_xy(env)
    nominal = start_stance_feet_xy(stance).float()
    # ± foot_box_m / 2 = 5 cm per axis, plus what the base's roll and pitch (≤ 0.1 rad) shift
    assert (local - nominal).abs().amax() < 0.05 + 0.06
    assert (local - nominal).mean(0).abs().amax() < 0.02
    # the two stances are told apart: the default stance is 9 cm wider
    width = local[..., 1].abs().mean()
    assert (width > 0.22) if stance == "default" else (width < 0.18)


def test_a_policy_is_evaluated_from_the_start_stance_it_was_trained_on():
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.learning.shipped import resolve_policy
    from deepgait_warp.planner.policy import load_planner_policy

    from deepgait_warp.learning.run_config import env_table_of

    for terrain in ("flat_world", "temple_ascent"):
        meta = load_planner_policy(resolve_policy(None, "planner", terrain)).meta
        table = env_table_of(meta, "planner")  # the policy's env config, whichever layout its metadata has
        assert table["episode"]["start_stance"] == "hfe"
        # on another terrain too, whatever that terrain's default config says
        table["episode"]["start_stance"] = "default"
        assert env_config_for(meta, "random_stairs", 4, 0).episode.start_stance == "default"
        table["episode"]["start_stance"] = "hfe"
        assert env_config_for(meta, "random_stairs", 4, 0).episode.start_stance == "hfe"


def test_a_policy_can_be_evaluated_from_another_start_stance(capsys):
    """``--start-stance`` (``env_config_for(start_stance=...)``) overrides the policy's own stance,
    and an unknown name is refused in one line before any work."""
    from deepgait_warp.cli import main
    from deepgait_warp.learning.shipped import resolve_policy
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.policy import load_planner_policy

    meta = load_planner_policy(resolve_policy(None, "planner", "flat_world")).meta
    own = env_config_for(meta, "flat_world", 4, 0).episode.start_stance
    other = "reach" if own != "reach" else "hfe"
    assert env_config_for(meta, "flat_world", 4, 0, other).episode.start_stance == other
    assert env_config_for(None, "flat_world", 4, 0, other).episode.start_stance == other
    assert main(["eval", "planner", "--terrain", "flat_world", "--episodes", "2", "--start-stance", "wide"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--start-stance" in err[0] and "'wide'" in err[0] and "default" in err[0], err


def test_an_unknown_start_stance_is_named():
    from deepgait_warp.errors import UserInputError

    with pytest.raises(UserInputError, match="start_stance.*'wide'.*default.*hfe"):
        default_config(episode={"start_stance": "wide"})


def test_the_lp_table_sets_the_transition_check_and_evaluation_uses_the_sound_default():
    """[lp] in a planner config reaches the env's transition check; evaluation measures every policy
    with the default (continuous) LP, whatever LP it trained with."""
    from deepgait_warp.errors import UserInputError
    from deepgait_warp.feasibility import FeasibilityConfig
    from deepgait_warp.planner.evaluate import env_config_for

    assert FeasibilityConfig().mode == "continuous"
    env = make(4, feasibility="lp", lp={"mode": "discrete", "samples_per_phase": 5})
    assert env.transition.lp_config.mode == "discrete" and env.transition.lp_config.samples_per_phase == 5
    meta = {"env_config": {"terrain": "flat_world", "lp": {"mode": "discrete"}}}
    assert env_config_for(meta, "flat_world", 4, 0).lp.mode == "continuous"
    with pytest.raises(UserInputError, match="lp.mode.*'exact'.*continuous.*discrete|lp.mode.*'exact'.*discrete"):
        default_config(lp={"mode": "exact"})
