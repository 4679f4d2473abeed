"""Phase plans: the crawl/trot generator, look-ahead targets, queries, the SupportPhase adapter."""

import math
from types import SimpleNamespace

import pytest
import torch

from deepgait_warp.controller.config import PlanConfig
from deepgait_warp.controller.phase_plan import (CRAWL_ORDER, PhasePlan, generate_cyclic_plans,
                                                 lookahead_targets, plan_from_support_phases)
from deepgait_warp.errors import UserInputError

HIP_XY = torch.tensor([[0.3405, 0.157], [0.3405, -0.157], [-0.3405, 0.157], [-0.3405, -0.157]])
LEG_REACH_M = 0.25 + 0.3365  # thigh + shank


def stance_feet(n: int, yaw: torch.Tensor | None = None) -> torch.Tensor:
    feet = torch.tensor([[0.45, 0.246, 0.031], [0.45, -0.246, 0.031], [-0.45, 0.246, 0.031], [-0.45, -0.246, 0.031]])
    feet = feet.expand(n, 4, 3).clone()
    if yaw is not None:
        c, s = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
        x, y = feet[..., 0].clone(), feet[..., 1].clone()
        feet[..., 0], feet[..., 1] = c * x - s * y, s * x + c * y
    return feet


def crawl_plans(n: int = 64, seed: int = 0, **kw):
    cfg = PlanConfig(**kw)
    gen = torch.Generator().manual_seed(seed)
    yaw = (torch.rand(n, generator=gen) * 2 - 1) * math.pi
    plan = generate_cyclic_plans(cfg, stance_feet(n, yaw), torch.zeros(n, 2), yaw, 8.0, gen, foot_height_m=0.031)
    return cfg, plan, yaw


def test_crawl_swings_one_foot_at_a_time_in_the_lateral_sequence():
    _, plan, _ = crawl_plans()
    open_count = (~plan.contacts).sum(-1)
    assert open_count[:, 0::2].eq(0).all()           # all-feet stance phases between swings
    assert open_count[:, 1::2].eq(1).all()           # exactly one foot swings
    swinging = (~plan.contacts[0, 1::2]).float().argmax(-1)
    assert swinging[:4].tolist() == list(CRAWL_ORDER)  # LH, LF, RH, RF


def test_trot_swings_diagonal_pairs():
    _, plan, _ = crawl_plans(gait="trot")
    swing = ~plan.contacts[:, 1::2]
    assert swing.sum(-1).eq(2).all()
    assert (swing[..., 0] == swing[..., 3]).all() and (swing[..., 1] == swing[..., 2]).all()


def test_plans_cover_the_episode_and_durations_lie_in_their_ranges():
    cfg, plan, _ = crawl_plans()
    assert (plan.total_duration() >= 8.0 + cfg.margin_s - 1e-4).all()
    d = plan.durations
    assert d[:, 1::2].min() >= cfg.swing_duration_min_s and d[:, 1::2].max() <= cfg.swing_duration_max_s
    assert d[:, 0::2].min() >= cfg.stance_duration_min_s and d[:, 0::2].max() <= cfg.stance_duration_max_s


def test_step_lengths_are_bounded_and_targets_lie_on_flat_ground():
    cfg, plan, _ = crawl_plans(n=128)
    steps = (plan.footholds[:, 1:] - plan.footholds[:, :-1])[..., :2].norm(dim=-1)  # per phase per foot
    moved = steps > 1e-9
    # At most one foot moves per swing phase, and none in stance phases.
    assert moved[:, 0::2].sum(-1).le(1).all() and moved[:, 1::2].sum(-1).eq(0).all()
    bound = cfg.step_length_max_m + 2 * math.sqrt(2) * cfg.foothold_bias_m + 0.25 * cfg.turn_max_rad + 0.02
    assert steps.max() <= bound
    assert torch.allclose(plan.footholds[..., 2], torch.full_like(plan.footholds[..., 2], 0.031))


