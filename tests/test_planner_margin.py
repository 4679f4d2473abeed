"""The base of a three-foot phase keeps a margin inside its support triangle
(``ActionConfig.three_foot_margin_m``, ``planner.actions.keep_inside_triangle``)."""

import torch

from deepgait_warp.planner.actions import decode_actions, keep_inside_triangle
from deepgait_warp.planner.config import ActionConfig
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.planner.support import support_margin_m
from deepgait_warp.robot.reach import start_stance_feet_xy

# LF, RF, LH, RH of a wide stance on flat ground (z 0); the triangle without LH. With a level
# base the legs' reach boxes overlap in x in [-0.21, 0.21], y in [-0.13, 0.13] m.
FEET_XY = torch.tensor([[0.35, 0.20], [0.35, -0.20], [-0.35, 0.20], [-0.35, -0.20]])
NO_LH = torch.tensor([True, True, False, True])


def feet_of(xy, n):
    return torch.cat([xy, torch.zeros(4, 1)], -1).expand(n, 4, 3)


def moved(points, feet_xy, contacts, margin_m):
    n = points.shape[0]
    level = torch.eye(3).expand(n, 3, 3)
    return keep_inside_triangle(points, feet_of(feet_xy, n), contacts.expand(n, 4), level,
                                torch.ones(n, 4, dtype=torch.bool), margin_m)


def margin_of(xy, contacts, feet_xy=FEET_XY):
    return support_margin_m(xy, feet_xy.expand(xy.shape[0], 4, 2), contacts.expand(xy.shape[0], 4))


def test_a_base_near_the_diagonal_moves_in_to_the_margin_and_a_deep_one_stays():
    points = torch.tensor([[0.0, 0.0], [0.02, 0.01], [0.15, -0.05]])
    before = margin_of(points, NO_LH)
    after_xy = moved(points, FEET_XY, NO_LH, 0.06)
    after = margin_of(after_xy, NO_LH)
    shallow = before < 0.06
    assert shallow.tolist() == [True, True, False]                     # on the LF-RH diagonal, and deep inside
    assert bool((after[shallow] >= 0.06 - 1e-6).all()), after
    assert bool((after[shallow] <= 0.06 + 0.02).all()), after         # moved in to the margin, not beyond
    assert torch.equal(after_xy[~shallow], points[~shallow])
    assert bool((after_xy.abs() <= 0.21).all())                        # still inside the reach box


def test_four_foot_phases_and_an_empty_reach_box_leave_the_base_alone():
    points = torch.tensor([[0.30, 0.18], [0.0, 0.0]])
    four = torch.ones(4, dtype=torch.bool)
    assert torch.equal(moved(points, FEET_XY, four, 0.06), points)
    tiny = FEET_XY * 0.25                                              # feet too close together for any base
    assert torch.equal(moved(points, tiny, NO_LH, 0.06), points)


def test_a_margin_deeper_than_the_box_allows_stops_at_the_deepest_reachable_point():
    point = torch.tensor([[0.0, 0.0]])
    depth = float(margin_of(moved(point, FEET_XY, NO_LH, 0.2), NO_LH))
    # the triangle's inradius is 0.147 m at x = 0.203, just outside the box (x <= 0.21 less the grid's inset)
    assert 0.12 < depth < 0.147


