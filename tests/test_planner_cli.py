"""Planner commands: bad input gives one line and exit status 2; eval/plot on a tiny policy."""

import json

import pytest
import torch

from deepgait_warp.cli import main


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "planner", "--terrain", "moon", "--iterations", "1", "--run-dir", "X"],
        ["train", "planner", "--terrain", "flat_world", "--iterations", "0", "--run-dir", "X"],
        ["train", "planner", "--terrain", "flat_world", "--iterations", "2", "--num-envs", "0", "--run-dir", "X"],
        ["train", "planner", "--terrain", "flat_world", "--iterations", "2", "--num-envs", "abc", "--run-dir", "X"],
        ["train", "planner", "--terrain", "flat_world", "--iterations", "2"],
        ["train", "planner", "--terrain", "flat_world", "--iterations", "2", "--run-dir", "X", "--seed", "-1"],
        ["train", "planner", "--terrain", "flat_world", "--iterations", "2", "--run-dir", "X", "--feasibility", "magic"],
        ["eval", "planner", "--terrain", "flat_world", "--policy", "/nonexistent.pt"],
        ["eval", "planner", "--terrain", "moon"],
        ["eval", "planner", "--terrain", "flat_world", "--episodes", "0", "--policy", "/nonexistent.pt"],
        ["eval", "planner", "--terrain", "flat_world", "--episodes", "many"],
        ["plot", "plan", "--terrain", "flat_world", "--out", "x.png", "--policy", "/nonexistent.pt"],
        ["plot", "plan", "--terrain", "flat_world"],
        ["plot", "plan", "--terrain", "hills", "--out", "x.png"],
        ["bench", "planner", "--num-envs", "-3"],
        ["bench", "planner", "--terrain", "moon"],
        ["bench", "planner", "--policy", "/nonexistent.onnx"],
    ],
)
def test_bad_input_exits_2_with_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("deepgait: error:")


def test_resume_without_checkpoint_and_bad_files(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "planner", "--terrain", "flat_world", "--iterations", "2", "--run-dir", str(run),
                 "--resume", "--num-envs", "4"]) == 2
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    assert main(["eval", "planner", "--terrain", "flat_world", "--policy", str(junk)]) == 2
    assert main(["plot", "plan", "--terrain", "flat_world", "--policy", str(junk), "--out", str(tmp_path / "a.png")]) == 2
    assert main(["plot", "plan", "--terrain", "flat_world", "--policy", str(junk), "--out", str(tmp_path / "a.jpg")]) == 2
    assert main(["train", "planner", "--terrain", "flat_world", "--iterations", "2", "--run-dir", str(run),
                 "--init-from", str(junk), "--num-envs", "4"]) == 2
    missing = tmp_path / "missing.toml"
    assert main(["train", "planner", "--terrain", "flat_world", "--iterations", "2", "--run-dir", str(run),
                 "--config", str(missing), "--num-envs", "4"]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("[planner.episode]\nfocus_share = 0.5\n")                  # no focus_regions
    assert main(["train", "planner", "--terrain", "flat_world", "--iterations", "2", "--run-dir", str(run),
                 "--config", str(bad), "--num-envs", "4"]) == 2
    bad.write_text("[planner.episode]\nfocus_share = 0.5\nfocus_regions = \"lava\"\n")
    assert main(["train", "planner", "--terrain", "temple_ascent", "--iterations", "2", "--run-dir", str(run),
                 "--config", str(bad), "--num-envs", "4"]) == 2
    lines = [l for l in capsys.readouterr().err.splitlines() if l.strip()]
    assert len(lines) == 8 and all(l.startswith("deepgait: error:") for l in lines)
    assert "focus_regions" in lines[6] and "lava" in lines[7]


def test_train_resume_eval_plot_roundtrip(tmp_path, capsys):
    """A 2-iteration run, resumed to 3 (continues at iteration 2), then eval (--json) and plot."""
    run = tmp_path / "run"
    base = ["train", "planner", "--terrain", "flat_world", "--num-envs", "8", "--steps-per-env", "4",
            "--run-dir", str(run), "--feasibility", "static", "--seed", "1"]
    assert main(base + ["--iterations", "2"]) == 0
    assert (run / "checkpoints" / "model_00002.pt").is_file()
    capsys.readouterr()
    assert main(base + ["--iterations", "3", "--resume"]) == 0
    out = capsys.readouterr().out
    assert "it 3/3" in out and "it 1/3" not in out and "it 2/3" not in out
    ckpt = torch.load(run / "checkpoints" / "model_00003.pt", weights_only=False)
    assert ckpt["iteration"] == 3 and len(ckpt["meta"]["history"]) == 3
    # A second run started from the first one's checkpoint continues its iteration count.
    run2 = tmp_path / "run2"
    assert main(["train", "planner", "--terrain", "flat_world", "--num-envs", "8", "--steps-per-env", "4",
                 "--run-dir", str(run2), "--feasibility", "static", "--seed", "1", "--iterations", "4",
                 "--init-from", str(run / "checkpoints" / "model_00003.pt")]) == 0
    assert "it 4/4" in capsys.readouterr().out
    policy = run / "checkpoints" / "model_00003.pt"
    assert main(["eval", "planner", "--terrain", "flat_world", "--policy", str(policy), "--episodes", "6", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["episodes"] == 6 and 0.0 <= result["esr"] <= 1.0
    assert abs(result["esr"] + result["infeasible_rate"] + result["solver_failed_rate"] + result["time_out_rate"] - 1) < 1e-6
    png = tmp_path / "plan.png"
    assert main(["plot", "plan", "--terrain", "flat_world", "--policy", str(run / "policy.onnx"), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
