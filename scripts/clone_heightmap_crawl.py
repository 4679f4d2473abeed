#!/usr/bin/env python
"""Warm-start a planner actor by cloning the heightmap crawl (behaviour cloning), for PPO to refine.

    python scripts/clone_heightmap_crawl.py --init CHECKPOINT.pt --out CLONED.pt
        [--sections stairs_up,stairs_down,bridge] [--envs 256] [--steps 120] [--epochs 30] [--seed 0] [--std 0.1]

The heightmap crawl (planner/baselines.py) crosses Temple-Ascent's stairs in the planner's MDP
where PPO from the shipped actor did not learn to. This script rolls the crawl out in the
checkpoint's own env config (its decoding, so the crawl's actions mean to the actor what they
meant to the env) on crossings of the given sections and on the terrain's usual episodes (half
each), records (observation, crawl action) pairs, and fits the actor's mean to the actions
(mean squared error on the clipped action vector; the contact logits regress to the crawl's
one-hot choice, so their argmax is the crawl's). The observation normaliser is kept as it is.
The output is an actor-only checkpoint like a shipped policy: ``deepgait train planner
--init-from CLONED.pt`` starts PPO from it with a fresh critic and optimiser. Its action noise
(the Gaussian's standard deviation, one per action number) is set to ``--std``: PPO explores
around the cloned mean, and the noise of the actor it was cloned into (0.1-0.45) picked the
wrong contact configuration often enough to end most crawl episodes early. Training seeds
only: the evaluation seed 7 is never used here.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import torch
from tensordict import TensorDict

from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.learning.checkpoint import build_actor, load_checkpoint, save_checkpoint
from deepgait_warp.learning.run_config import env_table_of
from deepgait_warp.planner.baselines import HeightmapCrawl
from deepgait_warp.planner.config import load_env_terrain
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.evaluate import env_config_for
from deepgait_warp.planner.sections import phase_budget, select_sections
from deepgait_warp.planner.terrain_view import TerrainView


@torch.no_grad()
def collect(cfg, view, section, steps: int) -> tuple[TensorDict, torch.Tensor]:
    env = PlannerEnv(cfg, view=view, section=section)
    crawl = HeightmapCrawl(cfg.action, env.max_episode_length, cfg.episode.gap_depth_m)
    obs = env.get_observations()
    observations, actions = [], []
    for _ in range(steps):
        a = crawl(obs)
        observations.append(obs.clone())
        actions.append(a.clone())
        obs, _, _, _ = env.step(a)
    return torch.cat(observations), torch.cat(actions)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--init", required=True, help="planner checkpoint whose actor (architecture, normaliser, env config) is cloned into")
    parser.add_argument("--out", required=True, help="the actor-only checkpoint to write (.pt)")
    parser.add_argument("--sections", default="stairs_up,stairs_down,bridge")
    parser.add_argument("--envs", type=int_at_least(1), default=256)
    parser.add_argument("--steps", type=int_at_least(1), default=120)
    parser.add_argument("--epochs", type=int_at_least(1), default=30)
    parser.add_argument("--seed", type=int_at_least(0), default=0)
    parser.add_argument("--std", type=float, default=0.1, help="action noise of the cloned actor for PPO (default 0.1)")
    args = parser.parse_args()
    if args.seed == 7:
        parser.error("--seed: 7 is the held-out evaluation seed; expected another")
    if not args.std > 0.0:
        parser.error(f"--std: {args.std:g} is not allowed; expected a positive standard deviation")
    if not args.out.endswith(".pt"):
        parser.error(f"--out: {args.out!r} must end in .pt")
    try:
        state = load_checkpoint(args.init)
        if state["meta"].get("kind") != "planner":
            raise UserInputError(f"--init: {args.init!r} is a {state['meta'].get('kind')!r} checkpoint; expected a planner one")
        select_sections(load_env_terrain(env_config_for(state["meta"], env_table_of(state["meta"], "planner")["terrain"], 1, 0)),
                        args.sections)
    except UserInputError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    meta = state["meta"]
    terrain_name = env_table_of(meta, "planner")["terrain"]
    torch.manual_seed(args.seed)
    t0 = time.perf_counter()
    base = env_config_for(meta, terrain_name, args.envs, args.seed)
    terrain = load_env_terrain(base)
    view = TerrainView(terrain, device=base.device)
    data = [collect(base, view, None, args.steps)]
    for name in [s.strip() for s in args.sections.split(",") if s.strip()]:
        for section in select_sections(terrain, name):
            ep = base.episode
            budget = phase_budget(section, ep.max_phases, ep.goal_distance_range_m, ep.success_radius_m)
            cfg = dataclasses.replace(base, episode=dataclasses.replace(ep, max_phases=budget))
            data.append(collect(cfg, view, section, args.steps))
            print(f"collected {section.name}: {len(data[-1][1])} pairs ({time.perf_counter() - t0:.0f} s)", flush=True)
    obs = torch.cat([d[0] for d in data])
    target = torch.cat([d[1] for d in data]).clamp(-1.0, 1.0)

    actor = build_actor(meta)
    actor.load_state_dict(state["actor_state_dict"])
    actor.train()
    optimiser = torch.optim.Adam(actor.parameters(), lr=1e-3)
    n = len(target)
    for epoch in range(args.epochs):
        order = torch.randperm(n)
        total = 0.0
        for start in range(0, n, 1024):
            idx = order[start:start + 1024]
            loss = ((actor(obs[idx]) - target[idx]) ** 2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(idx)
        print(f"epoch {epoch + 1}/{args.epochs}: loss {total / n:.4f} ({time.perf_counter() - t0:.0f} s)", flush=True)
    actor.eval()
    with torch.no_grad():
        log_std = dict(actor.named_parameters())["distribution.log_std_param"]
        log_std.fill_(float(torch.log(torch.tensor(args.std))))
    cloned_meta = dict(meta, cloned_from="heightmap crawl", clone_sections=args.sections, clone_seed=args.seed, clone_std=args.std,
                       clone_pairs=n, init_from=str(args.init))
    save_checkpoint(args.out, {"actor_state_dict": actor.state_dict(), "meta": cloned_meta,
                               "iteration": state.get("iteration")})
    print(f"wrote {args.out}: {n} pairs, {args.epochs} epochs, {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
