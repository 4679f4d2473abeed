"""A model-based planner that asks the feasibility LP before it commits: the LP-search crawl.

The heightmap crawl (``planner/baselines.py``) proposes one phase and learns from the LP only when
the episode ends. ``SearchCrawl`` keeps its gait (lift order LH, LF, RH, RF; two phases per step)
and its foothold search, but proposes several variants per environment, checks all of them in
one batched LP call per phase, and takes the best feasible one:

* a landing (3 -> 4 feet): ``footholds`` steps of different lengths (per column of the step grid,
  i.e. per step length, the flat, safe cell nearest the nominal foothold; columns nearest first),
  each with the neutral base; then the first with the base moved by each of ``BASE_MOVES``; the
  first feasible one in that order that gains ``min_gain_m`` towards the goal (below), else the
  first feasible one;
* a lift (4 -> 3 feet): the neutral base, then the base moved by each of ``BASE_MOVES``, each also
  with the slower switch time ``slow_t_switch`` and, at the usual time, with the base lowered to
  ``lowered_base`` (normalised height action; -1: the range's 6 cm below the neutral height): on
  stairs up the hind feet two treads below the front ones reach their next tread only from a
  lower base. A lift is only as good as the landings it leaves
  open, so the search looks one phase ahead: from each lift candidate the LP checks the landing
  candidates the next phase would choose from, and the lift whose best open landing ranks highest
  wins (ties to the earlier lift);
* where no lift of the crawl's leg leaves a landing open, the same search over the other three
  legs' lifts (a second LP call for those environments only): a stance squeezed before a gap can
  often go on with another foot. A landing counts as open only where it moves its foot at least
  ``min_gain_m`` towards the goal: on stepping stones a hind foot whose next stone is out of reach
  would otherwise be lifted and set down on its own stone phase after phase, while a front foot
  could move on and bring the next stone into its reach. Where no leg's lift leaves such a
  landing open, any feasible landing counts, as without the rule.

Where no candidate gains, the first feasible one in that order is often the step the foot just
took back onto its own stone, phase after phase, until the budget runs out (``docs/results.md``,
"Why the search times out on the stepping stones"). With ``escape_seed`` set (the default), such
choices are drawn at random among the feasible landings, and among the lifts of any leg that leave
a landing open, from the search's own seeded generator: the stance changes, and a later phase may
find a gaining step again. Labelling nearest an actor's actions (``nearest_feasible``) keeps the
ordered choice.

Every candidate turns the base towards the goal by the heading error, at most ``turn_rad`` per
phase, and with ``stance_yaw_max_rad`` no further than that from the heading of its feet (the
crawl itself never turns, so a robot that starts facing 40 degrees off the course
walks it crabwise and its stance shears; landing steps chosen on the heightmap of the current
heading are turned into the new one, so the foot lands on the chosen cell). Where no turning
candidate is feasible the same search runs again without turning.

Where nothing is feasible it proposes its first candidate, which the env refuses: the episode ends
infeasible, as any planner's would. It reads the env's phase, terrain and transition check
(``bind``), which a learned planner never does, and it steps up to 0.55 m along x and ±0.2 m
across (``SEARCH_STEP_X_RANGE_M``, ``SEARCH_STEP_Y_RANGE_M``; ``search_env_config``) where most
shipped policies' actions end at 0.3 and ±0.1 m. In deployment it plans against a
``PlanningContext``: the replanned robots' measured phases and the deployment's LP. It is the
model-based reference for what the MDP allows on a section, at 120-320 LP checks per environment
and phase (a lift: 27 candidates and 27 x 8 landings one phase ahead, three
times as many again where the other legs are searched; a landing: 16), and a teacher a learned
planner can be cloned from.
"""

from __future__ import annotations

import dataclasses

