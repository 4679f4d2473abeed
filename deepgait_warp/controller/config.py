"""Config dataclasses of the gait-controller (GC) environment.

Everything a training run or an evaluation can change lives here, with bounds in the
field metadata (see ``deepgait_warp.config``). Load from a TOML table with
``from_dict(ControllerEnvConfig, data, where="controller")``.

Sections:

- ``PlanConfig``: the built-in cyclic phase-plan generator (``phase_plan.py``) and the share
  of resets that draw a planner rollout from a plan library instead (``plan_library.py``).
- ``RewardConfig``: the weights of Eq. (4) (paper, Table II caption) and the shape
  parameters of each term (``rewards.py``, formulas in ``docs/controller.md``).
- ``TerminationConfig``: attitude limit (``terminations.py``).
- ``ResetConfig``: initial-state randomisation (``env.py``).
- ``ObsScaleConfig``: fixed scales applied to observation terms (``observations.py``).
- ``MetricsConfig``: how planned touchdowns are matched to real ones (``touchdowns.py``).
- ``sim``: the physics, ``deepgait_warp.sim.SimConfig`` (engine, device, PD, steps, torque limit).

``default_config(terrain, **tables)`` builds the config from the defaults and override tables,
as the planner's does; ``with_device`` and ``with_torque_limit`` change the physics' device or
drive limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from deepgait_warp.config import bounds
from deepgait_warp.controller.action_base import ACTION_BASES
from deepgait_warp.errors import UserInputError
from deepgait_warp.sim.world import SimConfig

CONTROLLER_TORQUE_LIMIT_NM = 40.0


@dataclass
class PlanConfig:
    """Cyclic gait generator: one crawl (or trot) cycle moves every foot once."""

    gait: str = field(default="crawl", metadata=bounds(choices=("crawl", "trot")))
    # Walking direction relative to the initial base yaw, uniform in +-heading_range_rad.
    heading_range_rad: float = field(default=math.pi, metadata=bounds(0.0, math.pi))
    # Step length per cycle (how far each foot and the base advance), uniform per plan.
    step_length_min_m: float = field(default=0.0, metadata=bounds(0.0, 0.4))
    step_length_max_m: float = field(default=0.12, metadata=bounds(0.0, 0.4))
    # Turn per cycle (yaw of the nominal stance), uniform per plan.
    turn_max_rad: float = field(default=0.1, metadata=bounds(0.0, 0.5))
    # Durations, each phase drawn uniformly: swing phases and all-feet-stance phases.
    swing_duration_min_s: float = field(default=0.35, metadata=bounds(0.05, 2.0))
    swing_duration_max_s: float = field(default=0.6, metadata=bounds(0.05, 2.0))
    stance_duration_min_s: float = field(default=0.15, metadata=bounds(0.02, 2.0))
    stance_duration_max_s: float = field(default=0.3, metadata=bounds(0.02, 2.0))
    # Uniform xy bias added to every target foothold (the excerpt's "[-0.1, 1.0]" read as +-0.1 m).
    foothold_bias_m: float = field(default=0.1, metadata=bounds(0.0, 0.3))
    # Nominal stance of the feet in the base's yaw frame (x, y of LF; mirrored for the others):
    # where the default joint angles put the feet (0.451, 0.246), so that zero actions hold it.
    nominal_foot_x_m: float = field(default=0.45, metadata=bounds(0.1, 0.6))
    nominal_foot_y_m: float = field(default=0.25, metadata=bounds(0.05, 0.5))
    # Extra time the plan covers beyond the episode (so it never runs out).
    margin_s: float = field(default=2.0, metadata=bounds(0.0, 60.0))
    # Plans from planner rollouts: a file written by `deepgait plans export` ("" = none) and
    # the share of resets that draw their plan and spawn pose from it (the rest: the generator).
    library_path: str = ""
    library_share: float = field(default=0.0, metadata=bounds(0.0, 1.0))
    # A library plan's initial four-foot stance lasts this much longer, so that the robot settles on
    # its first footholds before the first lift (deployment settles 0.5 s too).
    library_settle_s: float = field(default=0.5, metadata=bounds(0.0, 5.0))

    def check(self, where: str) -> None:
        if self.library_share > 0.0 and not self.library_path:
            raise UserInputError(f"{where}.library_share: {self.library_share!r} needs {where}.library_path; "
                                 f"expected a plan file (deepgait plans export) or library_share = 0")
        for lo, hi in (("step_length_min_m", "step_length_max_m"),
                       ("swing_duration_min_s", "swing_duration_max_s"),
                       ("stance_duration_min_s", "stance_duration_max_s")):
            if getattr(self, lo) > getattr(self, hi):
                raise UserInputError(f"{where}.{lo}: {getattr(self, lo)!r} exceeds {hi} "
                                     f"({getattr(self, hi)!r}); expected {lo} <= {hi}")


def plan_presets() -> dict[str, PlanConfig]:
    """Named cyclic-plan settings for evaluation (``--plan-preset``): "training" is the generator's
    default; the others cover the planner's step lengths (0.1-0.3 m) at slow and fast timings."""
    return {
        "training": PlanConfig(),
        # Slow crawl: long four-foot stances, straight, no foothold bias.
        "slow_crawl": PlanConfig(step_length_min_m=0.10, step_length_max_m=0.20, swing_duration_min_s=0.5,
                                 swing_duration_max_s=0.5, stance_duration_min_s=0.4, stance_duration_max_s=0.5,
                                 foothold_bias_m=0.0, turn_max_rad=0.0),
        # Fast crawl: four-foot stance <= 0.2 s, the planner's step lengths, turning, biased footholds.
        "fast_crawl": PlanConfig(step_length_min_m=0.10, step_length_max_m=0.30, swing_duration_min_s=0.3,
                                 swing_duration_max_s=0.45, stance_duration_min_s=0.1, stance_duration_max_s=0.2,
                                 foothold_bias_m=0.05, turn_max_rad=0.15),
        # Wide crawl: the slow, training and fast crawl timings and step lengths in one distribution
        # (for training a controller that tracks all of them).
        "wide_crawl": PlanConfig(step_length_min_m=0.0, step_length_max_m=0.30, swing_duration_min_s=0.3,
                                 swing_duration_max_s=0.6, stance_duration_min_s=0.1, stance_duration_max_s=0.5,
                                 foothold_bias_m=0.05, turn_max_rad=0.15),
        # Trot: diagonal pairs, short double support.
        "trot": PlanConfig(gait="trot", step_length_min_m=0.10, step_length_max_m=0.30, swing_duration_min_s=0.3,
                           swing_duration_max_s=0.4, stance_duration_min_s=0.05, stance_duration_max_s=0.15,
                           foothold_bias_m=0.05, turn_max_rad=0.15),
    }


