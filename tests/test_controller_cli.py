"""The controller's CLI: bad input exits 2 with one line; a tiny train -> ONNX parity -> eval."""

import json

import pytest
import torch

from deepgait_warp.cli import main


@pytest.mark.parametrize("argv", [
    ["train", "controller", "--run-dir", "X"],                                   # --iterations missing
    ["train", "controller", "--iterations", "0", "--run-dir", "X"],
    ["train", "controller", "--iterations", "two", "--run-dir", "X"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--num-envs", "0"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--terrain", "moon"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--device", "tpu"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--seed", "-3"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--config", "/nonexistent.toml"],
    ["eval", "controller", "--episodes", "0"],
    ["eval", "controller", "--policy", "/nonexistent.pt"],
    ["eval", "controller", "--terrain", "moon"],
    ["eval", "controller", "--controller", "zero", "--policy", "x.pt"],
    ["eval", "controller", "--controller", "magic"],
    ["eval", "controller", "--plan-preset", "gallop"],
    ["eval", "controller", "--torque-limit-nm", "0"],
    ["eval", "controller", "--terrain", "temple_ascent", "--region", "moon"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--action-base", "magic"],
    ["train", "controller", "--iterations", "1", "--run-dir", "X", "--action-scale", "9"],
    ["bench", "controller", "--num-envs", "-1"],
    ["bench", "controller", "--steps", "many"],
    ["bench", "controller", "--terrain", "moon"],
    ["eval", "controller", "--backend", "bullet"],
    ["eval", "controller", "--backend", "mujoco_c", "--device", "cuda"],
])
def test_bad_input_exits_2_with_one_line(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("deepgait: error:")


def test_bad_config_file_and_run_dir(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[controller]\nepisode_length_s = -1.0\n")
    assert main(["train", "controller", "--iterations", "1", "--run-dir", str(tmp_path / "r"), "--config", str(bad)]) == 2
    assert "controller.episode_length_s" in capsys.readouterr().err
    bad.write_text("[controller]\nfrobnicate = 1\n")
    assert main(["train", "controller", "--iterations", "1", "--run-dir", str(tmp_path / "r"), "--config", str(bad)]) == 2
    bad.write_text("not toml [")
    assert main(["train", "controller", "--iterations", "1", "--run-dir", str(tmp_path / "r"), "--config", str(bad)]) == 2
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["train", "controller", "--iterations", "1", "--run-dir", str(afile)]) == 2
    notpolicy = tmp_path / "p.pt"
    notpolicy.write_text("garbage")
    assert main(["eval", "controller", "--policy", str(notpolicy)]) == 2


def test_tiny_training_run_onnx_parity_resume_and_eval(tmp_path, capsys):
    from deepgait_warp.controller.config import ControllerEnvConfig
    from deepgait_warp.controller.env import ControllerEnv
    from deepgait_warp.learning import load_policy

    run = tmp_path / "run"
    common = ["--num-envs", "4", "--steps-per-env", "8", "--run-dir", str(run)]
    assert main(["train", "controller", "--iterations", "1", *common]) == 0
    assert (run / "policy.onnx").is_file() and (run / "config.toml").is_file()
    assert main(["train", "controller", "--iterations", "1", *common]) == 2          # exists, no --resume
    assert main(["train", "controller", "--iterations", "2", "--resume", *common]) == 0
    ckpt = sorted((run / "checkpoints").glob("*.pt"))[-1]

    env = ControllerEnv(ControllerEnvConfig(num_envs=4), seed=1)
    for _ in range(5):
        env.step(0.3 * torch.randn(4, 12))
    obs = env.get_observations()
    a_pt = load_policy(ckpt)(obs)
    a_onnx = load_policy(run / "policy.onnx")(obs)
    assert a_pt.shape == (4, 12)
    assert torch.allclose(a_pt, a_onnx, atol=1e-5)

    # A new run from that checkpoint under changed settings continues its iteration count.
    run2 = tmp_path / "run2"
    changed = tmp_path / "changed.toml"
    changed.write_text("[controller.plan]\nstep_length_max_m = 0.2\n")
    capsys.readouterr()
    assert main(["train", "controller", "--iterations", "3", "--num-envs", "4", "--steps-per-env", "8",
                 "--run-dir", str(run2), "--config", str(changed), "--init-from", str(ckpt)]) == 0
    assert "it 3/3" in capsys.readouterr().out and (run2 / "checkpoints" / "model_00003.pt").is_file()
    assert "step_length_max_m = 0.2" in (run2 / "config.toml").read_text()
    assert main(["train", "controller", "--iterations", "2", "--num-envs", "4", "--run-dir", str(tmp_path / "r3"),
                 "--init-from", str(ckpt)]) == 2                                          # not above 2 iterations
    assert main(["train", "controller", "--iterations", "5", "--num-envs", "4", "--run-dir", str(run2),
                 "--init-from", str(ckpt)]) == 2                                          # folder has checkpoints
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("deepgait: error:")]
    assert len(lines) == 2

    capsys.readouterr()
    assert main(["eval", "controller", "--policy", str(run / "policy.onnx"), "--episodes", "2", "--num-envs", "2",
                 "--json", "--no-baselines", "--config", str(_short_episodes(tmp_path))]) == 0
    out = json.loads(capsys.readouterr().out)
    (row,) = out["rows"]
    assert row["episodes"] == 2 and 0.0 <= row["contact_schedule_agreement"] <= 1.0


def _short_episodes(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text("[controller]\nepisode_length_s = 0.3\n")
    return p


def test_shipped_policy_evaluates_and_bench_runs(tmp_path, capsys):
    from deepgait_warp.controller.evaluate import SHIPPED_POLICY

    assert SHIPPED_POLICY.is_file() and SHIPPED_POLICY.with_suffix(".onnx").is_file()
    assert main(["eval", "controller", "--episodes", "2", "--num-envs", "2", "--json",
                 "--config", str(_short_episodes(tmp_path))]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = {r["controller"]: r for r in out["rows"]}
    assert set(rows) == {"policy", "zero", "model_based"} and out["episodes"] == 2
    assert rows["policy"]["policy"].endswith("controller_flat_world.pt")
    assert all(r["episodes"] == 2 and r["planned_touchdowns"] == rows["zero"]["planned_touchdowns"] for r in rows.values())
    assert rows["zero"]["footholds_within_5cm"] in (0.0, None)  # standing still reaches no planned foothold
    assert main(["bench", "controller", "--num-envs", "4", "--steps", "5", "--json"]) == 0
    bench = json.loads(capsys.readouterr().out)
    assert bench["physics_step_ms"] > 0 and "observations" in bench["parts_ms"]


def test_residual_policy_trains_exports_and_evaluates_on_the_model_based_controller(tmp_path, capsys):
    run = tmp_path / "residual"
    episodes = tmp_path / "episodes.toml"
    episodes.write_text("[controller]\nepisode_length_s = 2.5\n")
    assert main(["train", "controller", "--iterations", "1", "--num-envs", "4", "--steps-per-env", "8",
                 "--run-dir", str(run), "--action-base", "model_based", "--action-scale", "0.1",
                 "--plan-preset", "slow_crawl", "--config", str(episodes)]) == 0
    config = (run / "config.toml").read_text()
    assert 'action_base = "model_based"' in config and "action_scale = 0.1" in config
    capsys.readouterr()
    assert main(["eval", "controller", "--policy", str(run / "policy.onnx"), "--episodes", "2", "--num-envs", "2",
                 "--plan-preset", "slow_crawl", "--json", "--config", str(episodes)]) == 0
    rows = {r["controller"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    # A barely trained residual stays close to the model-based controller it moves.
    assert rows["policy"]["planned_touchdowns"] == rows["model_based"]["planned_touchdowns"] > 0
    assert rows["policy"]["footholds_within_5cm"] >= rows["model_based"]["footholds_within_5cm"] - 0.5


def test_shipped_residual_policy_places_its_feet(tmp_path, capsys):
    """The shipped residual controller (a policy on the model-based controller's targets): its
    checkpoint and ONNX carry the base it was trained on, and on fast crawl plans it reaches
    planned footholds where zero actions reach none (same plans and starts)."""
    from deepgait_warp.controller.evaluate import load_controller_policy
    from deepgait_warp.controller.model_based import ResidualPolicy, as_env_controller
    from deepgait_warp.learning.shipped import POLICY_DIR

    pt = POLICY_DIR / "controller_residual_flat_world.pt"
    for path in (pt, pt.with_suffix(".onnx")):
        assert isinstance(as_env_controller(load_controller_policy(str(path))), ResidualPolicy)
    config = tmp_path / "ep.toml"
    config.write_text("[controller]\nepisode_length_s = 3.0\n")
    assert main(["eval", "controller", "--policy", str(pt), "--episodes", "4", "--num-envs", "4", "--seed", "101",
                 "--plan-preset", "fast_crawl", "--json", "--config", str(config)]) == 0
    rows = {r["controller"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    assert rows["policy"]["planned_touchdowns"] >= 20
    assert rows["policy"]["footholds_within_5cm"] >= 0.8 and rows["zero"]["footholds_within_5cm"] in (0.0, None)


def test_eval_controller_on_the_newton_backend(capsys):
    assert main(["eval", "controller", "--controller", "zero", "--no-baselines", "--backend", "newton",
                 "--num-envs", "2", "--episodes", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["backend"] == "newton" and [r["controller"] for r in out["rows"]] == ["zero"]
    assert out["rows"][0]["episodes"] == 2