import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.frames import rotate_xy_by_yaw, wrap_angle
from deepgait_warp.planner.actions import action_value, decode_actions, normalised_action
from deepgait_warp.robot.anymal_b import LEG_NAMES
from deepgait_warp.robot.reach import start_stance_feet_xy
from deepgait_warp.planner.baselines import CRAWL_ORDER, HeightmapCrawl, baseline_env_config
from deepgait_warp.planner.config import ActionConfig
from deepgait_warp.planner.observations import observe_phases
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.transition_status import FEASIBLE

# The search crawl's name in the section tables and plots.
SEARCH_NAME = "LP-search crawl"
# Base offsets tried after the neutral base, as normalised action numbers (x, y): forward, back,
# and the four diagonals' halves.
BASE_MOVES = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.5, 0.5), (0.5, -0.5), (-0.5, 0.5), (-0.5, -0.5))
# A crawl step of this length (m) towards the goal: the nominal foothold's lead.
SEARCH_LEAD_M = 0.3
# The search's foot steps along x and across (m, base yaw frame): long enough to step across a
# 0.3 m gap from a foothold 5 cm before its edge to one 5 cm past it, and from the back of a
# stepping stone to the back of the next, 0.5 m on; wide enough to move a foot back onto its own
# column of stones 0.5 m apart across (the action's defaults end at 0.3 and ±0.1 m).
SEARCH_STEP_X_RANGE_M = (-0.1, 0.55)
SEARCH_STEP_Y_RANGE_M = (-0.2, 0.2)
# Largest turn towards the goal per phase (rad): every candidate turns the base by the heading
# error, clipped to this.
SEARCH_TURN_RAD = 0.1
# The lifts' third set of variants sets the base height action to this (normalised; the range's
# lower end) at the usual switch time; None: no such set (module doc).
SEARCH_LOWERED_BASE = -1.0
# A lift counts as leaving a landing open only where that landing moves its foot at least this far
# (m) towards the goal; where no leg's lift does, any feasible landing counts (module doc).
SEARCH_MIN_GAIN_M = 0.05


# The search's gait in physics (``deepgait run --planner search_crawl``): the planned-base
# controller tips over on its default gait, whose feet are laid on the narrow reach stance (0.23 m
# between left and right feet) 0.3 m ahead *towards the goal*, so that a robot heading off its goal
# crab-walks with a foot landing near its centre line. Deployed, the feet are laid on the HFE
# stance (0.31 m apart) 0.2 m ahead along the heading only, and the base turns towards the goal
# faster (docs/deployment.md, "The search in physics") but no further than 0.1 rad from its feet's
# heading: turned ahead of its feet, the base stood on a support polygon sheared across it and
# rolled over sideways ("The base turns with its feet").
DEPLOYED_SEARCH_OPTIONS = {"stance_half_width_m": float(start_stance_feet_xy("hfe")[0, 1]), "lead_m": 0.2,
                           "side_lead_max_m": 0.0, "turn_rad": 0.25, "stance_yaw_max_rad": 0.1}


# ``SearchCrawl``'s numeric options a deployment script may set over ``DEPLOYED_SEARCH_OPTIONS``
# (``scripts/sweep_deployment.py``, ``scripts/diagnose_falls.py --search``).
SEARCH_OPTION_FIELDS = ("t_elapsed_s", "t_switch_s", "lift_t_elapsed_s", "lift_t_switch_s", "stance_yaw_max_rad", "lead_m",
                        "stance_half_width_m", "side_lead_max_m", "turn_rad", "min_gain_m", "slow_t_switch",
                        "lowered_base")


def parse_search_options(text: str) -> dict[str, float]:
    """``name=value,...`` (names of ``SEARCH_OPTION_FIELDS``) -> {name: float}; "-": none."""
    out: dict[str, float] = {}
    for item in ([] if text in ("", "-") else text.split(",")):
        key, _, value = item.partition("=")
        if key not in SEARCH_OPTION_FIELDS:
            raise UserInputError(f"search option {key!r} is unknown; expected one of {', '.join(SEARCH_OPTION_FIELDS)}")
        try:
            out[key] = float(value)
        except ValueError:
            raise UserInputError(f"search option {key}: {value!r} is not a number") from None
    return out


