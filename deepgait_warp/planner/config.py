"""Default configuration of the gait-planner environment (one dataclass tree, TOML-loadable).

Every range below is inclusive and documented in ``docs/planner.md``. Load overrides with
``deepgait_warp.config.from_dict(PlannerEnvConfig, data, where="planner")``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from deepgait_warp.config import bounds
from deepgait_warp.errors import UserInputError
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.robot.reach import STANCE_NAMES
from deepgait_warp.terrain.scenario import scenario_names


def _check_range(where: str, name: str, rng: tuple[float, float]) -> None:
    if not rng[0] < rng[1]:
        raise UserInputError(f"{where}.{name}: lower bound {rng[0]} must be below upper bound {rng[1]}; expected [low, high]")


@dataclass
class ActionConfig:
    """How the 24 action numbers (26 with two-contact phases) decode into the proposed next support phase."""

    # Contact configurations: 4 feet or one of the four 3-feet ones; two 2-feet (trot) pairs optional.
    allow_two_contact: bool = False
    # A 3 -> 3 proposal with a different swing foot (one foot lands as another lifts) leaves two
    # common feet at the switch, which the LP almost never accepts; when False it is decoded as
    # 3 -> 4 (the swinging foot lands), so every configuration choice has a feasible reading.
    allow_three_to_three: bool = False
    # Touch-down foot placement: step from the foot's last position, in the current base yaw frame.
    foot_step_x_range_m: tuple[float, float] = field(default=(-0.1, 0.3), metadata=bounds(-1.0, 1.0))
    foot_step_y_range_m: tuple[float, float] = field(default=(-0.1, 0.1), metadata=bounds(-1.0, 1.0))
    # Base xy: offset from the centroid of the proposed stance feet, in the new base yaw frame.
    base_offset_x_range_m: tuple[float, float] = field(default=(-0.08, 0.08), metadata=bounds(-1.0, 1.0))
    base_offset_y_range_m: tuple[float, float] = field(default=(-0.06, 0.06), metadata=bounds(-1.0, 1.0))
    # Change of base yaw.
    base_dyaw_range_rad: tuple[float, float] = field(default=(-0.3, 0.3), metadata=bounds(-math.pi, math.pi))
    # Base height: offset from the middle of the stance feet's reach range in z (0.43 m above flat ground).
    base_height_range_m: tuple[float, float] = field(default=(-0.06, 0.06), metadata=bounds(-0.3, 0.3))
    # Roll and pitch: ±roll_pitch_max_rad about the mean slope of the ground under the proposal's
    # feet ("ground": the legs' boxes, which turn with the base, stay level with the ground, on
    # stairs too; support.ground_tilt), or about a level base ("level"). Each shipped planner's
    # metadata names its own (docs/results.md, "Stairs in the LP").
    roll_pitch_max_rad: float = field(default=0.1, metadata=bounds(0.0, 0.5))
    attitude_reference: str = field(default="ground", metadata=bounds(choices=("ground", "level")))
    # The feet whose reach boxes bound the neutral base: "both_phases" (the current and proposed
    # stance feet: a lifting foot carries the base until it lifts, so the proposed base must lie in
    # its reach too) or "stance" (the proposed stance only, the planners shipped before 18 Dec 2026).
    neutral_base_reach: str = field(default="both_phases", metadata=bounds(choices=("both_phases", "stance")))
    # The base of a three-foot phase is moved (straight towards the point of the legs' reach box
    # deepest inside the support triangle) until it lies at least this far inside the triangle, or
    # as deep as that point where it is less; 0: the base stays where the offset puts it. The LP
    # accepts bases at a triangle's edge that a quasi-statically balancing controller tips over
    # (docs/deployment.md, "Support margin"). A policy whose metadata lacks the field decodes
    # without it (planner/evaluate.py: LEGACY_DECODING).
    three_foot_margin_m: float = field(default=0.06, metadata=bounds(0.0, 0.2))
    # A landing foothold within ``foothold_edge_radius_m`` of an edge (its ring not flat to 1 cm)
    # moves up to this far to the nearest flat point of the same level (planner/footholds.py); 0: off.
    foothold_edge_shift_m: float = field(default=0.0, metadata=bounds(0.0, 0.2))
    foothold_edge_radius_m: float = field(default=0.05, metadata=bounds(0.01, 0.2))
    # Base velocity at the phase instant, in the new base yaw frame.
    velocity_x_range_m_s: tuple[float, float] = field(default=(-0.4, 0.4), metadata=bounds(-3.0, 3.0))
    velocity_y_range_m_s: tuple[float, float] = field(default=(-0.25, 0.25), metadata=bounds(-3.0, 3.0))
    velocity_z_range_m_s: tuple[float, float] = field(default=(-0.15, 0.15), metadata=bounds(-3.0, 3.0))
    # Timing variables of the proposed phase.
    t_elapsed_range_s: tuple[float, float] = field(default=(0.2, 1.0), metadata=bounds(0.05, 5.0))
    t_switch_range_s: tuple[float, float] = field(default=(0.2, 1.0), metadata=bounds(0.05, 5.0))

    def check(self, where: str) -> None:
        for name in ("foot_step_x_range_m", "foot_step_y_range_m", "base_offset_x_range_m",
                     "base_offset_y_range_m", "base_dyaw_range_rad", "base_height_range_m",
                     "velocity_x_range_m_s", "velocity_y_range_m_s", "velocity_z_range_m_s",
                     "t_elapsed_range_s", "t_switch_range_s"):
            _check_range(where, name, getattr(self, name))


@dataclass
class RewardConfig:
    """Weights of the reward terms (all non-negative; the sign is in the formula, see docs/planner.md)."""

    progress: float = field(default=8.0, metadata=bounds(0.0, 100.0))          # per metre closer to the goal
    success: float = field(default=10.0, metadata=bounds(0.0, 1000.0))         # once, on reaching the goal
    infeasible: float = field(default=5.0, metadata=bounds(0.0, 1000.0))       # once, on an infeasible proposal
    solver_failed: float = field(default=5.0, metadata=bounds(0.0, 1000.0))    # once, on a solver failure
    foothold_edge: float = field(default=10.0, metadata=bounds(0.0, 1000.0))   # per metre of height spread under a landing foot
    foothold_gap: float = field(default=2.0, metadata=bounds(0.0, 1000.0))     # per landing foot over a gap
    heading: float = field(default=0.05, metadata=bounds(0.0, 100.0))          # per rad of base yaw away from the goal
    time: float = field(default=0.05, metadata=bounds(0.0, 100.0))             # per second of proposed phase time
    alive: float = field(default=0.0, metadata=bounds(-10.0, 10.0))            # per phase (a constant; 0 by default)
    # Foothold quality probe: heights on a ring of this radius around the foot, compared to its centre.
    ring_radius_m: float = field(default=0.05, metadata=bounds(0.0, 0.3))
    edge_tolerance_m: float = field(default=0.01, metadata=bounds(0.0, 0.5))


@dataclass
class EpisodeConfig:
    """Initial states, goals and episode ends (paper Sec. IV.B)."""

    max_phases: int = field(default=50, metadata=bounds(1, 10000))
    success_radius_m: float = field(default=0.5, metadata=bounds(0.01, 10.0))
    goal_distance_range_m: tuple[float, float] = field(default=(1.0, 2.0), metadata=bounds(0.0, 100.0))
    attitude_bounds_rad: tuple[float, float, float] = field(default=(0.1, 0.1, math.pi / 4), metadata=bounds(0.0, math.pi))
    foot_box_m: float = field(default=0.1, metadata=bounds(0.0, 0.5))
    # Stance the start feet are drawn around (± foot_box_m / 2), base frame: "hfe", the points
    # under the HFE joints, on which the shipped planners were trained; "default", the robot's
    # default stance (robot/kinematics.py), 9 cm wider and 11 cm longer, the controller's;
    # "reach", the centres of the legs' reach boxes (docs/planner.md, "Episodes").
    start_stance: str = field(default="hfe", metadata=bounds(choices=STANCE_NAMES))
    nominal_base_height_m: float = field(default=0.47, metadata=bounds(0.2, 0.8))
    # A foot whose ground lies this far below the base's ground is over a gap.
    gap_depth_m: float = field(default=0.2, metadata=bounds(0.01, 5.0))
    # Regions (names in Terrain.regions) to draw starts and goals from; "" means anywhere.
    start_region: str = ""
    goal_region: str = ""
    # With "x" or "y": the goal must lie further along that world axis than the start.
    course_axis: str = field(default="", metadata=bounds(choices=("", "x", "y")))
    # Standing poses drawn once per environment object, from which starts and goals are picked.
    pose_pool_size: int = field(default=8192, metadata=bounds(16, 1_000_000))
    # Training curriculum: this share of starts comes from the named regions (comma-separated
    # Terrain.regions names, e.g. "gaps,stepping_stones"), the rest as above. Evaluation
    # (eval planner, the ESR) always draws with share 0, i.e. as the paper does.
    focus_regions: str = ""
    focus_share: float = field(default=0.0, metadata=bounds(0.0, 1.0))
    # Training on crossings: this share of episodes starts on the approach of one of ``sections``
    # (comma-separated names of planner/sections.py, or "all") with its goal beyond it, as the
    # section evaluation draws them; the rest as above. Evaluation always draws with share 0.
    section_share: float = field(default=0.0, metadata=bounds(0.0, 1.0))
    sections: str = "all"

    def check(self, where: str) -> None:
        _check_range(where, "goal_distance_range_m", self.goal_distance_range_m)
        if self.section_share > 0.0 and not self.sections.strip():
            raise UserInputError(f"{where}.section_share: {self.section_share!r} needs {where}.sections; "
                                 "expected section names (e.g. \"gaps,stairs_up\"), \"all\", or section_share = 0")
        if self.focus_share > 0.0 and not self.focus_regions.strip():
            raise UserInputError(f"{where}.focus_share: {self.focus_share!r} needs {where}.focus_regions; "
                                 "expected region names (e.g. \"gaps,stepping_stones\") or focus_share = 0")


@dataclass
class PlannerEnvConfig:
    """The gait-planner MDP (paper Sec. III.A): state = support phase + goal + terrain."""

    terrain: str = field(default="flat_world", metadata=bounds(choices=scenario_names()))
    num_envs: int = field(default=256, metadata=bounds(1, 1_000_000))
    seed: int = field(default=0, metadata=bounds(0, 2**31 - 1))          # starts, goals, initial states
    terrain_seed: int = field(default=0, metadata=bounds(0, 2**31 - 1))  # the terrain layout
    # A scenario .toml of the same kind as ``terrain`` (a terrain variant, e.g. terrains/variants/);
    # empty: the scenario ``terrain`` itself.
    terrain_file: str = ""
    device: str = "cpu"
    friction: float = field(default=0.7, metadata=bounds(0.05, 2.0))
    # "lp": the CROC-style LP of deepgait_warp.feasibility; "static": a quasi-static stand-in (planner/static_check.py).
    feasibility: str = field(default="lp", metadata=bounds(choices=("lp", "static")))
    # The LP's settings (table [lp]); evaluation always measures with the defaults (sound, continuous).
    lp: FeasibilityConfig = field(default_factory=FeasibilityConfig)
    heightmap_clip_m: float = field(default=1.0, metadata=bounds(0.1, 10.0))
    goal_distance_clip_m: float = field(default=5.0, metadata=bounds(0.1, 100.0))
    action: ActionConfig = field(default_factory=ActionConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)


# Per-terrain defaults applied by ``default_config(terrain)`` (starts and goals as in the paper);
# a terrain not named here takes the plain defaults.
TERRAIN_DEFAULTS: dict[str, dict] = {
    # A course along +x: goals further along it than the start.
    "temple_ascent": {"episode": {"course_axis": "x"}},
}


def default_config(terrain: str = "flat_world", **overrides) -> PlannerEnvConfig:
    """The default config for ``terrain`` with ``overrides`` (e.g. num_envs=64, or nested tables such as
    episode={"focus_share": 0.5}, merged key by key into the terrain's defaults)."""
    from deepgait_warp.config import from_dict, merge_tables

    data = merge_tables({"terrain": terrain}, TERRAIN_DEFAULTS.get(terrain, {}))
    return from_dict(PlannerEnvConfig, merge_tables(data, overrides), where="planner")


def load_env_terrain(cfg: PlannerEnvConfig):
    """The terrain of a planner config: ``terrain_file`` (checked to be of the kind of ``terrain``) or
    the scenario ``terrain``, laid out with ``terrain_seed``."""
    from deepgait_warp.terrain import load_terrain
    from deepgait_warp.terrain.scenario import load_scenario

    if not cfg.terrain_file:
        return load_terrain(cfg.terrain, cfg.terrain_seed)
    kind, expected = load_scenario(cfg.terrain_file).kind, load_scenario(cfg.terrain).kind
    if kind != expected:
        raise UserInputError(f"terrain_file: {cfg.terrain_file!r} is a {kind} scenario; expected a "
                             f"{expected} one (a variant of {cfg.terrain!r})")
    return load_terrain(cfg.terrain_file, cfg.terrain_seed)
