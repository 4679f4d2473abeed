"""A run's config.toml replays it: one shape for every env, read back by ``train X --config``."""

import tomllib

import pytest
import torch

from deepgait_warp import __version__
from deepgait_warp.cli import main
from deepgait_warp.learning import load_checkpoint
from deepgait_warp.learning.run_config import PROVENANCE_KEYS


def _doc(run_dir):
    return tomllib.loads((run_dir / "config.toml").read_text())


def _same_weights(run_a, run_b):
    a = load_checkpoint(sorted((run_a / "checkpoints").glob("*.pt"))[-1])["actor_state_dict"]
    b = load_checkpoint(sorted((run_b / "checkpoints").glob("*.pt"))[-1])["actor_state_dict"]
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _replay_matches(first, second, kind, extra_tables=()):
    doc_a, doc_b = _doc(first), _doc(second)
    assert doc_a["kind"] == kind and doc_a["package_version"] == __version__
    assert doc_a["git_commit"] and doc_a["git_commit"] == doc_b["git_commit"]
    assert set(doc_a) == set(PROVENANCE_KEYS) | {"run", kind, "ppo", *extra_tables}
    assert {k: v for k, v in doc_a.items()} == {k: v for k, v in doc_b.items()}
    assert _same_weights(first, second)


def test_planner_run_config_replays_the_run(tmp_path, capsys):
    extra = tmp_path / "extra.toml"
    extra.write_text("[planner.episode]\nmax_phases = 12\n[ppo.algorithm]\nlearning_rate = 0.001\n")
    first, second = tmp_path / "a", tmp_path / "b"
    assert main(["train", "planner", "--terrain", "flat_world", "--num-envs", "8", "--iterations", "1",
                 "--steps-per-env", "4", "--seed", "3", "--run-dir", str(first), "--config", str(extra)]) == 0
    doc = _doc(first)
    assert doc["run"] == {"seed": 3, "iterations": 1} and doc["planner"]["seed"] == 3
    assert doc["planner"]["episode"]["max_phases"] == 12 and doc["ppo"]["algorithm"]["learning_rate"] == 0.001
    assert doc["ppo"]["num_steps_per_env"] == 4 and doc["planner"]["num_envs"] == 8
    # The run's own file, no other flag: the same settings, the same weights.
    assert main(["train", "planner", "--config", str(first / "config.toml"), "--run-dir", str(second)]) == 0
    _replay_matches(first, second, "planner")
    # A flag given still wins over the file.
    third = tmp_path / "c"
    assert main(["train", "planner", "--config", str(first / "config.toml"), "--run-dir", str(third),
                 "--num-envs", "6"]) == 0
    assert _doc(third)["planner"]["num_envs"] == 6 and _doc(third)["planner"]["episode"]["max_phases"] == 12


def test_controller_run_config_replays_the_run(tmp_path, capsys):
    extra = tmp_path / "extra.toml"
    extra.write_text("[controller]\nepisode_length_s = 0.5\n[sim]\nkp_nm_per_rad = 380.0\n")
    first, second = tmp_path / "a", tmp_path / "b"
    assert main(["train", "controller", "--num-envs", "4", "--iterations", "1", "--steps-per-env", "4",
                 "--run-dir", str(first), "--config", str(extra)]) == 0
    doc = _doc(first)
    assert doc["sim"]["kp_nm_per_rad"] == 380.0 and doc["sim"]["effort_limit_nm"] == 40.0
    assert doc["controller"]["episode_length_s"] == 0.5 and "sim" not in doc["controller"]
    assert main(["train", "controller", "--config", str(first / "config.toml"), "--run-dir", str(second)]) == 0
    _replay_matches(first, second, "controller", extra_tables=("sim",))


@pytest.mark.parametrize("text, message", [
    ('kind = "controller"\n[controller]\nnum_envs = 4\n', "is the config of a 'controller' run"),
    ("[planner]\nnum_envs = 4\n[physics]\nx = 1\n", "unknown top-level key 'physics'"),
    ("[sim]\nkp_nm_per_rad = 1.0\n", "unknown top-level key 'sim'"),          # a planner has no physics
    ("[run]\nepochs = 3\n", "[run] key 'epochs' is unknown"),
    ("[run]\niterations = 0\n", "[run] iterations = 0"),
    ("[ppo]\nlearning_rat = 0.1\n", "[ppo] key 'learning_rat' is unknown"),
    ("[ppo.algorithm]\nlearning_rat = 0.1\n", "[ppo.algorithm] key 'learning_rat' is unknown"),
    ("planner = 3\n", "must be a table [planner]"),
])
def test_bad_run_configs_get_one_line(tmp_path, capsys, text, message):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["train", "planner", "--terrain", "flat_world", "--iterations", "1", "--run-dir",
                 str(tmp_path / "r"), "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "r").exists()


def test_required_settings_without_a_config(tmp_path, capsys):
    assert main(["train", "planner", "--iterations", "1", "--run-dir", str(tmp_path / "r")]) == 2
    assert "--terrain: required" in capsys.readouterr().err
    assert main(["train", "planner", "--terrain", "flat_world", "--run-dir", str(tmp_path / "r")]) == 2
    assert "--iterations: required" in capsys.readouterr().err


def test_resume_refuses_changed_settings_but_takes_a_larger_total(tmp_path, capsys):
    run = tmp_path / "run"
    base = ["train", "planner", "--terrain", "flat_world", "--num-envs", "4", "--steps-per-env", "2", "--run-dir", str(run)]
    assert main(base + ["--iterations", "1"]) == 0
    assert main(base + ["--iterations", "2", "--resume", "--steps-per-env", "3"]) == 2
    assert "differs from the run's config.toml" in capsys.readouterr().err
    assert main(base + ["--iterations", "2", "--resume"]) == 0
    assert _doc(run)["run"]["iterations"] == 2


def test_a_bare_resume_continues_with_the_runs_own_config(tmp_path):
    """A run started from a --config file resumes with --resume alone: the run's config.toml
    supplies its settings (here a phase budget and a start stance the defaults lack)."""
    config = tmp_path / "c.toml"
    config.write_text("[planner.episode]\nmax_phases = 40\nstart_stance = \"reach\"\n")
    run = tmp_path / "run"
    base = ["train", "planner", "--terrain", "flat_world", "--num-envs", "4", "--steps-per-env", "2", "--run-dir", str(run)]
    assert main(base + ["--iterations", "1", "--config", str(config)]) == 0
    assert main(base + ["--iterations", "2", "--resume"]) == 0
    doc = _doc(run)
    assert doc["run"]["iterations"] == 2
    assert doc["planner"]["episode"]["max_phases"] == 40 and doc["planner"]["episode"]["start_stance"] == "reach"