def test_feet_stay_within_reach_of_the_nominal_base():
    """Each foothold is within leg reach of its hip for a base standing at 0.45 m over the
    middle of the support (the mean of the four footholds, heading from the feet)."""
    _, plan, _ = crawl_plans(n=128)
    f = plan.footholds
    centre = f.mean(dim=2)                                          # (N, P, 3)
    front, hind = f[:, :, :2].mean(2), f[:, :, 2:].mean(2)
    head = torch.atan2((front - hind)[..., 1], (front - hind)[..., 0])
    c, s = torch.cos(head)[..., None], torch.sin(head)[..., None]
    hip = torch.stack([c * HIP_XY[:, 0] - s * HIP_XY[:, 1], s * HIP_XY[:, 0] + c * HIP_XY[:, 1]], -1)
    hip = hip + centre[..., None, :2]
    dxy = (f[..., :2] - hip).norm(dim=-1)
    dist = torch.sqrt(dxy**2 + 0.45**2)
    assert dist.max() < LEG_REACH_M
    assert dxy.max() < 0.35


def test_heading_follows_the_random_direction():
    _, plan, yaw = crawl_plans(n=256, heading_range_rad=0.0, turn_max_rad=0.0, foothold_bias_m=0.0,
                               step_length_min_m=0.1, step_length_max_m=0.1)
    disp = plan.footholds[:, -1, :, :2].mean(1) - plan.footholds[:, 0, :, :2].mean(1)
    ang = torch.atan2(disp[:, 1], disp[:, 0])
    assert torch.allclose(torch.cos(ang - yaw), torch.ones(256), atol=1e-3)


def test_terrain_heights_set_target_z():
    cfg = PlanConfig()
    n = 8
    plan = generate_cyclic_plans(cfg, stance_feet(n), torch.zeros(n, 2), torch.zeros(n), 4.0,
                                 torch.Generator().manual_seed(1), height_fn=lambda xy: 0.1 * xy[:, 0],
                                 foot_height_m=0.031)
    swung = plan.footholds[:, -1]
    assert torch.allclose(swung[..., 2], 0.1 * swung[..., 0] + 0.031, atol=1e-6)


def test_lookahead_gives_swing_feet_their_next_touchdown():
    n, p = 1, 4
    feet = torch.zeros(n, p, 4, 3)
    for i in range(p):
        feet[:, i, :, 0] = float(i)          # phase i reports x = i for every foot
    contacts = torch.ones(n, p, 4, dtype=torch.bool)
    contacts[0, 1, 2] = False                # LH swings in phases 1 and 2
    contacts[0, 2, 2] = False
    tg = lookahead_targets(feet, contacts)
    assert tg[0, 1, 2, 0] == 3.0 and tg[0, 2, 2, 0] == 3.0   # looks ahead to phase 3
    assert tg[0, 1, 0, 0] == 1.0                              # a stance foot keeps its own


def test_query_phase_index_eta_and_targets():
    durations = torch.tensor([[0.2, 0.5, 0.3]])
    feet = torch.arange(36, dtype=torch.float32).reshape(1, 3, 4, 3)
    contacts = torch.ones(1, 3, 4, dtype=torch.bool)
    contacts[0, 1, 0] = False
    plan = PhasePlan.build(feet, contacts, durations)
    idx, tg, tc, eta = plan.query(torch.tensor([0.45]))
    assert idx.item() == 1 and eta.item() == pytest.approx(0.5)
    assert tc[0].tolist() == [False, True, True, True]
    assert torch.equal(tg[0, 0], feet[0, 2, 0]) and torch.equal(tg[0, 1], feet[0, 1, 1])
    idx, _, _, eta = plan.query(torch.tensor([9.0]))        # past the end: hold the last phase
    assert idx.item() == 2 and eta.item() == 1.0


