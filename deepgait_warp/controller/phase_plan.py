"""Phase plans: what the gait controller tracks.

A ``PhasePlan`` holds, for each of N environments, the same number P of support phases:

    footholds  (N, P, 4, 3)  foot positions (world, m) of each phase, legs LF RF LH RH
    contacts   (N, P, 4)     bool, target contact state of each foot in each phase
    durations  (N, P)        seconds each phase's contact configuration lasts
    targets    (N, P, 4, 3)  look-ahead target footholds (derived, see below)
    t0         (N,)          plan time at which the environment's clock reads zero

Look-ahead (paper IV.C): a foot in contact targets its own foothold; a swinging foot
targets the foothold of the next phase in which it is in contact, so swing and stance
legs always have a reference. ``query(t)`` returns, for every environment at its time
``t`` (s since the plan started), the current phase index, target footholds (N, 4, 3),
target contacts (N, 4) and the phase variable eta in [0, 1].

Sources of plans:

- ``generate_cyclic_plans`` - the built-in crawl / trot generator with random heading,
  step length, turn, phase durations and a uniform xy bias on every target foothold;
  z follows the terrain (``height_fn``).
- ``plan_from_support_phases`` - a sequence of batched ``SupportPhase`` (e.g. from a
  gait-planner rollout) as a plan.
- ``plan_library.PlanLibrary.sample`` - planner rollouts read from a file.

``select_plans`` joins two batches of plans row by row (e.g. library and cyclic robots).

Everything is batched over environments; the only Python loops run over phases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import torch

from deepgait_warp.controller.config import PlanConfig
from deepgait_warp.frames import rotate_xy_by_yaw

# Swing order of one crawl cycle (LH, LF, RH, RF), the usual lateral-sequence walk.
CRAWL_ORDER = (2, 0, 3, 1)
# Diagonal pairs of a trot cycle: (LF, RH) then (RF, LH).
TROT_PAIRS = ((0, 3), (1, 2))
# x/y signs of LF, RF, LH, RH.
LEG_SIGNS_XY = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))

HeightFn = Callable[[torch.Tensor], torch.Tensor]  # xy (..., 2) -> ground height (...)


def lookahead_targets(footholds: torch.Tensor, contacts: torch.Tensor) -> torch.Tensor:
    """(N,P,4,3) targets: own foothold in contact, else the next closed-contact foothold
    (its own, if the foot never closes again in the plan)."""
    n, p = contacts.shape[:2]
    phase = torch.arange(p, device=contacts.device).view(1, p, 1).expand(n, p, 4)
    closed_at = torch.where(contacts, phase, torch.full_like(phase, p))
    # Next closed phase at or after each phase: a reversed running minimum.
    nxt = torch.flip(torch.cummin(torch.flip(closed_at, [1]), dim=1).values, [1])
    nxt = torch.where(nxt < p, nxt, phase)
    return torch.gather(footholds, 1, nxt.unsqueeze(-1).expand(n, p, 4, 3))


@dataclass
class FootTiming:
    """Per robot, phase and foot (N, P, 4), in plan time (s): where the foot's current or next swing
    starts and ends (from the end of its last closed phase to the start of its next one; a foot
    never closed before swings from the plan's start, one never closed again until the plan's
    end), where its current stance started (-1e6 if it has been closed since the plan's start),
    and the index of its last closed phase at or before this one (-1 if none)."""

    swing_t0: torch.Tensor
    swing_t1: torch.Tensor
    stance_t0: torch.Tensor
    last_closed: torch.Tensor

    def at(self, rows: torch.Tensor, phase: torch.Tensor) -> "FootTiming":
        """The (N, 4) rows of robots ``rows`` at their phases ``phase`` (N,)."""
        return FootTiming(self.swing_t0[rows, phase], self.swing_t1[rows, phase],
                          self.stance_t0[rows, phase], self.last_closed[rows, phase])

    def set_rows(self, rows: torch.Tensor, other: "FootTiming") -> None:
        for name in ("swing_t0", "swing_t1", "stance_t0", "last_closed"):
            getattr(self, name)[rows] = getattr(other, name)


def foot_timing(contacts: torch.Tensor, start: torch.Tensor, end: torch.Tensor) -> FootTiming:
    """``FootTiming`` of plans with contacts (N, P, 4) and phases from ``start`` to ``end`` (N, P)."""
    n, p = contacts.shape[:2]
    phase = torch.arange(p, device=contacts.device).view(1, p, 1).expand(n, p, 4)
    last_closed = torch.cummax(torch.where(contacts, phase, -1), dim=1).values
    last_open = torch.cummax(torch.where(contacts, -1, phase), dim=1).values
    next_closed = torch.flip(torch.cummin(torch.flip(torch.where(contacts, phase, p), [1]), 1).values, [1])

    def at(times: torch.Tensor, phase_idx: torch.Tensor) -> torch.Tensor:  # (N, P) at (N, P, 4) indices
        return torch.gather(times.unsqueeze(-1).expand(n, p, 4), 1, phase_idx)

    swing_t0 = torch.where(last_closed >= 0, at(end, last_closed.clamp(min=0)), start[:, :1, None].expand(n, p, 4))
    swing_t1 = torch.where(next_closed < p, at(start, next_closed.clamp(max=p - 1)), end[:, -1:, None].expand(n, p, 4))
    stance_t0 = torch.where(last_open >= 0, at(end, last_open.clamp(min=0)), torch.full_like(swing_t0, -1e6))
    return FootTiming(swing_t0, swing_t1, stance_t0, last_closed)


@dataclass
class PhasePlan:
    footholds: torch.Tensor
    contacts: torch.Tensor
    durations: torch.Tensor
    targets: torch.Tensor
    t0: torch.Tensor

    @classmethod
    def build(cls, footholds: torch.Tensor, contacts: torch.Tensor, durations: torch.Tensor,
              t0: torch.Tensor | None = None) -> "PhasePlan":
        n, p = durations.shape
        if footholds.shape != (n, p, 4, 3) or contacts.shape != (n, p, 4):
            raise ValueError(f"plan shapes disagree: footholds {tuple(footholds.shape)}, "
                             f"contacts {tuple(contacts.shape)}, durations {tuple(durations.shape)}")
        contacts = contacts.bool()
        t0 = torch.zeros(n, device=durations.device) if t0 is None else t0
        return cls(footholds, contacts, durations, lookahead_targets(footholds, contacts), t0)

    @property
    def num_envs(self) -> int:
        return self.durations.shape[0]

    @property
    def num_phases(self) -> int:
        return self.durations.shape[1]

    @property
    def phase_end(self) -> torch.Tensor:
        """(N, P) plan time at which each phase ends (cached; ``assign`` refreshes it)."""
        cached = self.__dict__.get("_phase_end")
        if cached is None or cached.shape != self.durations.shape:
            cached = torch.cumsum(self.durations, dim=1)
            self.__dict__["_phase_end"] = cached
        return cached

    @property
    def foot_timing(self) -> "FootTiming":
        """Every foot's swing and stance intervals at every phase (``FootTiming``; cached like
        ``phase_end``, refreshed by ``assign`` and ``write_from``)."""
        cached = self.__dict__.get("_foot_timing")
        if cached is None or cached.last_closed.shape != self.contacts.shape:
            cached = foot_timing(self.contacts, self.phase_end - self.durations, self.phase_end)
            self.__dict__["_foot_timing"] = cached
        return cached

    def total_duration(self) -> torch.Tensor:
        """(N,) plan time covered after the environment clock's zero."""
        return self.durations.sum(1) - self.t0

    def phase_index(self, t: torch.Tensor) -> torch.Tensor:
        """(N,) the phase holding time t (N,) (the index of ``query``)."""
        return (self.phase_end <= (t + self.t0).unsqueeze(1)).sum(1).clamp(max=self.num_phases - 1)

    def query(self, t: torch.Tensor):
        """Phase index (N,), targets (N,4,3), target contacts (N,4) bool, eta (N,) at time t (N,)."""
        tp = t + self.t0
        end = self.phase_end
        idx = (end <= tp.unsqueeze(1)).sum(1).clamp(max=self.num_phases - 1)
        rows = torch.arange(self.num_envs, device=t.device)
        dur = self.durations[rows, idx]
        start = end[rows, idx] - dur
        eta = ((tp - start) / dur.clamp(min=1e-6)).clamp(0.0, 1.0)
        return idx, self.targets[rows, idx], self.contacts[rows, idx], eta

    def assign(self, env_ids: torch.Tensor, other: "PhasePlan") -> None:
        """Replace the plans of ``env_ids`` by ``other`` (len(env_ids) plans), padding if needed."""
        if other.num_phases < self.num_phases:
            other = other.padded(self.num_phases)
        elif other.num_phases > self.num_phases:
            other = other.truncated(self.num_phases)
        for name in ("footholds", "contacts", "durations", "targets", "t0"):
            getattr(self, name)[env_ids] = getattr(other, name)
        self.__dict__.pop("_phase_end", None)
        self.__dict__.pop("_foot_timing", None)

    def write_from(self, env_ids: torch.Tensor, slot: torch.Tensor, footholds: torch.Tensor,
                   contacts: torch.Tensor, durations: torch.Tensor, hold_s: float = 1e6) -> None:
        """A plan that grows (deployment): for each robot of ``env_ids`` (M,), phase ``slot`` (M,)
        becomes (footholds (M,4,3), contacts (M,4), durations (M,)) and every later phase an
        all-feet stance on those footholds held for ``hold_s``; earlier phases are untouched.
        The look-ahead targets and phase ends of those rows are refreshed in place, so views
        that kernels hold on the plan's tensors stay valid."""
        p = self.num_phases
        phase = torch.arange(p, device=slot.device).unsqueeze(0)
        at, after = phase == slot.unsqueeze(1), phase > slot.unsqueeze(1)          # (M, P)
        rows_f, rows_c, rows_d = self.footholds[env_ids], self.contacts[env_ids], self.durations[env_ids]
        new_f = torch.where((at | after).view(-1, p, 1, 1), footholds.unsqueeze(1), rows_f)
        new_c = torch.where(at.unsqueeze(-1), contacts.bool().unsqueeze(1), rows_c) | after.unsqueeze(-1)
        new_d = torch.where(at, durations.unsqueeze(1), torch.where(after, torch.full_like(rows_d, hold_s), rows_d))
        self.footholds[env_ids], self.contacts[env_ids], self.durations[env_ids] = new_f, new_c, new_d
        self.targets[env_ids] = lookahead_targets(new_f, new_c)
        new_end = torch.cumsum(new_d, dim=1)
        self.phase_end[env_ids] = new_end
        cached = self.__dict__.get("_foot_timing")
        if cached is not None:
            cached.set_rows(env_ids, foot_timing(new_c, new_end - new_d, new_end))

    def padded(self, num_phases: int) -> "PhasePlan":
        """The plan extended to ``num_phases`` by holding its last phase (practically forever)."""
        extra = num_phases - self.num_phases
        if extra <= 0:
            return self
        rep = lambda x: torch.cat([x, x[:, -1:].expand(-1, extra, *x.shape[2:])], dim=1)  # noqa: E731
        durations = rep(self.durations).clone()
        durations[:, self.num_phases - 1:] = 1e6
        return PhasePlan.build(rep(self.footholds), rep(self.contacts), durations, self.t0.clone())

    def truncated(self, num_phases: int) -> "PhasePlan":
        return PhasePlan.build(self.footholds[:, :num_phases], self.contacts[:, :num_phases],
                               self.durations[:, :num_phases], self.t0.clone())