@dataclass
class RewardConfig:
    """Eq. (4) weights (Table II caption) and term shapes (see docs/controller.md)."""

    w_e: float = field(default=2.0, metadata=bounds(0.0, 100.0))
    w_tc: float = field(default=0.1, metadata=bounds(0.0, 100.0))
    w_sw: float = field(default=0.01, metadata=bounds(0.0, 100.0))
    w_sl: float = field(default=0.02, metadata=bounds(0.0, 100.0))
    w_t: float = field(default=0.001, metadata=bounds(0.0, 100.0))
    w_v: float = field(default=0.5, metadata=bounds(0.0, 100.0))
    w_a: float = field(default=0.2, metadata=bounds(0.0, 100.0))
    # Per planned touchdown: matched (shaped by its error) or missed (rewards.py, r_td; not in the paper).
    w_td: float = field(default=10.0, metadata=bounds(0.0, 1000.0))
    # b_k: foot within a vertical cylinder of this radius around its target (paper: 5 cm) ...
    reach_radius_m: float = field(default=0.05, metadata=bounds(0.001, 1.0))
    # ... and at most this far above / below it.
    reach_half_height_m: float = field(default=0.05, metadata=bounds(0.001, 1.0))
    # Constant share of r_e (paid every step alive; see rewards.py for why).
    survival_share: float = field(default=0.5, metadata=bounds(0.0, 1.0))
    # Length scale of the dense foothold term exp(-|e| / sigma).
    foothold_sigma_m: float = field(default=0.15, metadata=bounds(0.001, 2.0))
    # Saturation scale of r_v (m/s and rad/s): quadratic below, bounded by w_v above.
    base_motion_sigma: float = field(default=2.0, metadata=bounds(0.01, 100.0))
    # Slip counts only for feet grounded for at least this many consecutive updates.
    slip_min_contact_updates: int = field(default=2, metadata=bounds(1, 100))
    # Overall factor on the sum (keeps returns O(10) for the critic); 1.0 is the paper's sum.
    scale: float = field(default=0.1, metadata=bounds(1e-4, 100.0))


