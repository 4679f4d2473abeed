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


def test_a_shipped_policy_seeds_a_new_run(tmp_path, capsys):
    """--init-from a shipped (actor-only) planner: the run starts from its actor weights and
    iteration count, with a fresh critic and optimiser, and trains on."""
    from deepgait_warp.learning.shipped import resolve_policy

    shipped = resolve_policy(None, "planner", "flat_world")
    state = torch.load(shipped, weights_only=False)
    assert "critic_state_dict" not in state and "optimizer_state_dict" not in state
    done = int(state["iteration"])
    run = tmp_path / "run"
    assert main(["train", "planner", "--terrain", "flat_world", "--num-envs", "8", "--steps-per-env", "4",
                 "--run-dir", str(run), "--feasibility", "static", "--iterations", str(done + 1),
                 "--init-from", str(shipped)]) == 0
    assert f"it {done + 1}/{done + 1}" in capsys.readouterr().out
    seeded = torch.load(run / "checkpoints" / f"model_{done:05d}.pt", weights_only=False)
    for key, value in state["actor_state_dict"].items():
        assert torch.equal(seeded["actor_state_dict"][key], value), key
    trained = torch.load(run / "checkpoints" / f"model_{done + 1:05d}.pt", weights_only=False)
    assert "critic_state_dict" in trained and "optimizer_state_dict" in trained
    assert any(not torch.equal(trained["actor_state_dict"][k], v) for k, v in state["actor_state_dict"].items())


def test_init_from_a_planner_with_other_step_ranges_is_refused_in_one_line(tmp_path, capsys):
    """A clone written with 0.45 m foot steps (scripts/clone_crawl.py) seeds a run only where the
    run decodes its action numbers with the same ranges."""
    from deepgait_warp.learning.checkpoint import load_checkpoint, save_checkpoint
    from deepgait_warp.learning.shipped import resolve_policy

    state = load_checkpoint(resolve_policy(None, "planner", "temple_ascent"))
    table = state["meta"]["env_config"]["planner"]
    state["meta"]["env_config"]["planner"] = dict(table, action=dict(table["action"], foot_step_x_range_m=[-0.1, 0.45]))
    wide = tmp_path / "wide.pt"
    save_checkpoint(wide, state)
    done = int(state["iteration"])
    base = ["train", "planner", "--terrain", "temple_ascent", "--num-envs", "4", "--steps-per-env", "2",
            "--feasibility", "static", "--iterations", str(done + 1), "--init-from", str(wide)]
    capsys.readouterr()
    assert main(base + ["--run-dir", str(tmp_path / "refused")]) == 2
    lines = [l for l in capsys.readouterr().err.splitlines() if l.strip()]
    assert len(lines) == 1 and "foot_step_x_range_m = [-0.1, 0.45], this run with [-0.1, 0.3]" in lines[0], lines
    assert not list((tmp_path / "refused").glob("checkpoints/*.pt"))
    config = tmp_path / "wide.toml"
    config.write_text("[planner.action]\nfoot_step_x_range_m = [-0.1, 0.45]\n")
    assert main(base + ["--run-dir", str(tmp_path / "run"), "--config", str(config)]) == 0
    assert (tmp_path / "run" / "checkpoints" / f"model_{done + 1:05d}.pt").is_file()
