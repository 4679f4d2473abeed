"""The model-based controller (controller/model_based.py) and the same-plans evaluation protocol."""

import pytest
import torch

from deepgait_warp.controller.config import ControllerEnvConfig, plan_presets
from deepgait_warp.controller.env import ControllerEnv
from deepgait_warp.controller.evaluate import evaluate
from deepgait_warp.controller.model_based import ModelBasedController, support_points, swing_bump
from deepgait_warp.controller.phase_plan import PhasePlan

FEET = torch.tensor([[0.45, 0.25, 0.03], [0.45, -0.25, 0.03], [-0.45, 0.25, 0.03], [-0.45, -0.25, 0.03]])


def test_swing_bump_lifts_quickly_and_lands_softly():
    s = torch.tensor([0.0, 1 / 3, 1.0, 0.05, 0.95])
    b = swing_bump(s)
    assert b[0] == 0 and abs(float(b[1]) - 1.0) < 1e-6 and b[2] == 0
    assert b[3] > 4 * b[4]  # 5 % into the swing the foot is far higher than 5 % before landing


def test_support_point_moves_into_the_triangle_that_stays_on_the_ground():
    contacts = torch.ones(1, 3, 4, dtype=torch.bool)
    contacts[0, 1, 2] = False  # LH swings in phase 1
    plan = PhasePlan.build(FEET.expand(1, 3, 4, 3).clone(), contacts, torch.ones(1, 3))
    xy, yaw, z = support_points(plan, shift=1.0)
    centroid = FEET[[0, 1, 3], :2].mean(0)  # LF, RF, RH: kept through phases 0 -> 1 and during 1
    assert torch.allclose(xy[0, 0], centroid) and torch.allclose(xy[0, 1], centroid)
    assert torch.allclose(xy[0, 2], torch.zeros(2), atol=1e-6)  # last phase: all four kept, the centre
    assert torch.allclose(yaw, torch.zeros(1, 3)) and torch.allclose(z, torch.full((1, 3), 0.03))
    half, _, _ = support_points(plan, shift=0.5)
    assert torch.allclose(half[0, 0], 0.5 * centroid)


def test_every_controller_meets_the_same_plans_and_starts():
    cfg = ControllerEnvConfig(num_envs=3, episode_length_s=0.5)
    env = ControllerEnv(cfg, seed=5)
    env.restart(42)
    first = (env.plan.footholds.clone(), env.state.base_pos_w.clone())
    for _ in range(5):
        env.step(0.5 * torch.randn(3, 12))
    env.restart(42)
    assert torch.equal(env.plan.footholds, first[0]) and torch.allclose(env.state.base_pos_w, first[1])
    zero = evaluate(None, cfg, 5, seed=9, env=env)
    model_based = evaluate(ModelBasedController(), cfg, 5, seed=9, env=env)
    assert zero["episodes"] == model_based["episodes"] == 5 and zero["rounds"] == 2
    assert zero["planned_touchdowns"] == model_based["planned_touchdowns"]


@pytest.mark.parametrize("friction_cone", ["pyramidal", "elliptic"])
def test_model_based_controller_places_slow_crawl_footholds_at_the_real_torque_limit(friction_cone):
    """Under MuJoCo's soft pyramidal friction it lands nearly every foothold without a fall; with
    the default hard elliptic friction its stance legs fight the base without feet sliding to give,
    robots bounce and some fall (docs/controller.md, "Friction cones"), but where it lands, it lands
    on the foothold."""
    import dataclasses

    cfg = ControllerEnvConfig(num_envs=12, plan=plan_presets()["slow_crawl"])
    cfg = dataclasses.replace(cfg, sim=cfg.sim.with_friction_cone(friction_cone))
    assert cfg.joint_torque_limit_nm == 40.0
    out = evaluate(ModelBasedController(), cfg, 12, seed=21)
    assert out["planned_touchdowns"] >= 80
    if friction_cone == "pyramidal":
        assert out["footholds_within_5cm"] >= 0.9 and out["falls"] == 0
    else:
        assert out["footholds_within_5cm"] >= 0.6
    assert out["touchdown_error_median_m"] <= 0.02 and out["swing_clearance_m"] >= 0.03
    assert out["joint_torque_peak_nm"] <= 40.0 + 1e-3
    zero = evaluate(None, cfg, 12, seed=21)
    assert zero["planned_touchdowns"] == out["planned_touchdowns"] and zero["footholds_within_5cm"] == 0.0


