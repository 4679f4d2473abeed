"""Plans from planner rollouts: export (planner side), the file, the controller's library and CLI."""

import dataclasses
import json
import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest
import torch

from deepgait_warp.cli import main
from deepgait_warp.config import dump_toml, from_dict, to_dict
from deepgait_warp.controller.config import ControllerEnvConfig, PlanConfig, ResetConfig
from deepgait_warp.controller.env import ControllerEnv
from deepgait_warp.controller.plan_library import load_plan_library
from deepgait_warp.errors import UserInputError
from test_controller_env import FakePhysics

FOOT_H = FakePhysics.foot_point_height_m


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """4 episodes of the shipped flat-world planner (a few seconds)."""
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.learning.shipped import resolve_policy
    from deepgait_warp.planner.policy import load_planner_policy
    from deepgait_warp.planner.rollouts import export_plan_library

    torch.set_num_threads(1)
    path = resolve_policy(None, "planner", "flat_world")
    policy = load_planner_policy(path)
    out = tmp_path_factory.mktemp("plans") / "flat.npz"
    summary = export_plan_library(policy, env_config_for(policy.meta, "flat_world", 4, 0), out, policy_path=path)
    assert summary["kept"] >= 1 and summary["mean_phases"] >= 5
    return out


def make_env(path, share: float, n: int = 6, seed: int = 0, **kw):
    plan = PlanConfig(library_path=str(path) if path else "", library_share=share)
    cfg = ControllerEnvConfig(num_envs=n, episode_length_s=kw.pop("episode_length_s", 1.0), plan=plan,
                              reset=kw.pop("reset", ResetConfig(roll_pitch_range_rad=0.0)), **kw)
    be = FakePhysics(n)
    return ControllerEnv(cfg, physics=be, seed=seed), be


def test_the_written_file_holds_the_schema_both_sides_import(library):
    from deepgait_warp.plan_file import ARRAY_KEYS, META_KEYS, OPTIONAL_ARRAY_KEYS, VERSION

    data = np.load(library)
    assert set(ARRAY_KEYS + META_KEYS + OPTIONAL_ARRAY_KEYS) <= set(data.files)
    assert set(data.files) <= set(ARRAY_KEYS + META_KEYS + OPTIONAL_ARRAY_KEYS) | {"seed", "policy"}
    assert int(data["version"]) == VERSION


def test_file_round_trip_and_padding(library):
    data = np.load(library)
    lib = load_plan_library(library, "flat_world", 0)
    e, p = data["footholds"].shape[:2]
    assert lib.num_episodes == e and lib.max_phases == p == 51            # max_phases 50 + the initial phase
    assert torch.equal(lib.footholds, torch.as_tensor(data["footholds"]))
    assert str(data["terrain"]) == "flat_world" and str(data["policy"]).endswith("planner_flat_world.pt")
    assert (lib.num_phases >= 5).all()
    assert lib.contacts[:, 0].all()                                        # episodes start on four feet
    for i in range(e):                                                     # slots past the end repeat the last phase
        k = int(lib.num_phases[i])
        assert torch.equal(lib.footholds[i, k:], lib.footholds[i, k - 1].expand(p - k, 4, 3))
        assert torch.equal(lib.contacts[i, k:], lib.contacts[i, k - 1].expand(p - k, 4))
    # The start pose is the base the initial feet stand around.
    centre = lib.footholds[:, 0, :, :2].mean(1)
    assert (centre - lib.start_pose[:, :2]).norm(dim=1).max() < 0.1


def _write(path, data, **changes):
    np.savez(path, **(dict(data) | changes))
    return path


@pytest.mark.parametrize("change, words", [
    ({"footholds": np.zeros((2, 3, 4))}, "footholds have shape"),
    ({"contacts": np.ones((1, 1, 4), bool)}, "contacts has shape"),
    ({"num_phases": None}, "missing key 'num_phases'"),
    ({"num_phases": "zero"}, "num_phases"),
    ({"terrain": np.array("random_stairs")}, "terrain random_stairs"),
    ({"terrain_seed": np.array(7)}, "terrain seed 7"),
    ({"version": np.array(99)}, "format version 99"),
    ({"t_switch": "nan"}, "non-finite"),
])
def test_bad_files_give_one_line_errors(library, tmp_path, change, words):
    data = dict(np.load(library))
    key, value = next(iter(change.items()))
    if value is None:
        data.pop(key)
    elif isinstance(value, str) and key == "num_phases":
        data[key] = np.zeros_like(data[key])
    elif isinstance(value, str):
        data[key] = np.full_like(data[key], np.nan)
    else:
        data[key] = value
    bad = _write(tmp_path / "bad.npz", data)
    with pytest.raises(UserInputError) as exc:
        load_plan_library(bad, "flat_world", 0)
    msg = str(exc.value)
    assert words in msg and str(bad) in msg and "\n" not in msg


