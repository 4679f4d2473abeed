"""The shared training glue: a run folder, progress, resume, export and parity."""

from __future__ import annotations

import json

import numpy as np
import pytest

from deepgait_warp.cli import main
from deepgait_warp.learning import RunDir, export_onnx, load_policy, ppo_config, train_policy
from deepgait_warp.learning.checkpoint import load_checkpoint
from toy_env import ToyReachEnv


def _cfg(image: bool = False) -> dict:
    groups = {"actor": ["state", "image"] if image else ["state"], "critic": ["state"]}
    if image:
        groups["critic"] = ["state", "image"]
    cnn = {"output_channels": [4], "kernel_size": 3, "flatten": True} if image else None
    return ppo_config(obs_groups=groups, actor_hidden_dims=(32, 32), critic_hidden_dims=(32, 32),
                      cnn_cfg=cnn, num_steps_per_env=16, save_interval=5, learning_rate=1e-3)


def test_training_improves_and_writes_run_folder(tmp_path):
    lines = []
    run = train_policy(ToyReachEnv(128), _cfg(), tmp_path / "run", 30, seed=1, kind="toy",
                       resolved_config={"num_envs": 128}, printer=lines.append)
    assert isinstance(run, RunDir)
    for path in (run.config, run.onnx, run.onnx.with_suffix(".json"), run.plots / "learning_curves.png"):
        assert path.is_file(), path
    assert any(run.tensorboard.iterdir())
    history = load_checkpoint(run.latest_checkpoint())["meta"]["history"]
    first = np.mean([h["episode/success"] for h in history[:3] if "episode/success" in h])
    last = np.mean([h["episode/success"] for h in history[-3:] if "episode/success" in h])
    assert last > first + 0.2, (first, last)
    assert "samples/s" in lines[0] and "ETA" in lines[0] and "ESR" in lines[0]
    assert not list(run.root.rglob("*.tmp*")), "no temporary files are left behind"


def test_resume_continues_at_the_iteration_it_stopped(tmp_path):
    env_cfg = {"num_envs": 32}
    run = train_policy(ToyReachEnv(32), _cfg(), tmp_path / "run", 5, seed=0, kind="toy", resolved_config=env_cfg,
                       printer=lambda s: None)
    assert load_checkpoint(run.latest_checkpoint())["iteration"] == 5
    lines = []
    train_policy(ToyReachEnv(32), _cfg(), tmp_path / "run", 8, resume=True, seed=0, kind="toy",
                 resolved_config=env_cfg, printer=lines.append)
    assert lines[0].startswith("it 6/8")
    state = load_checkpoint(RunDir(tmp_path / "run").latest_checkpoint())
    assert state["iteration"] == 8
    assert [h["iteration"] for h in state["meta"]["history"]] == list(range(1, 9))
    written = json.loads(RunDir(tmp_path / "run").history.read_text())  # the run folder's history.json
    assert written["kind"] == "toy" and written["history"] == state["meta"]["history"]


def test_resume_refuses_other_settings_and_fresh_run_refuses_old_folder(tmp_path):
    train_policy(ToyReachEnv(16), _cfg(), tmp_path / "run", 2, kind="toy", resolved_config={"n": 16},
                 printer=lambda s: None)
    from deepgait_warp.errors import UserInputError

    with pytest.raises(UserInputError, match="--resume"):
        train_policy(ToyReachEnv(16), _cfg(), tmp_path / "run", 4, kind="toy", resolved_config={"n": 16},
                     printer=lambda s: None)
    with pytest.raises(UserInputError, match="'n' differs"):
        train_policy(ToyReachEnv(16), _cfg(), tmp_path / "run", 4, resume=True, kind="toy",
                     resolved_config={"n": 17}, printer=lambda s: None)
    with pytest.raises(UserInputError, match="no checkpoint"):
        train_policy(ToyReachEnv(16), _cfg(), tmp_path / "other", 4, resume=True, kind="toy",
                     resolved_config={"n": 16}, printer=lambda s: None)


def test_interrupt_saves_a_checkpoint(tmp_path):
    env = ToyReachEnv(16)
    real_step = env.step
    calls = {"n": 0}

    def step(actions):
        calls["n"] += 1
        if calls["n"] == 16 * 3 + 5:  # part-way through the 4th iteration
            raise KeyboardInterrupt
        return real_step(actions)

    env.step = step
    with pytest.raises(KeyboardInterrupt):
        train_policy(env, _cfg(), tmp_path / "run", 10, kind="toy", resolved_config={}, printer=lambda s: None)
    assert load_checkpoint(RunDir(tmp_path / "run").latest_checkpoint())["iteration"] == 3


@pytest.mark.parametrize("image", [False, True])
def test_onnx_export_matches_torch(tmp_path, image):
    run = train_policy(ToyReachEnv(16, image=image), _cfg(image), tmp_path / "run", 2, kind="toy",
                       resolved_config={}, printer=lambda s: None)
    out = tmp_path / "exported.onnx"
    assert main(["export", "--checkpoint", str(run.latest_checkpoint()), "--out", str(out)]) == 0
    assert export_onnx(run.latest_checkpoint(), out) <= 1e-5
    torch_policy = load_policy(run.latest_checkpoint())
    onnx_policy = load_policy(out)
    obs = ToyReachEnv(8, seed=3, image=image).get_observations()
    diff = (torch_policy(obs) - onnx_policy(obs)).abs().max().item()
    assert diff <= 1e-5
    assert json.loads(out.with_suffix(".json").read_text())["num_actions"] == 1


def test_export_bad_input(tmp_path, capsys):
    assert main(["export", "--checkpoint", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "x.onnx")]) == 2
    junk = tmp_path / "junk.pt"
    junk.write_text("not a checkpoint")
    assert main(["export", "--checkpoint", str(junk), "--out", str(tmp_path / "x.onnx")]) == 2
    assert main(["export", "--checkpoint", str(junk), "--out", str(tmp_path / "x.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("deepgait: error:") for line in err)
    assert not (tmp_path / "x.onnx").exists()


def test_rolling_mean_of_the_learning_curves():
    from deepgait_warp.learning.plots import rolling_mean

    assert rolling_mean([1.0, 2.0, 3.0, 4.0], 2) == [1.0, 1.5, 2.5, 3.5]
    assert rolling_mean([5.0, 7.0], 1) == [5.0, 7.0]
    assert rolling_mean([], 3) == []
