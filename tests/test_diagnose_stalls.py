"""scripts/diagnose_stalls.py: per-episode endings, stalled landings and end stance of a planner's
section episodes; the search's step ranges widened for a side run."""

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "diagnose_stalls.py"


def test_bad_input_gets_one_line():
    for argv, message in ((["--terrain", "moon", "--section", "gaps"], "'moon' is not a terrain"),
                          (["--terrain", "temple_ascent", "--section", "gaps", "--search-step-y", "0.2"],
                           "only with --search"),
                          (["--terrain", "temple_ascent", "--section", "moat"], "unknown section 'moat'")):
        run = subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True)
        lines = [line for line in run.stderr.splitlines() if message in line]
        assert run.returncode == 2 and len(lines) == 1, (argv, run.stderr[-300:])


def test_a_crossing_planner_reaches_without_stalling_and_the_record_adds_up():
    run = subprocess.run([sys.executable, str(SCRIPT), "--terrain", "temple_ascent", "--section", "stairs_up",
                          "--episodes", "6", "--seed", "10", "--json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-500:]
    result = json.loads(run.stdout)
    rows = result["episodes_detail"]
    assert len(rows) == 6 and sum(result["endings"].values()) == 6
    assert result["endings"].get("reached", 0) >= 4           # the shipped planner climbs 98 % of them
    for row in rows:
        assert 0 <= row["stalled_of_last"] <= min(row["stalled_landings"], 20) <= row["landings"] <= row["phases"]
        assert 0.1 < row["end_stance_width_m"] < 0.7
    reached = [r for r in rows if r["ending"] == "reached"]
    # a climb moves its feet: most of its landings gain at least 5 cm towards the goal
    assert sum(r["stalled_landings"] for r in reached) < 0.3 * sum(r["landings"] for r in reached)


def test_the_search_step_ranges_can_be_widened():
    from deepgait_warp.planner.config import default_config
    from deepgait_warp.planner.search import SEARCH_STEP_X_RANGE_M, SEARCH_STEP_Y_RANGE_M, search_env_config

    cfg = default_config("temple_ascent", num_envs=2)
    assert search_env_config(cfg).action.foot_step_x_range_m == SEARCH_STEP_X_RANGE_M
    assert search_env_config(cfg).action.foot_step_y_range_m == SEARCH_STEP_Y_RANGE_M
    other = search_env_config(cfg, (-0.1, 0.45), (-0.1, 0.1)).action
    assert other.foot_step_x_range_m == (-0.1, 0.45) and other.foot_step_y_range_m == (-0.1, 0.1)