def test_unreadable_and_missing_files(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    for path in (junk, tmp_path / "missing.npz"):
        with pytest.raises(UserInputError, match="plan library"):
            load_plan_library(path)
    with pytest.raises(UserInputError, match="library_path"):
        from_dict(ControllerEnvConfig, {"plan": {"library_share": 0.5}}, where="controller")


def test_share_one_spawns_at_episode_starts_with_first_phase_targets(library):
    env, be = make_env(library, 1.0)
    lib = env.plan_library
    state = be.read_state()
    yaw = torch.atan2(state.base_rot_w[:, 1, 0], state.base_rot_w[:, 0, 0])
    # Which episode each robot drew: the one whose start pose it stands on.
    d = (state.base_pos_w[:, None, :2] - lib.start_pose[None, :, :2]).norm(dim=-1)
    ep = d.argmin(1)
    assert d.min(1).values.max() < 1e-5
    dyaw = torch.remainder(yaw - lib.start_pose[ep, 2] + math.pi, 2 * math.pi) - math.pi
    assert dyaw.abs().max() < 1e-5
    idx, targets, contacts, _ = env.plan.query(torch.zeros(6))
    assert (idx == 0).all() and contacts.all()
    expected = lib.footholds[ep, 0] + torch.tensor([0.0, 0.0, FOOT_H])
    assert torch.allclose(targets, expected, atol=1e-6)
    assert torch.allclose(env.plan.t0, lib.t_elapsed[ep, 0])
    # The spawn height puts the default-stance feet above the (flat) ground under the library pose.
    assert (state.feet_w[..., 2] > FOOT_H).all()


def test_plan_holds_the_last_phase_as_a_stance(library):
    lib = load_plan_library(library)
    gen = torch.Generator().manual_seed(3)
    plan, xy, yaw, ep = lib.sample(8, gen, foot_height_m=FOOT_H, hold_s=10.0)
    assert plan.num_phases == lib.max_phases + 1 and xy.shape == (8, 2) and yaw.shape == (8,)
    n = lib.num_phases[ep]
    rows = torch.arange(8)
    last = lib.footholds[ep, n - 1] + torch.tensor([0.0, 0.0, FOOT_H])
    assert torch.allclose(plan.footholds[rows, n], last)                 # the held stance ...
    assert plan.contacts[rows, n].all()                                  # ... on all four feet
    assert torch.allclose(plan.durations[rows, n], torch.full((8,), 10.0))
    assert torch.allclose(plan.durations[rows, 1], lib.t_elapsed[ep, 1] + lib.t_switch[ep, 1])
    # Past the episode's own phases, the robot stands on the last footholds for hold_s ...
    valid_s = (lib.t_elapsed[ep] + lib.t_switch[ep]).cumsum(1)[rows, n - 1] - plan.t0
    idx, targets, contacts, _ = plan.query(valid_s + 9.0)
    assert torch.equal(idx, n) and contacts.all() and torch.allclose(targets, last)
    # ... and after that too (the remaining slots repeat it).
    _, targets, contacts, _ = plan.query(valid_s + 100.0)
    assert contacts.all() and torch.allclose(targets, last)


def test_share_zero_repeats_cyclic_only_runs_and_mixed_shares_are_deterministic(library):
    plain, be0 = make_env(None, 0.0, episode_length_s=0.05)
    zero, be1 = make_env(library, 0.0, episode_length_s=0.05)
    for _ in range(8):                                                   # past a time-out and its resets
        plain.step(torch.zeros(6, 12))
        zero.step(torch.zeros(6, 12))
    assert torch.equal(plain.plan.footholds, zero.plan.footholds) and torch.equal(be0.base_pos, be1.base_pos)

    a, be_a = make_env(library, 0.5, n=32, episode_length_s=0.05)
    b, be_b = make_env(library, 0.5, n=32, episode_length_s=0.05)
    for _ in range(8):
        a.step(torch.zeros(32, 12))
        b.step(torch.zeros(32, 12))
    assert torch.equal(a.plan.footholds, b.plan.footholds) and torch.equal(be_a.base_pos, be_b.base_pos)
    # Both sources are present: library robots stand on a start pose, cyclic ones at the origin.
    on_start = (be_a.base_pos[:, None, :2] - a.plan_library.start_pose[None, :, :2]).norm(dim=-1).min(1).values < 1e-5
    at_origin = be_a.base_pos[:, :2].norm(dim=1) < 1e-6
    assert on_start.any() and at_origin.any() and (on_start | at_origin).all()


def test_config_round_trip_keeps_the_library_fields(library):
    cfg = from_dict(ControllerEnvConfig, {"plan": {"library_path": str(library), "library_share": 0.25}})
    again = from_dict(ControllerEnvConfig, tomllib.loads(dump_toml(to_dict(cfg))))
    assert again == cfg and again.plan.library_share == 0.25
    with pytest.raises(UserInputError, match="library_share"):
        from_dict(ControllerEnvConfig, {"plan": {"library_path": "x.npz", "library_share": 1.5}})


def test_sides_stay_apart():
    """The planner's export imports no simulator; the controller's reader no planner module."""
    code = ("import sys, deepgait_warp.planner.rollouts;"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('mujoco', 'mujoco_warp')];"
            "print(','.join(bad))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == ""
    code = ("import sys, deepgait_warp.controller.plan_library;"
            "print(','.join(m for m in sys.modules if m.startswith('deepgait_warp.planner')))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == ""


# --------------------------------------------------------------------------- CLI
def _one_error_line(capsys) -> str:
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("deepgait: error:"), err
    return err[0]


@pytest.mark.parametrize("argv", [
    ["plans", "export", "--terrain", "flat_world", "--episodes", "2", "--out", "x.txt"],
    ["plans", "export", "--terrain", "flat_world", "--episodes", "0", "--out", "x.npz"],
    ["plans", "export", "--terrain", "moon", "--episodes", "2", "--out", "x.npz"],
    ["plans", "export", "--terrain", "flat_world", "--episodes", "2"],
    ["plans", "export", "--terrain", "flat_world", "--episodes", "2", "--out", "x.npz", "--policy", "/no.pt"],
    ["plans", "export", "--terrain", "flat_world", "--episodes", "2", "--out", "x.npz", "--min-phases", "0"],
    ["eval", "controller", "--plans", "/nonexistent.npz"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--plans-share", "0.5"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--plans", "p.npz", "--plans-share", "1.5"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--plans", "p.npz", "--plans-share", "half"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--num-envs", "2", "--action-base", "planned_base"],
    ["eval", "controller", "--controller", "planned_base", "--num-envs", "2", "--episodes", "1"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--terrain-seed", "-1"],
    ["plans", "export", "--terrain", "random_stairs", "--episodes", "2", "--out", "x.npz", "--section", "nowhere"],
])
def test_bad_cli_input_exits_2_with_one_line(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    _one_error_line(capsys)
    assert not (tmp_path / "X").exists() and not (tmp_path / "x.npz").exists()   # nothing half-written


def test_export_then_eval_controller_on_the_plans(tmp_path, capsys, library):
    out = tmp_path / "p.npz"
    assert main(["plans", "export", "--terrain", "flat_world", "--episodes", "3", "--seed", "1",
                 "--out", str(out)]) == 0
    line = [x for x in capsys.readouterr().out.splitlines() if x.startswith("wrote")]
    assert len(line) == 1 and "3 of 3 episodes on flat_world kept" in line[0]
    lib = load_plan_library(out, "flat_world", 0)
    assert lib.num_episodes == 3            # the shipped flat planner walks every episode past 5 phases
    # Nobody reaches 51 phases: a one-line error, no file.
    assert main(["plans", "export", "--terrain", "flat_world", "--episodes", "2", "--out", str(tmp_path / "n.npz"),
                 "--min-phases", "52"]) == 2
    _one_error_line(capsys)
    assert not (tmp_path / "n.npz").exists()

    short = tmp_path / "short.toml"
    short.write_text("[controller]\nepisode_length_s = 0.3\n")
    assert main(["eval", "controller", "--episodes", "2", "--num-envs", "2", "--json", "--config", str(short),
                 "--plans", str(out)]) == 0
    text = capsys.readouterr().out
    res = json.loads(text)  # stdout holds only the JSON (Warp's chatter goes to stderr)
    assert res["plans"] == str(out.resolve()) and res["plans_share"] == 1.0 and res["episodes"] >= 2

    data = dict(np.load(out))
    data["terrain"] = np.array("random_stairs")
    stairs = _write(tmp_path / "stairs.npz", data)
    assert main(["eval", "controller", "--episodes", "2", "--num-envs", "2", "--plans", str(stairs)]) == 2
    assert "plans are for terrain random_stairs" in _one_error_line(capsys)


def test_train_with_plans_writes_them_into_the_run_config(tmp_path, library):
    run = tmp_path / "run"
    assert main(["train", "controller", "--iterations", "1", "--num-envs", "4", "--steps-per-env", "4",
                 "--run-dir", str(run), "--plans", str(library), "--config", str(_short(tmp_path))]) == 0
    saved = tomllib.loads((run / "config.toml").read_text())["controller"]["plan"]
    assert saved["library_path"] == str(library.resolve()) and saved["library_share"] == 0.5


def _short(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text("[controller]\nepisode_length_s = 0.3\n")
    return p


def test_rollout_is_batched_and_deterministic():
    """Two rollouts with the same seed give the same phases; every slot after the end repeats the last."""
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.learning.shipped import resolve_policy
    from deepgait_warp.planner.policy import load_planner_policy
    from deepgait_warp.planner.rollouts import rollout_phases

    policy = load_planner_policy(resolve_policy(None, "planner", "flat_world"))
    cfg = dataclasses.replace(env_config_for(policy.meta, "flat_world", 3, 5), feasibility="static")
    a, b = rollout_phases(policy, cfg), rollout_phases(policy, cfg)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert a["feet"].shape == (3, cfg.episode.max_phases + 1, 4, 3)
    assert math.isfinite(float(a["t_switch"].sum()))


# --------------------------------------------------------------------------- planned base poses
def test_sampled_plans_come_with_the_planned_base_of_each_phase(library):
    lib = load_plan_library(library)
    assert lib.has_base_poses
    plan, xy, _, ep = lib.sample(8, torch.Generator().manual_seed(4), foot_height_m=FOOT_H, hold_s=10.0,
                                 settle_s=0.5)
    # The initial four-foot stance lasts the settling time longer; the later phases as planned.
    assert torch.allclose(plan.durations[:, 0], lib.t_elapsed[ep, 0] + lib.t_switch[ep, 0] + 0.5)
    base_w, euler, ref_time = lib.base_poses(ep, plan)
    assert base_w.shape == euler.shape == (8, plan.num_phases, 3) and ref_time.shape == (8, plan.num_phases)
    n = lib.num_phases[ep]
    rows = torch.arange(8)
    # The plan clock starts at phase 0's reference instant; each later one is its start + t_elapsed.
    assert torch.allclose(ref_time[:, 0], plan.t0)
    start = plan.phase_end - plan.durations
    assert torch.allclose(ref_time[rows, n - 1], start[rows, n - 1] + lib.t_elapsed[ep, n - 1])
    assert torch.isinf(ref_time[rows, n]).all()                          # the held stance: no planned base
    assert torch.equal(base_w[rows, n - 1], lib.base_position[ep, n - 1])
    assert torch.equal(euler[:, 1], lib.base_euler[ep, 1])
    assert (base_w[:, 0, :2] - xy).norm(dim=1).max() < 1e-5               # phase 0's base is the spawn pose


@pytest.mark.parametrize("change, words", [
    ("drop base_euler", "without base_euler"),
    ("short base_position", "base_position has shape"),
    ("nan base_euler", "non-finite"),
])
def test_bad_base_poses_give_one_line_errors(library, tmp_path, change, words):
    data = dict(np.load(library))
    what, key = change.split()
    if what == "drop":
        data.pop(key)
    elif what == "short":
        data[key] = data[key][:, :-1]
    else:
        data[key] = np.full_like(data[key], np.nan)
    bad = _write(tmp_path / "bad.npz", data)
    with pytest.raises(UserInputError) as exc:
        load_plan_library(bad, "flat_world", 0)
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_planned_base_action_base_needs_a_plan_file_with_base_poses(library, tmp_path):
    with pytest.raises(UserInputError, match="library_share = 1"):
        make_env(library, 0.5, action_base="planned_base")
    data = dict(np.load(library))
    for key in ("base_position", "base_euler"):
        data.pop(key)
    old = _write(tmp_path / "old.npz", data)
    assert not load_plan_library(old).has_base_poses                    # an older file still loads ...
    with pytest.raises(UserInputError, match="no base poses"):        # ... but cannot drive planned_base
        make_env(old, 1.0, action_base="planned_base")


def test_a_residual_over_the_planned_base_gets_the_same_targets_in_training_and_as_a_wrapper(library):
    """Zero residual actions in an env whose actions move the planned-base controller give the same
    joint targets as that residual wrapped for a default-stance env (evaluation, deployment), reset
    after reset; the model-based base (support points, no planned poses) gives others."""
    from deepgait_warp.controller.model_based import ResidualPolicy, as_env_controller

    kw = dict(episode_length_s=0.3, action_scale=0.1)
    trained, be_t = make_env(library, 1.0, action_base="planned_base", **kw)
    wrapped, be_w = make_env(library, 1.0, episode_length_s=0.3)     # default-stance actions, their default scale
    support, be_s = make_env(library, 1.0, action_base="model_based", **kw)
    zero = lambda obs: torch.zeros(obs["actor"].shape[0], 12)  # noqa: E731
    zero.meta = {"env_config": {"controller": {"action_base": "planned_base", "action_scale": 0.1,
                                               "clip_actions": 4.0}}}
    residual = as_env_controller(zero)
    assert isinstance(residual, ResidualPolicy) and residual.action_base == "planned_base"
    act = residual.for_env(wrapped)
    assert hasattr(act, "set_phase_base")                              # the deployment tells it each phase
    obs = wrapped.get_observations()
    differs = False
    for _ in range(65):                                                # past two time-outs and their resets
        trained.step(torch.zeros(6, 12))
        obs, *_ = wrapped.step(act(obs))
        support.step(torch.zeros(6, 12))
        assert torch.allclose(be_t.targets, be_w.targets, atol=1e-6)
        differs |= not torch.allclose(be_t.targets, be_s.targets, atol=1e-3)
    assert differs
    assert len(be_t.resets) >= 3 and be_t.resets == be_w.resets


def test_plans_export_by_section_writes_crossings_with_base_poses(tmp_path, capsys):
    out = tmp_path / "rs.npz"
    argv = ["plans", "export", "--terrain", "random_stairs", "--episodes", "3", "--section", "all", "--seed", "2",
            "--feasibility", "static", "--min-phases", "1", "--terrain-seed", "3", "--out", str(out)]
    assert main(argv) == 0
    assert "crossings of every section" in capsys.readouterr().out
    lib = load_plan_library(out, "random_stairs", 3)
    assert lib.num_episodes == 3 and lib.has_base_poses
    # One episode per section: step up, step down, level, each from its own start.
    assert len({tuple(x) for x in lib.start_pose[:, :2].tolist()}) == 3
    assert main(argv[:-1] + [str(tmp_path / "again.npz")]) == 0
    again = load_plan_library(tmp_path / "again.npz", "random_stairs", 3)
    assert torch.equal(again.footholds, lib.footholds) and torch.equal(again.base_position, lib.base_position)


def test_planned_bases_follow_a_plan_padded_to_the_cyclic_plans_length(library):
    """With long episodes the env pads library plans to the cyclic generator's phase count; the
    planned bases are padded alike (held, no reference instant)."""
    env, _ = make_env(library, 1.0, action_base="planned_base", episode_length_s=30.0)
    lib = env.plan_library
    p = env.plan.num_phases
    assert p > lib.max_phases + 1
    base_w, _, ref_time = env.plan_bases
    assert base_w.shape == (6, p, 3) and env.model_based.ref_time_s.shape == (6, p)
    assert torch.isinf(ref_time[:, lib.max_phases + 1:]).all()
    env.step(torch.zeros(6, 12))


def test_library_robots_spawn_with_each_foot_over_its_first_foothold_on_two_levels(library, tmp_path):
    """On stairs a plan's first footholds lie on two levels: the spawned joints put every foot (by
    forward kinematics) over its own foothold, below the planned base, not at one stance height."""
    from deepgait_warp.robot.kinematics import forward_kinematics

    data = dict(np.load(library))
    data["footholds"] = data["footholds"].copy()
    data["footholds"][:, :, :2, 2] += 0.10                    # front feet on a 10 cm step (the fake ground is flat)
    stairs = _write(tmp_path / "stairs.npz", data)
    env, be = make_env(stairs, 1.0, action_base="planned_base",
                       reset=ResetConfig(roll_pitch_range_rad=0.0, joint_noise_rad=0.0))
    lib = env.plan_library
    d = (be.base_pos[:, None, :2] - lib.start_pose[None, :, :2]).norm(dim=-1)
    ep = d.argmin(1)
    feet_b = forward_kinematics(be.q, point="centre")         # (N, 4, 3) in the level, yawed base frame
    feet_w_z = be.base_pos[:, 2:3] + feet_b[..., 2]
    clearance = env.cfg.reset.spawn_clearance_m
    expected = lib.footholds[ep, 0, :, 2] + FOOT_H + clearance   # each foot hangs `clearance` above its foothold
    assert torch.allclose(feet_w_z, expected, atol=2e-3)
    assert torch.allclose(be.base_pos[:, 2], lib.base_position[ep, 0, 2] + clearance, atol=2e-3)
