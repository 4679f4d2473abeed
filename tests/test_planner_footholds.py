"""Footholds moved off step edges (planner/footholds.py, ``ActionConfig.foothold_edge_shift_m``) and
the deployment's switch for it."""

import dataclasses

import torch

from deepgait_warp.planner.actions import CONTACT_TABLE, decode_actions, normalised_action, num_contact_logits
from deepgait_warp.planner.config import ActionConfig
from deepgait_warp.planner.footholds import edge_spread, move_off_edges
from deepgait_warp.planner.state import PhaseBatch

RISER_X_M = 0.0        # the ground steps up by 0.1 m at x = 0 onto a 0.4 m tread,
STONE = (0.50, 0.56)   # then drops back; a 6 cm wide stone, 0.1 m high, stands 0.1 m further on


def ground(xy: torch.Tensor) -> torch.Tensor:
    x = xy[:, 0]
    tread = (x > RISER_X_M) & (x < 0.4)
    stone = (x >= STONE[0]) & (x <= STONE[1])
    return torch.where(tread | stone, torch.full_like(x, 0.1), torch.zeros_like(x))


def test_a_foothold_at_a_riser_moves_onto_flat_ground_of_its_own_level():
    xy = torch.tensor([[[-0.02, 0.0], [0.03, 0.0], [-0.3, 0.0], [0.03, 0.3]]])
    moving = torch.tensor([[True, True, True, False]])
    out = move_off_edges(xy, moving, ground, radius_m=0.05, tolerance_m=0.01, max_shift_m=0.06)
    level_before, level_after = ground(xy.view(-1, 2)), ground(out.view(-1, 2))
    assert torch.equal(level_before, level_after)                          # the same tread
    spread = edge_spread(out, level_after.view(1, 4), ground, 0.05)[0]
    assert spread[0] <= 0.01 and spread[1] <= 0.01                          # both clear of the riser now
    assert out[0, 0, 0] < -0.02 and out[0, 1, 0] > 0.03                     # away from it, on their side
    assert float((out - xy).norm(dim=-1).max()) <= 0.06 + 1e-6
    assert torch.equal(out[0, 2], xy[0, 2]) and torch.equal(out[0, 3], xy[0, 3])   # flat, and not landing


def test_a_foothold_with_no_flat_ground_near_it_stays():
    xy = torch.tensor([[[0.53, 0.0], [-0.3, 0.0], [-0.3, 0.2], [-0.3, -0.2]]])   # on the narrow stone
    out = move_off_edges(xy, torch.ones(1, 4, dtype=torch.bool), ground, 0.05, 0.01, 0.06)
    assert torch.equal(out, xy)


def test_the_decoder_moves_landing_feet_only_when_asked():
    cfg = ActionConfig(three_foot_margin_m=0.0)
    feet = torch.tensor([[[0.25, 0.2, 0.1], [0.25, -0.2, 0.1], [-0.30, 0.2, 0.0], [-0.35, -0.2, 0.0]]])
    current = PhaseBatch(euler=torch.zeros(1, 3), position=torch.tensor([[-0.05, 0.0, 0.5]]),
                         velocity=torch.zeros(1, 3), feet=feet, contacts=CONTACT_TABLE[3:4].clone(),
                         t_elapsed=torch.full((1,), 0.5), t_switch=torch.full((1,), 0.5))
    k = num_contact_logits(cfg)
    action = torch.zeros(1, k + 19)
    action[0, 0] = 5.0                                                      # all four feet: LH lands
    action[0, k + 4] = normalised_action(torch.tensor(0.28), cfg.foot_step_x_range_m)   # at x = -0.02
    action[0, k + 5] = normalised_action(torch.tensor(0.0), cfg.foot_step_y_range_m)
    plain, info = decode_actions(action, current, ground, cfg)
    assert info["landing"][0].tolist() == [False, False, True, False]
    assert abs(float(plain.feet[0, 2, 0]) + 0.02) < 1e-5
    shifted, _ = decode_actions(action, current, ground, dataclasses.replace(cfg, foothold_edge_shift_m=0.06))
    assert float(shifted.feet[0, 2, 0]) < -0.02 and float(shifted.feet[0, 2, 2]) == 0.0
    assert torch.equal(shifted.feet[0, [0, 1, 3]], plain.feet[0, [0, 1, 3]])


def test_the_deployment_decodes_with_its_foothold_shift_and_the_planner_only_esr_too(monkeypatch):
    from deepgait_warp.deployment import evaluate as deployment
    from deepgait_warp.deployment.config import DeploymentConfig

    seen = {}

    class Stop(Exception):
        pass

    def planner_only(policy, cfg, env):
        seen["planner_only"] = cfg.action.foothold_edge_shift_m
        raise Stop

    def look(hierarchy):
        seen["hierarchy"] = hierarchy.planner_cfg.action.foothold_edge_shift_m
        return type("NoRecorder", (), {"capture": lambda self: None})()

    monkeypatch.setattr("deepgait_warp.planner.evaluate.evaluate_policy", planner_only)
    monkeypatch.setattr(deployment.Hierarchy, "run", lambda self, **kw: {
        "outcome": torch.zeros(1, dtype=torch.long), "fall_cause": torch.full((1,), -1), "rejections": torch.zeros(1),
        "end_time_s": torch.zeros(1), "phases": torch.zeros(1), "steps": 0})
    try:
        deployment.evaluate_deployment(None, "flat_world", None, 1, 7, recorders=[look],
                                       deploy_cfg=DeploymentConfig(foothold_edge_shift_m=0.04))
    except Stop:
        pass
    assert seen == {"hierarchy": 0.04, "planner_only": 0.04}