def test_decoded_three_foot_proposals_keep_the_margin():
    """Random actions from a default stance, no turn, base level: with the margin, three-foot proposals'
    bases are never shallower than without it, and far fewer lie under 6 cm (those left are where
    the legs' reach box holds no deeper base); feet, contacts and timings decode the same."""
    gen = torch.Generator().manual_seed(3)
    n = 512
    feet = torch.cat([start_stance_feet_xy("default").float(), torch.zeros(4, 1)], -1).expand(n, 4, 3).clone()
    current = PhaseBatch(euler=torch.zeros(n, 3), position=torch.tensor([[0.0, 0.0, 0.45]]).expand(n, 3).clone(),
                         velocity=torch.zeros(n, 3), feet=feet, contacts=torch.ones(n, 4, dtype=torch.bool),
                         t_elapsed=torch.full((n,), 0.5), t_switch=torch.full((n,), 0.5))
    flat = lambda xy: torch.zeros(xy.shape[0])  # noqa: E731
    actions = 0.5 * torch.randn(n, 24, generator=gen)
    actions[:, 1:5] += 2.0                                                   # mostly three-foot proposals
    actions[:, 15] = 0.0             # no turn and level: a turned or tilted base's reach box moves
    actions[:, 17:19] = 0.0          # off the triangle's deep part
    decoded = {}
    for margin in (0.0, 0.06):
        proposal, _ = decode_actions(actions, current, flat, ActionConfig(three_foot_margin_m=margin))
        decoded[margin] = (proposal, support_margin_m(proposal.position[:, :2], proposal.feet[..., :2], proposal.contacts))
    (without, m0), (with_margin, m1) = decoded[0.0], decoded[0.06]
    three = with_margin.contacts.sum(1) == 3
    assert int(three.sum()) > n // 2
    assert torch.equal(with_margin.feet, without.feet) and torch.equal(with_margin.contacts, without.contacts)
    assert torch.equal(with_margin.t_switch, without.t_switch)
    assert bool((m1[three] >= m0[three] - 1e-6).all())
    shallow0, shallow1 = int((three & (m0 < 0.06 - 1e-6)).sum()), int((three & (m1 < 0.06 - 1e-6)).sum())
    assert shallow0 > 50 and shallow1 <= shallow0 // 4, (shallow0, shallow1)


def test_the_plan_statistics_script_measures_margins_and_refuses_bad_input():
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "plan_statistics.py"
    for argv, message in ((["--terrain", "moon"], "'moon' is not a terrain"),
                          (["--terrain", "flat_world", "--three-foot-margin", "0.5"], "--three-foot-margin: 0.5 is out of range"),
                          (["--terrain", "flat_world", "--section", "moat"], "unknown section 'moat'")):
        run = subprocess.run([sys.executable, str(script), *argv], capture_output=True, text=True)
        lines = [line for line in run.stderr.splitlines() if message in line]
        assert run.returncode == 2 and len(lines) == 1, (argv, run.stderr[-300:])
    run = subprocess.run([sys.executable, str(script), "--terrain", "flat_world", "--envs", "8", "--phases", "6",
                          "--three-foot-margin", "0.06", "--search"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-500:]
    stats, search = (json.loads(line) for line in run.stdout.strip().splitlines()[-2:])
    assert stats["three_foot_margin_setting_m"] == 0.06
    assert stats["three_foot_margin_m"]["p10"] >= 0.06 - 1e-3       # the decoding keeps the margin
    assert 0.2 < stats["stance_width_m"]["median"] < 0.6 and stats["phase_s"]["median"] > 0.3
    # The search crawl's plans: its own gait (one foot per landing, the crawl's mid-range timing).
    from deepgait_warp.planner.search import SEARCH_NAME
    assert search["policy"] == SEARCH_NAME and search["three_foot_margin_setting_m"] == 0.06
    assert search["step_m"]["n"] > 0 and abs(search["phase_s"]["median"] - 1.2) < 0.05


def test_the_shipped_planners_name_their_margin():
    """The Temple-Ascent planner decodes with the 6 cm margin (set in its metadata on 21 Dec 2026,
    docs/results.md), the Random-Stairs planner was fine-tuned with it; Flat-World's has none."""
    from deepgait_warp.learning.shipped import shipped_policy_path
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.planner.policy import load_planner_policy

    margins = {}
    for terrain in ("flat_world", "random_stairs", "temple_ascent"):
        meta = load_planner_policy(shipped_policy_path("planner", terrain)).meta
        margins[terrain] = env_config_for(meta, terrain, 2, 7).action.three_foot_margin_m
    assert margins == {"flat_world": 0.0, "random_stairs": 0.06, "temple_ascent": 0.06}