def test_assign_replaces_only_the_given_envs_and_pads():
    _, plan, _ = crawl_plans(n=4)
    before = plan.footholds.clone()
    short = PhasePlan.build(torch.ones(1, 2, 4, 3), torch.ones(1, 2, 4, dtype=torch.bool), torch.ones(1, 2))
    plan.assign(torch.tensor([2]), short)
    assert torch.equal(plan.footholds[[0, 1, 3]], before[[0, 1, 3]])
    assert (plan.footholds[2] == 1).all() and plan.durations[2, 2:].min() >= 1e5


def test_plan_from_support_phases():
    n = 3
    feet0 = stance_feet(n)
    feet1 = feet0.clone()
    feet1[:, 2, 0] += 0.1
    mk = lambda feet, c, te, ts: SimpleNamespace(feet=feet, contacts=c, t_elapsed=te, t_switch=ts)  # noqa: E731
    closed = torch.ones(n, 4, dtype=torch.bool)
    swing = closed.clone()
    swing[:, 2] = False
    phases = [mk(feet0, closed, torch.full((n,), 0.1), torch.full((n,), 0.1)),
              mk(feet0, swing, torch.full((n,), 0.2), torch.full((n,), 0.2)),
              mk(feet1, closed, torch.full((n,), 0.1), torch.full((n,), 0.3))]
    plan = plan_from_support_phases(phases)
    assert plan.durations[0].tolist() == pytest.approx([0.2, 0.4, 0.4])
    assert plan.t0.tolist() == pytest.approx([0.1] * n)
    idx, tg, tc, eta = plan.query(torch.full((n,), 0.15))    # plan time 0.25: in the swing phase
    assert idx.tolist() == [1] * n and not tc[:, 2].any()
    assert torch.allclose(tg[:, 2], feet1[:, 2])              # swing foot targets its touchdown
    single = plan_from_support_phases([SimpleNamespace(feet=feet0[0], contacts=closed[0], t_elapsed=0.0,
                                                       t_switch=0.5)])
    assert single.footholds.shape == (1, 1, 4, 3)


def test_bad_plan_config_is_a_user_error():
    from deepgait_warp.config import from_dict

    with pytest.raises(UserInputError, match="step_length_min_m"):
        from_dict(PlanConfig, {"step_length_min_m": 0.3, "step_length_max_m": 0.1}, where="plan")
    with pytest.raises(UserInputError, match="gait"):
        from_dict(PlanConfig, {"gait": "gallop"}, where="plan")


def test_plan_from_real_support_phases_with_foot_height():
    from deepgait_warp.phases import SupportPhase

    feet = stance_feet(2)
    feet[..., 2] = 0.0
    phases = [SupportPhase.from_rpy(torch.zeros(2, 3), torch.tensor([[0.0, 0.0, 0.45]] * 2), torch.zeros(2, 3), feet,
                                    torch.ones(2, 4, dtype=torch.bool), torch.zeros(2), torch.full((2,), 0.5),
                                    dtype=torch.float32)]
    plan = plan_from_support_phases(phases, foot_height_m=0.031)
    assert torch.allclose(plan.targets[:, 0, :, 2], torch.full((2, 4), 0.031))
    assert plan.durations[:, 0].tolist() == pytest.approx([0.5, 0.5])


def test_default_nominal_stance_is_the_robots_default_stance():
    # A plan whose nominal footholds differ from where the default joint angles put the feet
    # asks every first step to move the foot back or sideways (measured on the shipped policy, 64
    # episodes x 2 seeds: an 11 cm shorter, 2.6 cm narrower nominal stance gave a touchdown error of
    # 0.16 m against 0.13 m, and 20-23 % of footholds reached against 23-25 %).
    from deepgait_warp.robot.kinematics import default_stance, forward_kinematics

    feet_b = forward_kinematics(default_stance(1))[0]
    cfg = PlanConfig()
    for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        assert abs(float(feet_b[k, 0]) - sx * cfg.nominal_foot_x_m) < 0.01
        assert abs(float(feet_b[k, 1]) - sy * cfg.nominal_foot_y_m) < 0.01