def stance_heading(feet: torch.Tensor) -> torch.Tensor:
    """(N,) rad: the world heading from the centre of the hind feet to that of the front feet
    (``feet`` (N,4,3), legs LF, RF, LH, RH)."""
    axis = feet[:, :2, :2].mean(1) - feet[:, 2:, :2].mean(1)
    return torch.atan2(axis[:, 1], axis[:, 0])


def goal_direction(position: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """(N,2) horizontal unit vectors (world) from base ``position`` (N,3) towards ``goal`` (N,3):
    the heading the search turns to and the direction a landing's gain is measured along."""
    to_goal = goal[:, :2] - position[:, :2]
    return to_goal / to_goal.norm(dim=-1, keepdim=True).clamp_min(1e-6)


def search_baseline(cfg, max_phases: int):
    """(the search crawl, the env config it runs in) for an env config ``cfg`` of a section; its
    random choices where nothing gains are seeded with the episodes' seed."""
    search_cfg = search_env_config(cfg)
    return search_crawl_for(search_cfg, max_phases), search_cfg


def search_crawl_for(cfg, max_phases: int, escape: bool = True, **options) -> "SearchCrawl":
    """The search crawl that runs in the env config ``cfg`` (its action decoding and gap depth) for
    ``max_phases``; its random choices where nothing gains seeded with ``cfg``'s episode seed
    (``escape`` False: the ordered choice). ``options``: ``SearchCrawl``'s other arguments."""
    return SearchCrawl(cfg.action, max_phases, cfg.episode.gap_depth_m,
                       escape_seed=cfg.seed if escape else None, **options)


def search_env_config(cfg, step_x_range_m=SEARCH_STEP_X_RANGE_M, step_y_range_m=SEARCH_STEP_Y_RANGE_M):
    """The env config the search crawl runs in: ``baselines.baseline_env_config(cfg)`` with its
    longer and wider foot steps (``step_x_range_m`` along x, ``step_y_range_m`` across)."""
    base = baseline_env_config(cfg)
    action = dataclasses.replace(base.action, foot_step_x_range_m=tuple(step_x_range_m),
                                 foot_step_y_range_m=tuple(step_y_range_m))
    return dataclasses.replace(base, action=action)


@dataclasses.dataclass
class PlanningContext:
    """What ``SearchCrawl`` plans against outside a ``PlannerEnv`` (which has the same attributes):
    M phases (``phase``, M rows) with their goals (M,3), phases used so far (M,), the terrain view,
    the planner env config (its ``action`` decodes), the transition check and the phase budget.
    The deployment builds one per replan from the robots' measured phases."""

    phase: PhaseBatch
    goal: torch.Tensor
    episode_length_buf: torch.Tensor
    view: object
    cfg: object
    transition: object
    max_episode_length: int

    @property
    def num_envs(self) -> int:
        return self.phase.num

    def observe(self, phase: PhaseBatch, goal: torch.Tensor, phase_index: torch.Tensor):
        return observe_phases(self.view, self.cfg, self.max_episode_length, phase, goal, phase_index)


class SearchCrawl(HeightmapCrawl):
    def __init__(self, action_cfg: ActionConfig, max_phases: int, gap_depth_m: float, footholds: int = 8,
                 base_moves=BASE_MOVES, slow_t_switch: float = 0.5, lead_m: float = SEARCH_LEAD_M,
                 turn_rad: float = SEARCH_TURN_RAD, min_gain_m: float = SEARCH_MIN_GAIN_M,
                 lowered_base: float | None = SEARCH_LOWERED_BASE,
                 escape_seed: int | None = 0, stance_half_width_m: float | None = None,
                 side_lead_max_m: float | None = None, t_elapsed_s: float | None = None,
                 t_switch_s: float | None = None, lift_t_elapsed_s: float | None = None,
                 lift_t_switch_s: float | None = None, stance_yaw_max_rad: float | None = None):
        """``escape_seed``: the seed of the random choices where no candidate gains (module doc);
        None: the first feasible one in order, as without the rule. ``stance_half_width_m``,
        ``side_lead_max_m``: as ``HeightmapCrawl``'s (``DEPLOYED_SEARCH_OPTIONS``). ``t_elapsed_s``,
        ``t_switch_s``: every proposed phase's timing (s: from its start to its reference instant,
        and on to its end; the slow lifts' t_switch stays ``slow_t_switch``); None: the action
        range's middle (0.6 s each by default). ``lift_t_elapsed_s``, ``lift_t_switch_s``: the same
        for the lifts' three-foot phases alone (None: as the others); a short swing in a long
        four-foot stance keeps the base, which moves between the phases' reference poses, inside
        the support triangle until the foot is down (docs/deployment.md, "Phase timing by kind").
        ``stance_yaw_max_rad``: the turned base heading stays within this of the stance's own (the
        heading from the hind feet's centre to the front feet's), so the base turns no faster than
        its feet follow; None: no such bound."""
        super().__init__(action_cfg, max_phases, gap_depth_m, lead_m=lead_m, stance_half_width_m=stance_half_width_m,
                         side_lead_max_m=side_lead_max_m)
        self.turn_rad = turn_rad
        self.escape_seed = escape_seed
        self.escape = None
        self.reseed()
        self.min_gain_m = min_gain_m
        self.footholds = footholds
        self.step_columns = int(torch.unique(self.candidates[:, 0]).numel())
        self.base_moves = torch.tensor(base_moves, dtype=torch.float32)
        self.slow_t_switch = slow_t_switch
        self.t_elapsed_s, self.t_switch_s = t_elapsed_s, t_switch_s
        self.lift_t_elapsed_s, self.lift_t_switch_s = lift_t_elapsed_s, lift_t_switch_s
        self.stance_yaw_max_rad = stance_yaw_max_rad
        self.lowered_base = lowered_base
        self.env = None
        self.prefer = None         # (N,A) actions to label nearest to (``nearest_feasible``)
        self.lp_cases = 0          # LP checks asked for, lookahead included
        self.other_leg_lifts = 0   # lifts of a leg out of the crawl's order (module doc)

    def reseed(self) -> None:
        """Restart the random choices where no candidate gains from ``escape_seed``: two runs of
        the same episodes (physics, then the planner-only MDP) draw the same."""
        if self.escape_seed is not None:
            self.escape = torch.Generator().manual_seed(self.escape_seed)

    def bind(self, env) -> "SearchCrawl":
        """Plan against ``env``'s current phases, terrain and transition check (a ``PlannerEnv`` or
        a ``PlanningContext``: the next call's observations are of its phases, row for row)."""
        self.env = env
        return self

    # -- candidates -----------------------------------------------------------------------
    def spread_landing_steps(self, obs, leg: int) -> torch.Tensor:
        """(N, footholds, 2) steps of a landing ``leg`` of different lengths: the good cell nearest
        the nominal foothold in each column of the grid (one step length along x), columns in order
        of that cell's distance from the nominal one, columns without a good cell last."""
        good, miss, _ = self.landing_grid(obs, leg)
        n = good.shape[0]
        cols, per_col = self.step_columns, self.candidates.shape[0] // self.step_columns
        miss = torch.where(good, miss, miss + 1e3).view(n, cols, per_col)
        best_in_col = miss.argmin(2)                                            # (N, cols)
        col_miss = miss.gather(2, best_in_col[..., None])[..., 0]
        order = torch.argsort(col_miss, dim=1, stable=True)[:, : self.footholds]
        flat_index = order * per_col + best_in_col.gather(1, order)
        return self.candidates[flat_index]

    def turned(self, phase: PhaseBatch, goal: torch.Tensor, actions: torch.Tensor, turn_rad: float) -> torch.Tensor:
        """``actions`` (N,A) from ``phase`` (N rows) turning the base towards ``goal`` (N,3) by the
        heading error, at most ``turn_rad``, and timed by ``t_elapsed_s``, ``t_switch_s`` where set
        (from a four-foot ``phase``, a lift: by ``lift_t_elapsed_s``, ``lift_t_switch_s`` where set)."""
        direction = goal_direction(phase.position, goal)
        error = wrap_angle(torch.atan2(direction[:, 1], direction[:, 0]) - phase.yaw)
        turn = error.clamp(-turn_rad, turn_rad)
        if self.stance_yaw_max_rad is not None:
            stance_yaw = stance_heading(phase.feet)
            lead = wrap_angle(phase.yaw + turn - stance_yaw).clamp(-self.stance_yaw_max_rad, self.stance_yaw_max_rad)
            turn = wrap_angle(stance_yaw + lead - phase.yaw)
        out = actions.clone()
        out[:, self.names.index("base_dyaw")] = normalised_action(turn, self.cfg.base_dyaw_range_rad)
        lifting = phase.contacts.all(1)
        for name, value_s, lift_value_s in (("t_elapsed", self.t_elapsed_s, self.lift_t_elapsed_s),
                                            ("t_switch", self.t_switch_s, self.lift_t_switch_s)):
            column, value_range = self.names.index(name), getattr(self.cfg, f"{name}_range_s")
            if value_s is not None:
                out[:, column] = normalised_action(torch.full_like(error, value_s), value_range)
            if lift_value_s is not None:
                out[lifting, column] = normalised_action(torch.full_like(error[lifting], lift_value_s), value_range)
        return out

    def lift_variants(self, base: torch.Tensor) -> torch.Tensor:
        """(N, 3(1+M), A): the lift ``base`` (N,A) with the neutral base, then moved by each of the M
        ``base_moves``; then all of those with the slower switch time; then all of the first with
        the base lowered to ``lowered_base`` (2(1+M) without it)."""
        ox, oy, ts, h = (self.names.index(k) for k in ("base_offset_x", "base_offset_y", "t_switch", "base_height"))
        moves = self.base_moves.to(base)
        lift = base[:, None].repeat(1, 1 + moves.shape[0], 1)
        lift[:, 1:, ox] = moves[:, 0]
        lift[:, 1:, oy] = moves[:, 1]
        slow = lift.clone()
        slow[..., ts] = self.slow_t_switch
        variants = [lift, slow]
        if self.lowered_base is not None:
            low = lift.clone()
            low[..., h] = self.lowered_base
            variants.append(low)
        return torch.cat(variants, 1)

    def landing_variants(self, obs, base: torch.Tensor) -> torch.Tensor:
        """(N, footholds + M, A): the landing ``base`` (N,A) with the spread footholds of the foot
        in the air and the neutral base, then the first foothold with the M moved bases. Rows with
        four feet keep ``base``."""
        names = self.names
        ox, oy = names.index("base_offset_x"), names.index("base_offset_y")
        contacts = obs["state"][:, 18:22] > 0.5
        four = contacts.all(1)
        moves = self.base_moves.to(base)
        f = self.footholds
        dyaw = action_value(base[:, names.index("base_dyaw")], self.cfg.base_dyaw_range_rad)
        land = base[:, None].repeat(1, f + moves.shape[0], 1)
        for i, leg_name in enumerate(LEG_NAMES):
            rows = ~four & ~contacts[:, i]
            if not bool(rows.any()):
                continue
            steps = rotate_xy_by_yaw(self.spread_landing_steps(obs, i), -dyaw)   # into the turned frame
            sx, sy = names.index(f"{leg_name}_step_x"), names.index(f"{leg_name}_step_y")
            ux = normalised_action(steps[..., 0], self.cfg.foot_step_x_range_m)
            uy = normalised_action(steps[..., 1], self.cfg.foot_step_y_range_m)
            land[rows, :f, sx], land[rows, :f, sy] = ux[rows], uy[rows]
            land[rows, f:, sx], land[rows, f:, sy] = ux[rows, :1], uy[rows, :1]
        land[:, f:, ox] = moves[:, 0]
        land[:, f:, oy] = moves[:, 1]
        return land

    def _lift_of(self, base: torch.Tensor, legs: torch.Tensor) -> torch.Tensor:
        """The lifts ``base`` (N,A) of other ``legs`` (N,): contact logits one-hot on swinging them."""
        out = base.clone()
        out[:, : self.k] = 0.0
        out[torch.arange(base.shape[0]), 1 + legs] = 1.0
        return out

    # -- the LP's verdicts ------------------------------------------------------------------
    def _decode(self, actions: torch.Tensor, current, k: int):
        """(starts, proposals): (M*k, A) ``actions`` decoded from each of the M ``current`` phases
        repeated k times."""
        rows = torch.arange(current.num, device=actions.device).repeat_interleave(k)
        start = current.select(rows)
        proposal, _ = decode_actions(actions, start, self.env.view.height_at, self.env.cfg.action)
        return start, proposal

    def _check(self, pairs: list) -> list[torch.Tensor]:
        """Feasible (bool) per (start, proposal) pair list entry, all in one LP call."""
        starts, proposals = zip(*pairs)
        feasible = self.env.transition(PhaseBatch.cat(list(starts)), PhaseBatch.cat(list(proposals))) == FEASIBLE
        self.lp_cases += int(feasible.numel())
        return list(torch.split(feasible, [p.num for p in proposals]))

    def _lift_pairs(self, rows: torch.Tensor, lifts: torch.Tensor, turn_rad: float) -> tuple[list, torch.Tensor]:
        """The LP pairs of ``lifts`` (m, k1, A) from the phases of env ``rows`` and, one phase
        ahead, of the landings each would leave to choose from (m, k1, footholds, A)."""
        env = self.env
        m, k1, a_dim = lifts.shape
        lift_pair = self._decode(lifts.reshape(-1, a_dim), env.phase.select(rows), k1)
        lifted = lift_pair[1]
        index = env.episode_length_buf[rows].repeat_interleave(k1) + 1
        goals = env.goal[rows].repeat_interleave(k1, 0)
        next_obs = env.observe(lifted, goals, index)
        landings = self.landing_variants(next_obs, self.turned(lifted, goals, super().__call__(next_obs), turn_rad))[:, : self.footholds]
        return [lift_pair, self._decode(landings.reshape(-1, a_dim), lifted, self.footholds)]

    def _gains_enough(self, pair, goals: torch.Tensor) -> torch.Tensor:
        """(M,) bool: the landings of ``pair`` (M starts, M proposals; ``goals`` (M,3)) that move
        their foot at least ``min_gain_m`` towards the goal; all of them where the rule is off."""
        start, proposal = pair
        if self.min_gain_m <= 0.0:
            return torch.ones(proposal.num, dtype=torch.bool)
        direction = goal_direction(start.position, goals)
        moved = (proposal.feet[..., :2] - start.feet[..., :2]) * (proposal.contacts & ~start.contacts)[..., None]
        return (moved.sum(1) * direction).sum(-1) >= self.min_gain_m

    def _gaining(self, landing_pair, rows: torch.Tensor, k: int) -> torch.Tensor:
        """(m, k, footholds) bool: the lookahead landings (``landing_pair``, from ``_lift_pairs`` of
        env ``rows`` (m,) with k lifts each) that move their foot at least ``min_gain_m`` towards
        the goal."""
        goals = self.env.goal[rows].repeat_interleave(k * self.footholds, 0)
        return self._gains_enough(landing_pair, goals).view(rows.numel(), k, self.footholds)

    def _pick_lift(self, lift_ok: torch.Tensor, ahead_ok: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(choice (m,), found (m,)): of k1 lifts (``lift_ok`` (m,k1)), the one whose best open
        landing (``ahead_ok`` (m,k1,f), the first feasible in preference order) ranks highest,
        ties to the earlier lift; found where some feasible lift leaves a landing open."""
        m, k1, f = ahead_ok.shape
        best = torch.where(ahead_ok.any(2), ahead_ok.float().argmax(2), torch.full((m, k1), f))
        score = torch.where(lift_ok & (best < f), best * k1 + torch.arange(k1), torch.full((m, k1), f * k1))
        return score.argmin(1), score.amin(1) < f * k1

    def _escaping(self) -> bool:
        """Whether choices without a gaining candidate are drawn at random (module doc): with an
        ``escape`` generator, and not while labelling nearest an actor's actions."""
        return self.escape is not None and self.prefer is None

    def _random_usable(self, usable: torch.Tensor) -> torch.Tensor:
        """(m,) index of a usable candidate (``usable`` (m,k)) drawn uniformly with the search's own
        generator (``escape``); 0 where none is usable."""
        draw = torch.rand(usable.shape, generator=self.escape)
        return torch.where(usable, draw, -1.0).argmax(1)

    def _choose(self, usable: torch.Tensor, candidates: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """(m,) index of the candidate (``candidates`` (m,k,A), ``usable`` (m,k)) of env ``rows``
        (m,) to take: the first usable one, or with ``prefer`` set the usable one nearest the
        preferred action; 0 where none is usable."""
        if self.prefer is None:
            return torch.where(usable.any(1), usable.float().argmax(1), 0)
        distance = (candidates - self.prefer[rows, None].to(candidates)).square().sum(-1)
        return torch.where(usable.any(1), torch.where(usable, distance, torch.inf).argmin(1), 0)

    @torch.no_grad()
    def nearest_feasible(self, obs, actions: torch.Tensor) -> torch.Tensor:
        """(N,A) the search's answer to ``obs`` with each choice among the candidates it would
        take (feasible, gaining, a landing open after a lift) made nearest ``actions`` (N,A; clipped to
        the action box) instead of first in its order: labels for a learned planner that keep its
        own choices where the LP allows them (``scripts/clone_crawl.py --teacher search_nearest``).
        Where the crawl's leg has no such lift, the search's own fallback."""
        self.prefer = actions.clamp(-1.0, 1.0)
        try:
            return self(obs)
        finally:
            self.prefer = None

    def __call__(self, obs) -> torch.Tensor:
        if self.env is None:
            raise RuntimeError("SearchCrawl needs its env: call bind(env) first")
        rows = torch.arange(self.env.num_envs)
        out, found = self._plan(obs, rows, self.turn_rad)
        stuck = (~found).nonzero().squeeze(1)
        if stuck.numel() and self.turn_rad > 0.0:
            # A turn squeezes the stance out of some legs' reach: where no turning candidate
            # is feasible, the same search without turning.
            straight, found_straight = self._plan(obs, rows[stuck], 0.0)
            out[stuck[found_straight]] = straight[found_straight]
        return out

    def _plan(self, obs, rows: torch.Tensor, turn_rad: float) -> tuple[torch.Tensor, torch.Tensor]:
        """(actions (m,A), found (m,)) for env ``rows`` (m,), turning by at most ``turn_rad``: the
        best feasible candidate (module doc), or the first one where none is (found False)."""
        env = self.env
        sub = obs[rows]
        base = self.turned(env.phase.select(rows), env.goal[rows], super().__call__(sub), turn_rad)   # the heightmap crawl's choice, turning
        m, a_dim = base.shape
        out, found = base.clone(), torch.zeros(m, dtype=torch.bool)
        four = env.phase.contacts[rows].all(1)
        lift_at, land_at = four.nonzero().squeeze(1), (~four).nonzero().squeeze(1)   # positions in rows

        pairs, land = [], None
        if land_at.numel():
            land = self.landing_variants(sub[land_at], base[land_at])
            pairs.append(self._decode(land.reshape(-1, a_dim), env.phase.select(rows[land_at]), land.shape[1]))
        lifts = self.lift_variants(base[lift_at]) if lift_at.numel() else None
        if lifts is not None:
            pairs += self._lift_pairs(rows[lift_at], lifts, turn_rad)
        if not pairs:
            return out, found
        verdicts = self._check(pairs)
        if land is not None:
            ok = verdicts.pop(0).view(land.shape[:2])
            # the landing the lookahead counted on: the first feasible one that gains, else the
            # first feasible one
            goals = env.goal[rows[land_at]].repeat_interleave(land.shape[1], 0)
            gains = ok & self._gains_enough(pairs[0], goals).view(land.shape[:2])
            usable = torch.where(gains.any(1, keepdim=True), gains, ok)
            choice = self._choose(usable, land, rows[land_at])
            escaping = ~gains.any(1) & self._escaping()
            choice[escaping] = self._random_usable(ok[escaping])
            out[land_at] = land[torch.arange(land.shape[0]), choice]
            found[land_at] = ok.any(1)
        if lifts is None:
            return out, found
        k1 = lifts.shape[1]
        lift_ok, ahead_ok = verdicts[0].view(-1, k1), verdicts[1].view(-1, k1, self.footholds)
        gaining = self._gaining(pairs[-1], rows[lift_at], k1)
        if self.prefer is None:
            choice, lift_found = self._pick_lift(lift_ok, ahead_ok & gaining)
        else:
            usable = lift_ok & (ahead_ok & gaining).any(2)
            choice, lift_found = self._choose(usable, lifts, rows[lift_at]), usable.any(1)
        out[lift_at] = lifts[torch.arange(lift_at.numel()), choice]
        stuck = (~lift_found).nonzero().squeeze(1)
        if stuck.numel():
            # In order of preference: another leg's lift with a gaining landing open, the crawl's
            # leg's lift with any landing open, another leg's lift with any landing open.
            at = lift_at[stuck]
            other, other_ok, other_ahead, other_gaining = self._other_leg_lifts(sub[at], rows[at], base[at], turn_rad)
            choice_gaining, found_gaining = self._pick_lift(other_ok, other_ahead & other_gaining)
            choice_crawl_leg, found_crawl_leg = self._pick_lift(lift_ok[stuck], ahead_ok[stuck])
            choice_any, found_any = self._pick_lift(other_ok, other_ahead)
            use_other = found_gaining | (~found_crawl_leg & found_any)
            other_choice = torch.where(found_gaining, choice_gaining, choice_any)
            out[at[use_other]] = other[use_other, other_choice[use_other]]
            crawl_leg = ~found_gaining & found_crawl_leg
            out[at[crawl_leg]] = lifts[stuck[crawl_leg], choice_crawl_leg[crawl_leg]]
            lift_found[stuck] = use_other | crawl_leg
            escaping = ~found_gaining & lift_found[stuck] & self._escaping()
            if bool(escaping.any()):
                # no lift leaves a gaining landing open: any leg's lift with a landing open, at random
                candidates = torch.cat([lifts[stuck], other], 1)[escaping]
                open_ = torch.cat([lift_ok[stuck] & ahead_ok[stuck].any(2), other_ok & other_ahead.any(2)], 1)
                pick = self._random_usable(open_[escaping])
                out[at[escaping]] = candidates[torch.arange(candidates.shape[0]), pick]
                use_other[escaping] = pick >= k1
            self.other_leg_lifts += int(use_other.sum())
        found[lift_at] = lift_found
        return out, found

    def _other_leg_lifts(self, obs, rows: torch.Tensor, base: torch.Tensor, turn_rad: float):
        """The lifts of the other three legs (crawl order after the crawl's leg) of env ``rows``
        (observations ``obs``, one per row; ``base`` (m,A) the crawl's lift), in one LP call with
        their lookahead: (lifts (m,k,A), lift feasible (m,k), landing open (m,k,footholds), landing
        gaining (m,k,footholds))."""
        order = torch.as_tensor(CRAWL_ORDER)
        position = self.order_position(obs["state"])
        lifts = torch.cat([self.lift_variants(self._lift_of(base, order[(position + shift) % 4]))
                           for shift in (1, 2, 3)], 1)      # (m, 3 k1, A)
        pairs = self._lift_pairs(rows, lifts, turn_rad)
        ok_lift, ok_ahead = self._check(pairs)
        m, k = lifts.shape[:2]
        return lifts, ok_lift.view(m, k), ok_ahead.view(m, k, self.footholds), self._gaining(pairs[-1], rows, k)