def test_residual_policy_moves_the_model_based_targets_in_training_and_in_evaluation():
    from types import SimpleNamespace

    from test_controller_env import FakePhysics

    from deepgait_warp.controller.model_based import ResidualPolicy, as_env_controller

    cfg = ControllerEnvConfig(num_envs=3, episode_length_s=1.0, action_base="model_based", action_scale=0.1)
    be = FakePhysics(3)
    env = ControllerEnv(cfg, physics=be, seed=0)
    expected = ModelBasedController().for_env(env).joint_targets()
    env.step(torch.zeros(3, 12))
    torch.testing.assert_close(be.targets, expected)            # zero residual: the model-based targets
    expected = ModelBasedController().for_env(env).joint_targets()
    env.step(torch.ones(3, 12))
    torch.testing.assert_close(be.targets, expected + 0.1)     # a residual of 1: 0.1 rad on every joint

    # In an environment whose actions move the default stance, the wrapper gives the same targets.
    pure_cfg = ControllerEnvConfig(num_envs=3, episode_length_s=1.0)
    pure_be = FakePhysics(3)
    pure = ControllerEnv(pure_cfg, physics=pure_be, seed=0)
    meta = {"env_config": {"controller": {"action_base": "model_based", "action_scale": 0.1, "clip_actions": 4.0}}}
    zero_policy = type("Zero", (), {"meta": meta, "source": "p.pt", "__call__": lambda self, obs: torch.zeros(3, 12)})()
    wrapped = as_env_controller(zero_policy)
    assert isinstance(wrapped, ResidualPolicy) and as_env_controller(SimpleNamespace(meta={})).__class__ is SimpleNamespace
    bound = wrapped.for_env(pure)
    expected = ModelBasedController().for_env(pure).joint_targets()
    pure.step(bound(pure.get_observations()))
    torch.testing.assert_close(pure_be.targets, expected, atol=1e-5, rtol=1e-5)


def test_box_swing_clears_a_step_edge_before_it_lowers():
    from deepgait_warp.controller.model_based import ModelBasedConfig, swing_curve

    liftoff = torch.zeros(1, 4, 3)
    landing = torch.tensor([0.2, 0.0, -0.12]).expand(1, 4, 3)          # a 0.12 m step down, 0.2 m ahead
    s = torch.linspace(0.0, 1.0, 101).view(-1, 1).expand(-1, 4)
    box = ModelBasedConfig(swing_profile="box", swing_horizontal_share=0.7, clearance_m=0.08, press_m=0.0)
    path = swing_curve(liftoff.expand(101, 4, 3), landing.expand(101, 4, 3), s, box)[:, 0]
    past_edge = path[:, 0] > 0.1                                         # beyond an edge halfway along the step
    assert torch.allclose(path[70, :2], landing[0, 0, :2]) and abs(float(path[-1, 2]) + 0.12) < 1e-6
    assert bool((path[:70, 2] >= -1e-6).all())                          # never below the upper tread while moving
    assert float(path[past_edge, 2][:5].min()) >= 0.06                  # crosses the edge near its apex
    bump = swing_curve(liftoff.expand(101, 4, 3), landing.expand(101, 4, 3), s, ModelBasedConfig(press_m=0.0))[:, 0]
    assert float(bump[90, 2]) < float(path[70, 2]) and float(bump[90, 0]) < 0.2   # the bump lowers while it moves