def select_plans(take_a: torch.Tensor, a: PhasePlan, b: PhasePlan) -> PhasePlan:
    """One plan per row of the (M,) bool mask ``take_a``: rows where it is true take ``a``'s plans
    (``take_a.sum()`` of them, in order), the others ``b``'s; the shorter plans are padded
    (``PhasePlan.padded``) to the longer one's phase count."""
    p = max(a.num_phases, b.num_phases)
    a, b = a.padded(p), b.padded(p)
    m = int(take_a.numel())
    parts = {}
    for name in ("footholds", "contacts", "durations", "targets", "t0"):
        xa, xb = getattr(a, name), getattr(b, name)
        out = torch.empty((m, *xa.shape[1:]), dtype=xa.dtype, device=xa.device)
        out[take_a], out[~take_a] = xa, xb
        parts[name] = out
    return PhasePlan(**parts)


def phases_per_cycle(gait: str) -> int:
    return 8 if gait == "crawl" else 4


def num_cycles_needed(cfg: PlanConfig, episode_length_s: float) -> int:
    per = phases_per_cycle(cfg.gait) // 2
    min_cycle = per * (cfg.swing_duration_min_s + cfg.stance_duration_min_s)
    return max(1, math.ceil((episode_length_s + cfg.margin_s) / min_cycle))


