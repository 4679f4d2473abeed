"""The controller's Warp kernels against the torch reference formulas (observations.py,
rewards.py, terminations.py) and the sim's state kernel against the Sim's torch sensing
(MuJoCo C: float64 arrays; MuJoCo Warp on the Warp CPU device: float32)."""

from __future__ import annotations

import math

import pytest
import torch

from deepgait_warp.controller.config import ControllerEnvConfig
from deepgait_warp.controller.observations import RobotState, build_observation
from deepgait_warp.controller.phase_plan import PhasePlan
from deepgait_warp.controller.rewards import STEP_TERMS, reward_terms, total_reward
from deepgait_warp.controller.step_kernels import StepKernels
from deepgait_warp.controller.terminations import terminations
from deepgait_warp.frames import quat_to_matrix

N = 96


def _random_state(gen: torch.Generator) -> RobotState:
    def r(*shape, s=1.0):
        return s * torch.randn(*shape, generator=gen)

    quat = r(N, 4)
    quat[: N // 3, 0] += 6.0          # a third nearly upright, the rest anywhere (many tilted)
    rot = quat_to_matrix(quat).float()
    contacts = torch.rand(N, 4, generator=gen) < 0.6
    contacts[:5] = False              # no foot grounded: the height falls back to the lowest foot
    return RobotState(
        base_pos_w=r(N, 3), base_rot_w=rot, lin_vel_b=r(N, 3), ang_vel_b=r(N, 3, s=2.0),
        joint_pos=r(N, 12), joint_vel=r(N, 12, s=5.0), feet_w=r(N, 4, 3, s=0.3), contacts=contacts,
        joint_torque=r(N, 12, s=30.0), base_collision=torch.rand(N, generator=gen) < 0.2)


def _inputs(gen):
    state = _random_state(gen)
    targets = state.feet_w + 0.04 * torch.randn(N, 4, 3, generator=gen)   # many inside the 5 cm cylinder
    target_contacts = torch.rand(N, 4, generator=gen) < 0.7
    prev_feet = state.feet_w + 0.01 * torch.randn(N, 4, 3, generator=gen)
    counts = torch.randint(0, 4, (N, 4), generator=gen, dtype=torch.int32)
    counts[~state.contacts] = 0
    return state, targets, target_contacts, prev_feet, counts


def test_step_kernel_matches_the_torch_reference():
    gen = torch.Generator().manual_seed(0)
    cfg = ControllerEnvConfig(num_envs=N)
    state, _, _, prev_feet, counts = _inputs(gen)
    # A random plan of 6 phases around the feet; clocks before, inside and past its end.
    p = 6
    footholds = state.feet_w.unsqueeze(1) + 0.04 * torch.randn(N, p, 4, 3, generator=gen)
    plan = PhasePlan.build(footholds, torch.rand(N, p, 4, generator=gen) < 0.7,
                           0.1 + 0.3 * torch.rand(N, p, generator=gen), t0=0.2 * torch.rand(N, generator=gen))
    time_s = 2.0 * torch.rand(N, generator=gen)
    _, targets, target_contacts, eta = plan.query(time_s)
    ep_len = torch.randint(cfg.max_episode_length - 3, cfg.max_episode_length + 2, (N,), generator=gen)
    kern = StepKernels(cfg, N, torch.device("cpu"), torch.zeros(12))
    sums = torch.ones(N, len(STEP_TERMS))
    track = torch.ones(N, 3)
    totals = torch.full((12,), 2.0, dtype=torch.float64)
    new_counts = counts.clone()
    terms, reward, flags, metrics, means, query = kern.step(state, plan, prev_feet, ep_len, time_s,
                                                            new_counts, sums, track, totals,
                                                            torch.ones(N, dtype=torch.int32))
    torch.testing.assert_close(query[0], targets)
    assert torch.equal(query[1], target_contacts)
    torch.testing.assert_close(query[2], eta)
    assert 0 < int((eta == 1.0).sum()) < N and int(((eta > 0) & (eta < 1)).sum()) > N // 2

    ref_counts = torch.where(state.contacts, counts + 1, torch.zeros_like(counts))
    assert torch.equal(new_counts, ref_counts)
    foot_vel = (state.feet_w - prev_feet) / cfg.policy_dt_s
    ref = reward_terms(state, targets, target_contacts, foot_vel, ref_counts.long(), cfg.reward)
    for i, k in enumerate(STEP_TERMS):
        torch.testing.assert_close(terms[:, i], ref[k], rtol=1e-4, atol=1e-4, msg=k)
        assert ref[k].abs().sum() > 0, k   # every term is exercised
    torch.testing.assert_close(reward, total_reward(ref, cfg.reward), rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(sums, 1.0 + terms)
    fl = terminations(state, ep_len, cfg.max_episode_length, cfg.termination)
    for i, k in enumerate(("attitude", "contact", "time_out", "terminated")):
        assert torch.equal(flags[:, i].bool(), fl[k]), k
        assert 0 < int(fl[k].sum()) < N, k
    # Metrics (env.METRICS order) against their definitions.
    err = targets - state.feet_w
    xy = err[..., :2].norm(dim=-1)
    hit = (xy <= 0.05) & (err[..., 2].abs() <= 0.05)
    touchdown = (ref_counts == 1) & (time_s >= cfg.reset.metrics_skip_s).unsqueeze(1)
    torch.testing.assert_close(metrics[:, 0], touchdown.sum(1).float())
    torch.testing.assert_close(metrics[:, 1], (touchdown & hit).sum(1).float())
    torch.testing.assert_close(metrics[:, 2], (xy * touchdown).sum(1))
    torch.testing.assert_close(metrics[:, 3], (state.contacts == target_contacts).float().mean(1))
    stance = target_contacts & state.contacts
    torch.testing.assert_close(metrics[:, 10], (xy * stance).sum(1))
    torch.testing.assert_close(metrics[:, 11], stance.sum(1).float())
    # Accumulators: episode (touchdowns, on target, agreement), totals over robots, step means.
    torch.testing.assert_close(track, 1.0 + metrics[:, [0, 1, 3]])
    torch.testing.assert_close(totals, 2.0 + metrics.double().sum(0), rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(means[:7], terms.mean(0), rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(means[7], metrics[:, 3].mean())
    torch.testing.assert_close(means[8], fl["terminated"].float().mean())


def test_observation_kernel_matches_the_torch_reference():
    gen = torch.Generator().manual_seed(1)
    cfg = ControllerEnvConfig(num_envs=N)
    state, targets, target_contacts, _, _ = _inputs(gen)
    state.base_pos_w[:3, 2] = 50.0    # beyond the clip
    eta = torch.rand(N, generator=gen)
    prev_targets = torch.randn(N, 12, generator=gen)
    q0 = torch.randn(12, generator=gen)
    kern = StepKernels(cfg, N, torch.device("cpu"), q0)
    obs = kern.observation(state, targets, target_contacts, eta, prev_targets)
    ref = build_observation(state, targets, target_contacts, eta, prev_targets, q0, cfg.obs_scale)
    torch.testing.assert_close(obs, ref, rtol=1e-5, atol=1e-5)
    assert float(ref.abs().max()) == pytest.approx(cfg.obs_scale.clip)   # clipping exercised


@pytest.mark.parametrize("backend", ["mujoco_c", "mujoco_warp", "newton"])
def test_state_kernel_matches_the_sim_properties(backend):
    from deepgait_warp.robot.model import NON_FOOT_GEOMS
    from deepgait_warp.sim import Sim
    from deepgait_warp.sim.state_kernel import RobotStateReader, state_columns

    n = 8
    sim = Sim("random_stairs", num_envs=n, seed=3, backend=backend, device="cpu",
              shank_length_m=torch.linspace(0.30, 0.37, n).double())
    # One robot upside down on the ground, so that a base collision is in the sample.
    flip = torch.tensor([[0.0, 1.0, 0.0, 0.0]], dtype=sim.dtype)
    pos = sim.spawn_pos_w[:1].clone()
    pos[0, 2] -= 0.2
    sim.reset([0], base_position=pos, base_quat=flip)
    gen = torch.Generator().manual_seed(0)
    noise = torch.full((n, 1), 0.3, dtype=sim.dtype)
    noise[0] = 0.0                    # the flipped robot lies still on its back
    for _ in range(40):
        sim.step_control(sim.default_joint_pos + noise * torch.randn(n, 12, generator=gen).to(sim.dtype))
    keep = [i for i, g in enumerate(NON_FOOT_GEOMS) if not g.endswith("_tube")]
    raw, cols = RobotStateReader(sim, keep).read(), state_columns()
    ref = {"base_pos_w": sim.base_pos_w, "base_rot_w": sim.base_rotmat_w.reshape(n, 9),
           "lin_vel_b": sim.base_lin_vel_b, "ang_vel_b": sim.base_ang_vel_b, "joint_pos": sim.joint_pos,
           "joint_vel": sim.joint_vel, "feet_w": sim.foot_pos_w.reshape(n, 12),
           "contacts": sim.foot_contact.double(), "joint_torque": sim.joint_torque,
           "base_collision": sim.body_contact[:, keep].any(1, keepdim=True).double()}
    for name, value in ref.items():
        got = raw[:, cols[name]].double()
        tol = 1e-4 * max(1.0, float(value.abs().max()))
        assert float((got - value).abs().max()) <= tol, name
    assert ref["base_collision"][0, 0] == 1.0 and 0 < ref["contacts"].sum() < 4 * n
    assert math.isfinite(float(raw.sum()))
