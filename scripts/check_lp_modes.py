"""Discrete vs continuous feasibility on planner rollouts with exploration noise.

    python scripts/check_lp_modes.py [--terrain temple_ascent] [--envs 256] [--steps 20] [--noise 0.5]
                                     [--samples 3 5 8] [--seed 30]

Rolls out the shipped planner of ``--terrain`` with Gaussian noise (``--noise``, in the policy's
[-1, 1] action units) added to its deterministic actions, under the default LP, and keeps every
proposed transition (prev phase, proposal). Each transition is then checked in continuous mode
(the sound one: every Bézier control point of each piece) and in discrete mode at each
``--samples`` density (instants per contact phase). Prints one JSON object: per density, the
share of transitions on which it agrees with continuous mode, the share of its accepted
transitions that continuous mode proves infeasible (unsound acceptances), how many it accepted
where continuous mode's solver failed, and checks/s of each mode.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import int_at_least
from deepgait_warp.feasibility import FEASIBLE, INFEASIBLE, SOLVER_FAILED, FeasibilityConfig, check_transitions
from deepgait_warp.phases import SupportPhase
from deepgait_warp.planner.actions import decode_actions
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import env_config_for
from deepgait_warp.learning.shipped import resolve_policy
from deepgait_warp.planner.policy import load_planner_policy


def _cat(phases: list[SupportPhase]) -> SupportPhase:
    fields = ("base_rotation", "base_position", "base_velocity", "feet", "contacts", "t_elapsed", "t_switch")
    return SupportPhase(*(torch.cat([getattr(p, f) for p in phases]) for f in fields))


@torch.no_grad()
def collect(terrain: str, envs: int, steps: int, noise: float, seed: int) -> tuple[SupportPhase, SupportPhase]:
    path = resolve_policy(None, "planner", terrain)
    policy = load_planner_policy(path)
    env = PlannerEnv(env_config_for(policy.meta, terrain, envs, seed))
    gen = torch.Generator().manual_seed(seed)
    prevs, nxts = [], []
    obs = env.get_observations()
    for _ in range(steps):
        actions = policy(obs)
        actions = actions + noise * torch.randn(actions.shape, generator=gen)
        proposal, _ = decode_actions(actions.to(torch.float32), env.phase, env.view.height_at, env.cfg.action)
        prevs.append(env.phase.to_support_phase())
        nxts.append(proposal.to_support_phase())
        obs, _, _, _ = env.step(actions)
    return _cat(prevs), _cat(nxts)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--terrain", default="temple_ascent")
    parser.add_argument("--envs", type=int_at_least(1), default=256)
    parser.add_argument("--steps", type=int_at_least(1), default=20)
    parser.add_argument("--noise", type=float, default=0.5)
    parser.add_argument("--samples", type=int, nargs="+", default=[3, 5, 8])
    parser.add_argument("--seed", type=int, default=30)
    args = parser.parse_args()

    with quiet_stdout(True):  # Warp's start-up lines go to stderr: stdout holds only the JSON
        prev, nxt = collect(args.terrain, args.envs, args.steps, args.noise, args.seed)
    n = len(prev)
    t0 = time.perf_counter()
    sound = check_transitions(prev, nxt, mu=0.7, config=FeasibilityConfig(mode="continuous"))
    out = {"terrain": args.terrain, "transitions": n, "noise": args.noise, "seed": args.seed,
           "continuous": {"feasible_share": float(sound.feasible.double().mean()),
                          "checks_per_s": n / (time.perf_counter() - t0), "counts": sound.counts}}
    for k in args.samples:
        t0 = time.perf_counter()
        res = check_transitions(prev, nxt, mu=0.7, config=FeasibilityConfig(mode="discrete", samples_per_phase=k))
        rate = n / (time.perf_counter() - t0)
        accepted = res.status == FEASIBLE
        out[f"discrete_{k}"] = {
            "feasible_share": float(accepted.double().mean()),
            "agreement_with_continuous": float((res.feasible == sound.feasible).double().mean()),
            # unsound acceptances: continuous mode proves the motion impossible (its solver failures aside)
            "accepted_but_continuous_infeasible": float((accepted & (sound.status == INFEASIBLE)).double().sum()
                                                        / accepted.double().sum().clamp_min(1)),
            "accepted_where_continuous_failed": int((accepted & (sound.status == SOLVER_FAILED)).sum()),
            "checks_per_s": rate,
        }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