def generate_cyclic_plans(
    cfg: PlanConfig,
    feet_w: torch.Tensor,
    base_xy: torch.Tensor,
    base_yaw: torch.Tensor,
    episode_length_s: float,
    generator: torch.Generator | None = None,
    height_fn: HeightFn | None = None,
    foot_height_m: float = 0.0,
) -> PhasePlan:
    """Random cyclic plans for N robots standing with feet ``feet_w`` (N,4,3).

    Per plan: walking direction = base yaw + U(+-heading_range), step length
    U[min, max], turn per cycle U(+-turn_max); per phase: duration U[min, max] of its
    kind (swing / all-feet stance). The nominal stance at cycle c is the base pose after
    c steps; each foot of cycle c lands on its nominal foothold of cycle c+1 plus a
    uniform xy bias in +-foothold_bias_m, at ground height + ``foot_height_m`` (the
    height of the reported foot point above the ground when the foot rests on it). The first
    phase is an all-feet stance on the measured feet.
    """
    dev = feet_w.device
    n = feet_w.shape[0]

    def uni(lo: float, hi: float, *shape: int) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(*shape, device=dev, generator=generator)

    heading = base_yaw + uni(-cfg.heading_range_rad, cfg.heading_range_rad, n)
    step = uni(cfg.step_length_min_m, cfg.step_length_max_m, n)
    turn = uni(-cfg.turn_max_rad, cfg.turn_max_rad, n)
    nominal = torch.tensor([[sx * cfg.nominal_foot_x_m, sy * cfg.nominal_foot_y_m] for sx, sy in LEG_SIGNS_XY],
                           device=dev).expand(n, 4, 2)

    cycles = num_cycles_needed(cfg, episode_length_s)
    groups = [(k,) for k in CRAWL_ORDER] if cfg.gait == "crawl" else list(TROT_PAIRS)
    g = len(groups)
    group_of = torch.empty(4, dtype=torch.long, device=dev)
    for i, legs in enumerate(groups):
        group_of[list(legs)] = i

    # Base pose after each cycle c = 1..C: one step along the (turning) heading.
    c = torch.arange(cycles, device=dev, dtype=torch.float32)
    head = heading.unsqueeze(1) + c * turn.unsqueeze(1)                                  # (N, C)
    xy = base_xy.unsqueeze(1) + torch.cumsum(step.view(n, 1, 1) * torch.stack([head.cos(), head.sin()], -1), 1)
    yaw = base_yaw.unsqueeze(1) + (c + 1.0) * turn.unsqueeze(1)                          # (N, C)
    landing_xy = xy.unsqueeze(2) + rotate_xy_by_yaw(nominal.unsqueeze(1), yaw)          # (N, C, 4, 2)
    landing_xy = landing_xy + uni(-cfg.foothold_bias_m, cfg.foothold_bias_m, n, cycles, 4, 2)
    if height_fn is None:
        ground = torch.zeros(n, cycles, 4, device=dev)
    else:
        ground = height_fn(landing_xy.reshape(-1, 2)).reshape(n, cycles, 4).to(dev, torch.float32)
    landing = torch.cat([landing_xy, (ground + foot_height_m).unsqueeze(-1)], dim=-1)  # (N, C, 4, 3)
    before = torch.cat([feet_w.unsqueeze(1), landing[:, :-1]], dim=1)                  # feet at cycle start

    # Phase (c, j, kind): kind 0 = all-feet stance before group j swings, 1 = group j swings.
    j = torch.arange(g, device=dev).view(g, 1)
    moved_stance = (group_of.view(1, 4) < j).view(1, 1, g, 4, 1)                        # already stepped
    moved_swing = (group_of.view(1, 4) <= j).view(1, 1, g, 4, 1)                        # stepping now (landing)
    stance = torch.where(moved_stance, landing.unsqueeze(2), before.unsqueeze(2))      # (N, C, G, 4, 3)
    swing = torch.where(moved_swing, landing.unsqueeze(2), before.unsqueeze(2))
    footholds_t = torch.stack([stance, swing], dim=3).reshape(n, cycles * g * 2, 4, 3)
    open_ = (group_of.view(1, 4) == j)                                                   # (G, 4)
    contacts_t = torch.stack([torch.ones_like(open_), ~open_], dim=1)                    # (G, 2, 4)
    contacts_t = contacts_t.reshape(1, 1, g * 2, 4).expand(n, cycles, g * 2, 4).reshape(n, cycles * g * 2, 4)
    p = cycles * g * 2
    is_swing = (torch.arange(p, device=dev) % 2 == 1).expand(n, p)
    dur_stance = uni(cfg.stance_duration_min_s, cfg.stance_duration_max_s, n, p)
    dur_swing = uni(cfg.swing_duration_min_s, cfg.swing_duration_max_s, n, p)
    durations = torch.where(is_swing, dur_swing, dur_stance)
    return PhasePlan.build(footholds_t, contacts_t.clone(), durations)