@dataclass
class TerminationConfig:
    max_tilt_rad: float = field(default=math.pi / 3, metadata=bounds(0.1, math.pi))  # 60 deg


@dataclass
class ResetConfig:
    # Spawn height: the lowest foot of the default stance this far above the ground.
    spawn_clearance_m: float = field(default=0.02, metadata=bounds(0.0, 0.5))
    yaw_range_rad: float = field(default=math.pi, metadata=bounds(0.0, math.pi))
    roll_pitch_range_rad: float = field(default=0.1, metadata=bounds(0.0, 0.5))
    joint_noise_rad: float = field(default=0.1, metadata=bounds(0.0, 1.0))
    # Test-time variations (paper Table III); 0 means the nominal figure.
    base_mass_kg: float = field(default=0.0, metadata=bounds(0.0, 60.0))
    shank_length_m: float = field(default=0.0, metadata=bounds(0.0, 0.6))
    # Touchdowns in the first this many seconds of an episode (the drop onto the
    # initial footholds) are not counted by the tracking metrics.
    metrics_skip_s: float = field(default=0.3, metadata=bounds(0.0, 10.0))


@dataclass
class MetricsConfig:
    """The honest foothold metric (``touchdowns.py``): how a planned touchdown is matched."""

    # A planned touchdown is matched to the foot's first contact within this many seconds of it.
    touchdown_window_s: float = field(default=0.1, metadata=bounds(0.01, 1.0))
    # A matched touchdown is within when its horizontal error is at most this.
    foothold_radius_m: float = field(default=0.05, metadata=bounds(0.001, 1.0))
    # A contact rise is a touchdown only after a flight this long or a lift this high
    # (shorter, lower losses of contact are flicker of a loaded foot).
    min_flight_s: float = field(default=0.02, metadata=bounds(0.0, 1.0))
    min_lift_m: float = field(default=0.01, metadata=bounds(0.0, 0.5))


@dataclass
class ObsScaleConfig:
    lin_vel: float = field(default=1.0, metadata=bounds(0.0, 100.0))
    ang_vel: float = field(default=0.25, metadata=bounds(0.0, 100.0))
    joint_vel: float = field(default=0.05, metadata=bounds(0.0, 100.0))
    foothold_error: float = field(default=2.0, metadata=bounds(0.0, 100.0))
    clip: float = field(default=20.0, metadata=bounds(0.1, 1000.0))


