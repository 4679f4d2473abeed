"""A learned planner whose proposals the LP checks before it commits: LP-checked retries.

The planner MDP ends an episode at the first proposal the transition LP refuses; a deployed
planner need not: it can ask the LP first. ``CheckedPlanner`` wraps a policy (obs -> actions,
the Gaussian's mean): where the LP refuses the mean's proposal, ``candidates`` actions drawn
around it (Gaussian, ``noise`` in the normalised action space, from the wrapper's own seeded
generator) are decoded and checked in one batched LP call, and the first feasible one is
proposed instead; where none is, the mean is proposed (and refused, as without the wrapper).
Every candidate comes from the policy's own action, so the choice stays the policy's: the LP
only filters. The deployment's retries (``deployment/hierarchy.py``) draw their candidates with
the same ``draw_candidates``, so planner-only and physics ESR retry alike.

It reads the bound env's current phases, terrain and transition check (``bind``: a ``PlannerEnv``
or a ``planner.search.PlanningContext``), as the LP-search crawl does.
"""

from __future__ import annotations

import torch

from deepgait_warp.planner.actions import decode_actions
from deepgait_warp.transition_status import FEASIBLE

# The checked policy's name in the section tables.
CHECKED_NAME = "policy+retries"


def draw_candidates(actions: torch.Tensor, rows: torch.Tensor, candidates: int, noise: float,
                    generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """(source rows (R*k,), candidate actions (R*k, A)): ``candidates`` = k Gaussian draws of
    standard deviation ``noise`` around ``actions[rows]`` (R rows), k consecutive per row."""
    src = rows.repeat_interleave(candidates)
    draws = torch.randn(src.numel(), actions.shape[1], generator=generator, device=generator.device)
    return src, actions[src] + noise * draws.to(actions)


def first_feasible(ok: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(found (R,), flat index (R,) of each row's first True) for ``ok`` (R, k)."""
    found = ok.any(1)
    index = torch.arange(ok.shape[0], device=ok.device) * ok.shape[1] + ok.float().argmax(1)
    return found, index


class CheckedPlanner:
    """``policy`` with LP-checked retries (module doc); a callable obs -> actions with ``bind``."""

    def __init__(self, policy, candidates: int = 16, noise: float = 0.3, seed: int = 0):
        if candidates < 1:
            raise ValueError(f"candidates must be >= 1, got {candidates}")
        self.policy = policy
        self.meta = getattr(policy, "meta", None)
        self.candidates = int(candidates)
        self.noise = float(noise)
        self.generator = torch.Generator().manual_seed(int(seed))
        self.env = None
        self.lp_cases = 0          # LP checks asked for (the mean's included)
        self.rescued = 0           # proposals replaced by a feasible candidate

    def bind(self, env) -> "CheckedPlanner":
        self.env = env
        return self

    @torch.no_grad()
    def __call__(self, obs) -> torch.Tensor:
        if self.env is None:
            raise RuntimeError("CheckedPlanner.bind(env) must be called before planning")
        env = self.env
        actions = self.policy(obs).to(env.phase.position.device).float()
        start = env.phase
        proposal, _ = decode_actions(actions, start, env.view.height_at, env.cfg.action)
        refused = (env.transition(start, proposal) != FEASIBLE).nonzero().squeeze(1)
        self.lp_cases += start.num
        if refused.numel() == 0:
            return actions
        src, candidate = draw_candidates(actions, refused, self.candidates, self.noise, self.generator)
        tried, _ = decode_actions(candidate, start.select(src), env.view.height_at, env.cfg.action)
        ok = (env.transition(start.select(src), tried) == FEASIBLE).view(-1, self.candidates)
        self.lp_cases += src.numel()
        found, index = first_feasible(ok)
        out = actions.clone()
        out[refused[found]] = candidate[index[found]]
        self.rescued += int(found.sum())
        return out