def plan_from_support_phases(phases: Sequence, device: torch.device | str | None = None,
                             foot_height_m: float = 0.0) -> PhasePlan:
    """A plan from a sequence of batched support phases (``deepgait_warp.phases.SupportPhase``
    or anything with ``feet`` (N,4,3), ``contacts`` (N,4), ``t_elapsed`` (N,), ``t_switch`` (N,)),
    e.g. a planner rollout.

    ``SupportPhase.feet`` are contact points on the terrain; ``foot_height_m`` is added to z
    so that targets refer to the point the controller's backend reports for a foot (its
    ``foot_point_height_m``, e.g. the foot-sphere centre 0.031 m above the ground).

    Phase s holds its contact configuration from its switch-in (t_elapsed before it) to
    its switch-out (t_switch after it): duration t_elapsed + t_switch. The controller's
    clock starts at the first phase's reference instant, so ``t0`` = its t_elapsed.
    """
    if len(phases) == 0:
        raise ValueError("plan_from_support_phases: empty sequence of phases")

    def get(ph, *names):
        for name in names:
            if hasattr(ph, name):
                return torch.as_tensor(getattr(ph, name), device=device)
        raise AttributeError(f"support phase lacks field {names[0]!r}")

    def batched(x: torch.Tensor, dims: int) -> torch.Tensor:
        return x.unsqueeze(0) if x.dim() < dims else x  # unbatched phases: N = 1

    feet = torch.stack([batched(get(ph, "feet", "feet_w", "r_F").float(), 3) for ph in phases], dim=1)
    contacts = torch.stack([batched(get(ph, "contacts", "c_F").bool(), 2) for ph in phases], dim=1)
    t_e = torch.stack([get(ph, "t_elapsed", "t_E").float().reshape(-1) for ph in phases], dim=1)
    t_s = torch.stack([get(ph, "t_switch", "t_S").float().reshape(-1) for ph in phases], dim=1)
    durations = (t_e + t_s).clamp(min=1e-3)
    feet = feet + torch.tensor([0.0, 0.0, float(foot_height_m)], device=feet.device)
    return PhasePlan.build(feet, contacts, durations, t0=t_e[:, 0].clone())