@dataclass
class ControllerEnvConfig:
    """The GC MDP: 100 Hz policy (4 PD steps of 2.5 ms), Eq. (3) obs, Eq. (4) reward."""

    num_envs: int = field(default=64, metadata=bounds(1, 65536))
    terrain: str = "flat_world"
    terrain_seed: int = field(default=0, metadata=bounds(0, 2**31 - 1))
    # Robots spawn in this named region of the terrain ("" = anywhere one can stand).
    spawn_region: str = ""
    episode_length_s: float = field(default=8.0, metadata=bounds(0.1, 600.0))
    # What the actions move (action_base.py): "default_stance" (q* = q_default + action_scale * clip(a),
    # the paper's policy), "model_based" or "planned_base" (q* = that model-based controller's targets
    # + action_scale * clip(a): a residual policy; planned_base needs plans with base poses).
    action_base: str = field(default="default_stance", metadata=bounds(choices=ACTION_BASES))
    # q* = base + action_scale * clip(a, -clip_actions, clip_actions).
    action_scale: float = field(default=0.5, metadata=bounds(0.01, 5.0))
    clip_actions: float = field(default=4.0, metadata=bounds(0.1, 100.0))
    plan: PlanConfig = field(default_factory=PlanConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    reset: ResetConfig = field(default_factory=ResetConfig)
    obs_scale: ObsScaleConfig = field(default_factory=ObsScaleConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    # The physics (table [sim] of a run config): engine, device, PD gains and steps. One policy
    # step holds its targets for ``sim.decimation`` physics steps of ``sim.physics_dt_s`` (the paper:
    # 4 x 2.5 ms, a 100 Hz policy over a 400 Hz PD). Every joint drive is limited to
    # ``sim.effort_limit_nm``: 40 N m here, what ANYmal B's drives give (docs/controller.md).
    sim: SimConfig = field(default_factory=lambda: SimConfig(effort_limit_nm=CONTROLLER_TORQUE_LIMIT_NM))

    def check(self, where: str) -> None:
        if self.sim.device not in ("cpu", "cuda"):
            raise UserInputError(f"{where}.sim.device: {self.sim.device!r} is not allowed; expected 'cpu' or 'cuda'")
        if self.action_base == "planned_base" and self.plan.library_share < 1.0:
            raise UserInputError(f"{where}.action_base: 'planned_base' follows the planner's base poses, which only "
                                 f"plan files hold; expected plan.library_share = 1 with a plan file (got "
                                 f"{self.plan.library_share!r}; --plans FILE --plans-share 1)")

    @property
    def device(self) -> str:
        return self.sim.device

    @property
    def joint_torque_limit_nm(self) -> float:
        return self.sim.effort_limit_nm

    @property
    def policy_dt_s(self) -> float:
        return self.sim.physics_dt_s * self.sim.decimation

    @property
    def max_episode_length(self) -> int:
        return max(1, int(round(self.episode_length_s / self.policy_dt_s)))


def default_config(terrain: str = "flat_world", **overrides) -> ControllerEnvConfig:
    """The default config on ``terrain`` with ``overrides`` (fields or nested tables such as
    plan={"gait": "trot"}, sim={"decimation": 4}), validated like a TOML table."""
    from deepgait_warp.config import from_dict, merge_tables, to_dict

    # Merged into the full defaults, so that a partial table (e.g. [sim] kp only) keeps the other
    # defaults of this config, such as the 40 N m drive limit, not those of the table's class.
    data = merge_tables(to_dict(ControllerEnvConfig()), {"terrain": terrain})
    return from_dict(ControllerEnvConfig, merge_tables(data, overrides), where="controller")


def with_device(cfg: ControllerEnvConfig, device: str) -> ControllerEnvConfig:
    """``cfg`` on ``device``; an engine that cannot run there (MuJoCo C off the CPU) becomes that
    device's default engine (``sim.backends.default_backend``: Newton on CUDA)."""
    import dataclasses

    from deepgait_warp.sim.backends import CPU_ONLY_BACKENDS, default_backend

    engine = cfg.sim.backend
    if device != "cpu" and engine in CPU_ONLY_BACKENDS:
        engine = default_backend(device)
    return dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, device=device, backend=engine))


def with_torque_limit(cfg: ControllerEnvConfig, limit_nm: float) -> ControllerEnvConfig:
    import dataclasses

    return dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, effort_limit_nm=float(limit_nm)))
