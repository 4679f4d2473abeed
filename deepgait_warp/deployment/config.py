"""The deployment's own settings (the planner and the controller keep their configs)."""

from __future__ import annotations

from dataclasses import dataclass, field

from deepgait_warp.config import bounds

# The shipped planner each terrain is deployed with where it is not the one trained on that terrain
# (``deepgait run``, ``--table``, the demo; ``--planner-policy`` overrides): on Temple-Ascent the
# Random-Stairs planner, whose wider stance and 6 cm support margin the planned-base controller
# carries up the flights and over the bridge, where the Temple-Ascent planner's robots fall
# (docs/results.md, "The planner's attitude on a flight"). Neither crosses the gaps or the stones.
DEPLOYED_PLANNER_OF = {"temple_ascent": "random_stairs"}


def deployed_planner_path(policy: str | None, terrain: str):
    """The ``--planner-policy`` file if given, else the shipped planner deployed on ``terrain``."""
    from deepgait_warp.learning.shipped import resolve_policy

    return resolve_policy(policy, "planner", DEPLOYED_PLANNER_OF.get(terrain, terrain), "--planner-policy")


@dataclass
class DeploymentConfig:
    # Before the first plan, the robots stand this long on their start footholds (they are
    # spawned slightly above them and drop); the planner then observes the settled state.
    settle_s: float = field(default=0.5, metadata=bounds(0.0, 5.0))
    # The start phase (an all-feet stance, phase 0) lasts at least this long after the settle, its
    # t_switch raised to it where the episode's start drew less: the first lift needs the base
    # moved over the remaining three feet from the centred stand (docs/deployment.md, "The first
    # step"); 0: the start phase's own t_switch.
    start_stance_min_s: float = field(default=0.6, metadata=bounds(0.0, 2.0))
    # Spawn height of the lowest foot above its foothold.
    spawn_clearance_m: float = field(default=0.02, metadata=bounds(0.0, 0.2))
    # A rejected proposal is replaced by an all-feet stance of this duration on the measured feet
    # (a swinging foot lands back where it lifted off); the planner proposes again at its end.
    fallback_stance_s: float = field(default=0.4, metadata=bounds(0.05, 5.0))
    # When the LP rejects the planner's proposal (its mean action), this many candidates drawn
    # around that action (Gaussian, ``retry_noise`` in the normalised action space) are checked
    # in one batch and the first feasible one is taken; 0: no retries.
    retry_candidates: int = field(default=8, metadata=bounds(0, 256))
    retry_noise: float = field(default=0.3, metadata=bounds(0.0, 2.0))
    # A proposal the LP rejects from the measured phase is still taken when it is feasible from the
    # phase as planned and the measured base lies within this distance of the planned one: the
    # robot is tracking that plan, a few centimetres off it (on a flight of stairs a median 4.5 cm
    # ahead at a phase switch; docs/deployment.md, "Attitude on a flight"); 0: measured phase only.
    reference_tolerance_m: float = field(default=0.10, metadata=bounds(0.0, 0.5))
    # A planner that plans against the LP (``bind``: the LP-search crawl, the checked planner) and
    # found nothing feasible from the measured phase plans again, for robots within
    # ``reference_tolerance_m`` of their planned base, from the measured feet under the planned base
    # pose and velocity: the measured base, not the feet, is what makes its proposals infeasible
    # (docs/deployment.md, "Refused from the measured base").
    replan_from_reference: bool = True
    # Replans are batched over this many control steps: a robot entering a phase is measured then
    # (the planner's and the LP's view of it is that instant's), and the robots that entered a phase
    # within the window are planned together, at the latest this many steps minus one later, or
    # sooner where a robot's phase would end first (the planner's network and the LP cost per call,
    # not per robot; docs/deployment.md, "Timing"); 1: every robot is planned in the step its phase
    # begins.
    replan_window_steps: int = field(default=4, metadata=bounds(1, 50))
    # This many rejections in a row (no candidate feasible) end the episode as infeasible.
    max_rejections: int = field(default=3, metadata=bounds(1, 100))
    # Wall-clock limit of an episode, per phase of the budget (phases last at most 2 s by default).
    time_limit_per_phase_s: float = field(default=2.5, metadata=bounds(0.1, 10.0))
    # The planner's landing footholds within a foot's reach of an edge move up to this far onto
    # flat ground of the same level before the LP checks them (ActionConfig.foothold_edge_shift_m;
    # the planner-only ESR beside it decodes the same way; docs/deployment.md, "Footholds off the
    # edges"); 0: as the planner proposed them.
    foothold_edge_shift_m: float = field(default=0.06, metadata=bounds(0.0, 0.2))
