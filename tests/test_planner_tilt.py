"""The planner's base follows the ground's slope: ``support.ground_tilt`` and the decoding that uses it."""

import math

import torch

from deepgait_warp.planner.support import ground_tilt
from deepgait_warp.robot.reach import start_stance_feet_xy

RISER_M, TREAD_M = 0.12, 0.30


def stairs(xy: torch.Tensor) -> torch.Tensor:
    """Stairs up along +x from x = 0 (Temple-Ascent's risers and treads)."""
    return RISER_M * torch.floor(xy[:, 0] / TREAD_M).clamp_min(0.0)


def stance_feet(centre_xy, yaw: float, height_at, stance: str = "default") -> torch.Tensor:
    local = start_stance_feet_xy(stance).float()
    c, s = math.cos(yaw), math.sin(yaw)
    rot = torch.tensor([[c, -s], [s, c]])
    xy = torch.tensor(centre_xy) + local @ rot.T
    return torch.cat([xy, height_at(xy)[:, None]], -1)[None]  # (1,4,3)


def test_flat_ground_gives_a_level_base():
    flat = lambda xy: torch.zeros(xy.shape[0])  # noqa: E731
    feet = stance_feet((0.3, -0.2), 0.7, flat)
    roll, pitch = ground_tilt(feet, torch.tensor([0.7]), flat)
    assert abs(float(roll)) < 1e-6 and abs(float(pitch)) < 1e-6


def test_on_stairs_the_base_pitches_with_the_flight_without_a_spurious_roll():
    slope = RISER_M / TREAD_M
    for centre_x in (0.35, 0.5, 0.62, 0.8):  # feet on different treads, staggered left and right
        feet = stance_feet((centre_x, 0.0), 0.0, stairs)
        assert feet[0, :, 2].amax() - feet[0, :, 2].amin() >= 2 * RISER_M - 1e-6
        roll, pitch = ground_tilt(feet, torch.tensor([0.0]), stairs)
        assert abs(float(pitch) + math.atan(slope)) < 0.08, (centre_x, float(pitch))  # nose up
        assert abs(float(roll)) < 1e-6
    # walking down the same flight: nose down
    feet = stance_feet((0.6, 0.0), math.pi, stairs)
    _, pitch = ground_tilt(feet, torch.tensor([math.pi]), stairs)
    assert float(pitch) > 0.25
    # diagonally (0.5 rad off the fall line): the slope splits into pitch and roll
    feet = stance_feet((0.6, 0.0), 0.5, stairs)
    roll, pitch = ground_tilt(feet, torch.tensor([0.5]), stairs)
    assert float(pitch) < -0.2 and float(roll) < -0.1  # the left side (towards -x) is lower


def test_a_pit_beside_the_feet_does_not_tilt_the_base():
    """Stepping stones and gaps: the ground between the footholds is a 0.7 m deep pit; clamped
    to the feet's height range it reads as flat."""
    stones = lambda xy: torch.where(xy[:, 1] > 0.2, torch.full((xy.shape[0],), -0.7), torch.zeros(xy.shape[0]))  # noqa: E731
    feet = stance_feet((0.0, 0.0), 0.0, lambda xy: torch.zeros(xy.shape[0]), stance="hfe")
    roll, pitch = ground_tilt(feet, torch.tensor([0.0]), stones)
    assert abs(float(roll)) < 1e-6 and abs(float(pitch)) < 1e-6


def test_zero_actions_on_stairs_propose_a_pitched_reachable_stance():
    """The zero action's attitude is the ground's, so standing still on a flight of stairs is a
    feasible transition with the ground reference and an infeasible one with a level base."""
    from deepgait_warp.feasibility import check_transitions
    from deepgait_warp.planner.actions import decode_actions, encode_example
    from deepgait_warp.planner.config import ActionConfig
    from deepgait_warp.planner.state import PhaseBatch
    from deepgait_warp.transition_status import FEASIBLE

    feet = stance_feet((0.62, 0.0), 0.0, stairs)
    current = PhaseBatch(euler=torch.zeros(1, 3), position=torch.tensor([[0.62, 0.0, 0.7]]), velocity=torch.zeros(1, 3),
                         feet=feet, contacts=torch.ones(1, 4, dtype=torch.bool), t_elapsed=torch.tensor([0.6]),
                         t_switch=torch.tensor([0.6]))
    verdicts = {}
    for reference in ("ground", "level"):
        cfg = ActionConfig(attitude_reference=reference)
        proposal, _ = decode_actions(encode_example(cfg, 0), current, stairs, cfg)
        verdicts[reference] = int(check_transitions(proposal.to_support_phase(), proposal.to_support_phase()).status[0])
        if reference == "ground":
            assert float(proposal.euler[0, 1]) < -0.25
    assert verdicts["ground"] == FEASIBLE and verdicts["level"] != FEASIBLE, verdicts


def test_policies_decode_as_their_metadata_says():
    """A policy's metadata names its decoding; one trained before the fields existed decodes level,
    with the stance-only neutral base and no three-foot margin (how it was trained)."""
    from deepgait_warp.config import to_dict
    from deepgait_warp.planner.config import default_config
    from deepgait_warp.planner.evaluate import env_config_for

    table = to_dict(default_config("temple_ascent"))
    meta = {"kind": "planner", "env_config": table}
    cfg = env_config_for(meta, "temple_ascent", 4, 7)
    assert (cfg.action.attitude_reference, cfg.action.neutral_base_reach) == ("ground", "both_phases")
    assert cfg.action.three_foot_margin_m == 0.06
    old = dict(table, action={k: v for k, v in table["action"].items()
                              if k not in ("attitude_reference", "neutral_base_reach", "three_foot_margin_m")})
    cfg = env_config_for({"kind": "planner", "env_config": old}, "temple_ascent", 4, 7)
    assert (cfg.action.attitude_reference, cfg.action.neutral_base_reach) == ("level", "stance")
    assert cfg.action.three_foot_margin_m == 0.0
