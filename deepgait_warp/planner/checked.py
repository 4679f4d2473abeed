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

With a ``lookahead`` a feasible candidate must also leave the policy a next phase (the policy
asked again from the candidate's phase; its mean or one of ``lookahead`` draws feasible), ``depth``
phases deep: a lift the LP accepts can still be a dead end, no landing near the policy's feasible
after it.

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
    """``policy`` with LP-checked retries (module doc); a callable obs -> actions with ``bind``.

    ``lookahead`` (None: off) makes a candidate count only where it also leaves the policy a next
    phase: the policy's mean action from the candidate's phase, or one of ``lookahead`` draws
    around it, must be feasible too (checked in a second LP call), unless the candidate reaches
    the goal; with ``depth`` d > 1 that next phase must in turn leave one, d phases deep
    ((1 + lookahead)^d checks per candidate at most). Where no candidate leaves one, the first
    feasible candidate is taken."""

    def __init__(self, policy, candidates: int = 16, noise: float = 0.3, seed: int = 0,
                 lookahead: int | None = None, depth: int = 1):
        if candidates < 1:
            raise ValueError(f"candidates must be >= 1, got {candidates}")
        if lookahead is not None and lookahead < 0:
            raise ValueError(f"lookahead must be None or >= 0, got {lookahead}")
        if depth < 1:
            raise ValueError(f"depth must be >= 1, got {depth}")
        self.policy = policy
        self.meta = getattr(policy, "meta", None)
        self.candidates = int(candidates)
        self.noise = float(noise)
        self.lookahead = lookahead
        self.depth = int(depth)
        self.generator = torch.Generator().manual_seed(int(seed))
        self.env = None
        self.lp_cases = 0          # LP checks asked for (the mean's and the lookahead's included)
        self.rescued = 0           # proposals replaced by another candidate

    def bind(self, env) -> "CheckedPlanner":
        self.env = env
        return self

    @torch.no_grad()
    def __call__(self, obs) -> torch.Tensor:
        if self.env is None:
            raise RuntimeError("CheckedPlanner.bind(env) must be called before planning")
        env = self.env
        actions = self.policy(obs).to(env.phase.position.device).float()
        rows = torch.arange(env.phase.num, device=actions.device)
        feasible, good = self._judge(rows, actions)
        bad = (~good).nonzero().squeeze(1)
        if bad.numel() == 0:
            return actions
        src, candidate = draw_candidates(actions, bad, self.candidates, self.noise, self.generator)
        c_feasible, c_good = (m.view(-1, self.candidates) for m in self._judge(src, candidate))
        found_good, good_index = first_feasible(c_good)
        found_any, any_index = first_feasible(c_feasible)
        # a row whose mean is feasible (no next phase open) keeps it unless a draw opens one
        fallback = found_any & ~feasible[bad]
        out = actions.clone()
        out[bad[found_good]] = candidate[good_index[found_good]]
        take = fallback & ~found_good
        out[bad[take]] = candidate[any_index[take]]
        self.rescued += int((found_good | take).sum())
        return out

    def _judge(self, rows: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(feasible, good) (M,) for ``actions`` (M,A) from the bound env's phases ``rows`` (M,):
        good = feasible and, with the lookahead, leaving the policy a feasible next phase
        (``depth`` phases deep)."""
        env = self.env
        return self._judge_from(env.phase.select(rows), env.goal[rows], env.episode_length_buf[rows], actions,
                                0 if self.lookahead is None else self.depth)

    def _judge_from(self, start, goal: torch.Tensor, phase_index: torch.Tensor, actions: torch.Tensor,
                    depth: int) -> tuple[torch.Tensor, torch.Tensor]:
        env = self.env
        proposal, _ = decode_actions(actions, start, env.view.height_at, env.cfg.action)
        feasible = env.transition(start, proposal) == FEASIBLE
        self.lp_cases += start.num
        if depth == 0 or not bool(feasible.any()):
            return feasible, feasible
        arrived = (goal[:, :2] - proposal.position[:, :2]).norm(dim=1) <= env.cfg.episode.success_radius_m
        ahead = (feasible & ~arrived).nonzero().squeeze(1)
        good = feasible.clone()
        if ahead.numel() > 0:
            nxt, nxt_goal, nxt_index = proposal.select(ahead), goal[ahead], phase_index[ahead] + 1
            nxt_actions = self.policy(env.observe(nxt, nxt_goal, nxt_index)).to(actions).float()
            k = 1 + self.lookahead
            src, tried = draw_candidates(nxt_actions, torch.arange(ahead.numel(), device=actions.device),
                                         k, self.noise, self.generator)
            tried.view(-1, k, tried.shape[1])[:, 0] = nxt_actions       # the mean first
            _, open_next = self._judge_from(nxt.select(src), nxt_goal[src], nxt_index[src], tried, depth - 1)
            good[ahead] = open_next.view(-1, k).any(1)
        return feasible, good
