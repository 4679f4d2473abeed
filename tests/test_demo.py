"""``deepgait demo``: bad input is refused before anything is written."""

from pathlib import Path

import pytest

from deepgait_warp.cli import main


def test_demo_bad_input(tmp_path, capsys):
    for argv in (["demo", "--episodes", "0", "--out", str(tmp_path / "d")],
                 ["demo", "--episodes", "many", "--out", str(tmp_path / "d")],
                 ["demo", "--frobnicate"]):
        assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("deepgait: error:") for line in err)
    assert not (tmp_path / "d").exists()


def test_demo_writes_its_files_and_sane_figures(tmp_path, capsys):
    """The README's main job on a small setting: every file it names, figures in range."""
    import json

    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--episodes", "3", "--robots", "2"]) == 0
    printed = capsys.readouterr().out

    for name in ("terrain/temple_ascent.obj", "terrain/temple_ascent.toml"):
        assert (out / name).stat().st_size > 100, name
    for name in ("terrain/temple_ascent.png", "plan_flat_world.png", "plan_temple_ascent.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert not list(out.rglob("*.tmp*")), "a temporary file was left behind"

    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["planner"]) == {"flat_world", "temple_ascent"}
    for terrain, result in summary["planner"].items():
        assert result["feasibility"] == "lp" and result["seed"] == 7  # held-out seed
        for r in result["rows"]:
            assert r["episodes"] == 3
            ended = r["esr"] + r["infeasible_rate"] + r["solver_failed_rate"] + r["time_out_rate"]
            assert abs(ended - 1.0) < 1e-6, f"{terrain}: episode endings do not add up: {r}"  # float32 shares
            if r["policy"] == "zero actions":
                assert r["esr"] == 0.0  # standing still crosses nothing
    sections = {r["section"] for r in summary["planner"]["temple_ascent"]["rows"]}
    assert {"stairs_up", "gaps", "stepping_stones", "bridge", "stairs_down"} <= sections
    flat = {r["policy"]: r for r in summary["planner"]["flat_world"]["rows"]}
    assert set(flat) == {"policy", "zero actions", "scripted crawl", "heightmap crawl"}
    # The shipped Flat-World planner crosses (100 % over 300 episodes).
    assert flat["policy"]["esr"] >= 2 / 3
    assert 5 <= flat["policy"]["mean_phases_to_goal"] <= 200

    controller = summary["controller"]
    rows = {r["controller"]: r for r in controller["rows"]}
    assert set(rows) == {"policy", "zero", "model_based"} and controller["joint_torque_limit_nm"] == 40.0
    for r in rows.values():
        assert r["episodes"] == 16 and r["terrain"] == "flat_world"
        assert r["planned_touchdowns"] == rows["zero"]["planned_touchdowns"] > 0  # the same plans for every row
        assert 0.0 <= r["contact_schedule_agreement"] <= 1.0 and r["falls_per_minute"] >= 0.0
    assert rows["policy"]["policy"].endswith(".pt")
    # Standing still reaches no planned foothold; the model-based controller reaches most.
    assert rows["zero"]["footholds_within_5cm"] == 0.0
    assert rows["model_based"]["footholds_within_5cm"] >= 0.6   # 0.78 under hard elliptic friction (docs/controller.md)

    # The hierarchy in physics: both rows, their endings adding up, the recording written.
    hierarchy = summary["hierarchy"]
    assert [(h["terrain"], h["rows"][0]["section"]) for h in hierarchy] == [("temple_ascent", "bridge"),
                                                                             ("random_stairs", "step_up")]
    for h in hierarchy:
        r = h["rows"][0]
        assert r["episodes"] == 2 and h["seed"] == 7
        assert r["esr"] + r["fell_rate"] + r["infeasible_rate"] + r["time_out_rate"] == pytest.approx(1.0)
        assert 0.0 <= r["planner_only_esr"] <= 1.0
    # Temple-Ascent is deployed with the Random-Stairs planner (deployment/config.py).
    assert [Path(h["planner_policy"]).name for h in hierarchy] == ["planner_random_stairs.pt"] * 2
    gif = out / "hierarchy_temple_ascent_bridge.gif"
    assert gif.read_bytes()[:6] == b"GIF89a" and gif.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"

    table = (out / "summary.md").read_text()
    assert table in printed
    assert f"| flat_world | flat | policy | 3 | {100 * flat['policy']['esr']:.1f} % |" in table
