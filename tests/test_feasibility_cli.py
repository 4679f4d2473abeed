"""deepgait feasibility check: output and bad input (one stderr line, exit 2)."""

import copy
import json

import pytest

from deepgait_warp.cli import main


FEET = [[0.34, 0.2, 0.0], [0.34, -0.2, 0.0], [-0.34, 0.2, 0.0], [-0.34, -0.2, 0.0]]
PHASE = {"base_position": [0, 0, 0.5], "base_rpy": [0, 0, 0], "base_velocity": [0, 0, 0], "feet": FEET,
         "contacts": [1, 1, 1, 1], "t_elapsed": 0.5, "t_switch": 0.5}
GOOD = {"from": copy.deepcopy(PHASE), "to": copy.deepcopy(PHASE)}


def write(tmp_path, data, raw=None):
    p = tmp_path / "cases.json"
    p.write_text(raw if raw is not None else json.dumps(data))
    return str(p)


def test_check_json_output(tmp_path, capsys):
    far = copy.deepcopy(GOOD)
    far["from"]["base_position"] = [0.5, 0, 0.5]
    far["to"]["base_position"] = [0.5, 0, 0.5]
    far["mu"] = 0.5
    assert main(["feasibility", "check", write(tmp_path, [GOOD, far]), "--json"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert lines[0]["feasible"] and lines[0]["status"] == "FEASIBLE" and len(lines[0]["com_control_point"]) == 3
    assert not lines[1]["feasible"] and lines[1]["status"] == "INFEASIBLE" and lines[1]["com_control_point"] is None
    assert main(["feasibility", "check", write(tmp_path, [GOOD])]) == 0
    assert "FEASIBLE" in capsys.readouterr().out


def _mutate(path, value):
    case = copy.deepcopy(GOOD)
    target = case
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return [GOOD, case]


BAD = [
    (_mutate(("to", "t_switch"), KeyError), "cases[1].to.t_switch"),
    (_mutate(("from", "spin"), 1.0), "cases[1].from.spin"),
    (_mutate(("extra",), 1), "cases[1].extra"),
    (_mutate(("from", "base_velocity"), [0, 0]), "cases[1].from.base_velocity"),
    (_mutate(("to", "feet"), FEET[:2]), "cases[1].to.feet"),
    (_mutate(("from", "base_position"), [0, float("nan"), 0.5]), "cases[1].from.base_position[1]"),
    (_mutate(("to", "t_elapsed"), -1.0), "cases[1].to.t_elapsed"),
    (_mutate(("to", "contacts"), [1, 0, 0, 0]), "cases[1].to.contacts"),
    (_mutate(("mu",), -0.3), "cases[1].mu"),
    (_mutate(("to",), KeyError), "cases[1].to"),
]


@pytest.mark.parametrize("data,needle", BAD)
def test_bad_case_one_line_exit_2(tmp_path, capsys, data, needle):
    # json.dumps writes NaN as the (non-standard) token NaN, which Python's json reads back
    assert main(["feasibility", "check", write(tmp_path, data)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


@pytest.mark.parametrize("raw,needle", [("[{]", "bad JSON"), ("{}", "list of cases"), ("[]", "list of cases")])
def test_bad_file(tmp_path, capsys, raw, needle):
    assert main(["feasibility", "check", write(tmp_path, None, raw)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_unreadable_file(tmp_path, capsys):
    assert main(["feasibility", "check", str(tmp_path / "missing.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot read" in err[0]


def test_bench_runs(capsys):
    assert main(["bench", "feasibility", "--num", "40", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["batched_checks_per_s"] > 0 and out["sequential_checks_per_s"] > 0 and out["ratio"] > 0
    if "reference_checks_per_s" in out:  # the reference extra is installed: timed on the same cases
        assert out["num_reference"] == 40 and out["reference_checks_per_s"] > 0
        assert 0.0 <= out["reference_agreement"] <= 1.0
    else:  # not installed: one line saying so, not an error
        assert "not installed" in out["reference"] and "\n" not in out["reference"]


def test_bench_table_names_the_reference(capsys):
    assert main(["bench", "feasibility", "--num", "20"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert sum("reference" in line for line in lines) == 1


def test_bench_times_the_mode_it_is_given(capsys):
    assert main(["bench", "feasibility", "--num", "24", "--mode", "continuous", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mode"] == "continuous" and out["batched_repeats"] >= 3
    low, high = out["batched_checks_per_s_range"]
    assert low <= out["batched_checks_per_s"] <= high
    assert out["counts"]["total"] == 24


def test_bench_refuses_an_unknown_mode(capsys):
    assert main(["bench", "feasibility", "--mode", "sampled"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--mode: invalid choice: 'sampled'" in err[0] and "'continuous'" in err[0]