def test_a_swing_foot_that_lands_early_is_held_where_it_touched():
    from test_controller_env import FEET_B, FakePhysics

    from deepgait_warp.controller.model_based import ModelBasedConfig

    def lf_targets(share: float) -> list[torch.Tensor]:
        be = FakePhysics(1)
        env = ControllerEnv(ControllerEnvConfig(num_envs=1, episode_length_s=5.0), physics=be, seed=0)
        stance = (be.base_pos[:, None] + FEET_B).clone()
        footholds = stance.unsqueeze(1).repeat(1, 3, 1, 1)
        footholds[0, 1:, 0, 0] += 0.2                                    # LF steps 0.2 m forward in phase 1
        contacts = torch.ones(1, 3, 4, dtype=torch.bool)
        contacts[0, 1, 0] = False
        env.plan = PhasePlan.build(footholds, contacts, torch.tensor([[0.2, 1.0, 1.0]]))
        env.restart_plan_clock(torch.arange(1))
        ctl = ModelBasedController(ModelBasedConfig(early_touchdown_from_swing_share=share)).for_env(env)
        out = []
        for k in range(150):
            be.contacts[0, 0] = not (20 <= k < 90)                       # LF leaves the ground, touches at 0.9 s
            env.step(ctl(None))
            out.append(be.targets[0, :3].clone())
        return out

    held, driven = lf_targets(0.5), lf_targets(1.0)
    assert torch.equal(held[91], held[110]) and not torch.allclose(driven[91], driven[110])   # held until 1.2 s
    assert torch.allclose(held[80], driven[80])                        # identical until the early touchdown
    assert not torch.equal(held[135], held[110])                       # stance from 1.2 s: the hold has ended


class TwinController:
    """The torch reference and the Warp kernel of one controller kind, bound to the same env: the
    env walks on the reference's targets, each step both compute theirs from the same state."""

    def __init__(self, make):
        import dataclasses

        self.ref, self.kernel = make(), make()
        self.ref.cfg = dataclasses.replace(self.ref.cfg, implementation="torch")
        self.kernel.cfg = dataclasses.replace(self.kernel.cfg, implementation="warp")
        self.worst_rad = 0.0
        self.steps = 0

    def for_env(self, env):
        bound = TwinController.__new__(TwinController)
        bound.ref, bound.kernel = self.ref.for_env(env), self.kernel.for_env(env)
        bound.env, bound.worst_rad, bound.steps = env, 0.0, 0
        if hasattr(bound.ref, "set_phase_base"):
            def set_phase_base(*args):
                bound.ref.set_phase_base(*args)
                bound.kernel.set_phase_base(*args)
            bound.set_phase_base = set_phase_base
        return bound

    def __call__(self, obs=None):
        q_ref, q_kernel = self.ref.joint_targets(), self.kernel.joint_targets()
        self.worst_rad = max(self.worst_rad, float((q_ref - q_kernel).abs().max()))
        self.steps += 1
        return (q_ref - self.env.default_joint_pos) / self.env.cfg.action_scale


@pytest.mark.parametrize("options", [
    {},
    {"early_touchdown_from_swing_share": 0.5, "swing_profile": "box", "swing_horizontal_share": 0.7,
     "stance_blend_s": 0.0, "base_height_offset_m": 0.03, "attitude_correction": 0.2, "press_from_swing_share": 0.5},
])
def test_the_kernel_computes_the_torch_reference_on_walking_robots(options):
    """The Warp kernel (model_based_kernel.py) and the torch reference give the same joint targets,
    step after step, while robots crawl over Random-Stairs (swings, touchdowns, early landings)."""
    import dataclasses

    from deepgait_warp.controller.model_based import ModelBasedConfig

    cfg = ControllerEnvConfig(num_envs=6, terrain="random_stairs", episode_length_s=3.0, plan=plan_presets()["slow_crawl"])
    cfg = dataclasses.replace(cfg, reset=dataclasses.replace(cfg.reset, shank_length_m=0.36))
    env = ControllerEnv(cfg, seed=4)
    twin = TwinController(lambda: ModelBasedController(ModelBasedConfig(**options))).for_env(env)
    obs = env.get_observations()
    lifted = torch.zeros(6, 4, dtype=torch.bool)
    for _ in range(150):
        obs, _, _, _ = env.step(twin(obs))
        lifted |= ~twin.ref.closed_before
    assert bool(lifted.any(1).all())                                    # every robot swung a foot
    assert twin.worst_rad < 1e-4
    assert torch.equal(twin.ref.anchored, twin.kernel.anchored) and torch.equal(twin.ref.landed_early, twin.kernel.landed_early)
    torch.testing.assert_close(twin.ref.anchor, twin.kernel.anchor)
