"""``deepgait sim stand`` / ``deepgait bench sim``: results and every bad-input case (exit 2)."""

import json

import pytest

from deepgait_warp.cli import main


@pytest.mark.parametrize("argv", [
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "2", "--seconds", "1", "--backend", "physx"],
    ["sim", "stand", "--terrain", "no_such_terrain", "--num-envs", "2", "--seconds", "1"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "0", "--seconds", "1"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "-3", "--seconds", "1"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "2", "--seconds", "0"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "2", "--seconds", "-1"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "2", "--seconds", "nan"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "two", "--seconds", "1"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "2"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "2", "--seconds", "1", "--device", "cuda:0",
     "--backend", "mujoco_c"],
    ["sim", "stand", "--terrain", "flat_world", "--num-envs", "2", "--seconds", "1", "--device", "tpu"],
    ["bench", "sim", "--num-envs", "2", "--steps", "8", "--backend", "bullet"],
    ["bench", "sim", "--num-envs", "2", "--steps", "8", "--terrain", "nowhere"],
    ["bench", "sim", "--num-envs", "0", "--steps", "8"],
    ["bench", "sim", "--num-envs", "2", "--steps", "0"],
    ["bench", "sim", "--num-envs", "2", "--steps", "-5"],
    ["bench", "sim", "--num-envs", "2", "--steps", "8", "--threads", "-1"],
])
def test_bad_input_exits_2_with_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("deepgait: error:") and "\n" not in err


def test_stand_json(capsys):
    assert main(["sim", "stand", "--terrain", "random_stairs", "--num-envs", "3", "--seconds", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["num_fallen"] == 0
    assert abs(out["base_height_min_m"] - out["nominal_base_height_m"]) < 0.1
    assert 0.0 < out["max_foot_penetration_m"] < 0.01
    assert out["control_steps"] == 50


def test_stand_text(capsys):
    assert main(["sim", "stand", "--terrain", "flat_world", "--num-envs", "2", "--seconds", "0.2"]) == 0
    text = capsys.readouterr().out
    assert "fallen: 0 of 2" in text and "penetration" in text and "base height" in text


def test_bench_json(capsys):
    assert main(["bench", "sim", "--num-envs", "4", "--steps", "40", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("robot_steps_per_s", "raw_mujoco_c_steps_per_s", "ratio_vs_raw", "python_overhead_per_control_step_ms"):
        assert out[key] > 0
    assert out["backend"] == "mujoco_c" and out["physics_steps"] == 40
