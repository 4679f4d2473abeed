"""A model-based gait controller: swing curves and a shifting base frame through the leg IK.

It tracks the same phase plans as a learned controller and drives the same joint PD, so it is
both a baseline for the learned Gait Controller and a controller of its own
(``--controller model_based``). Per policy step, for every robot at once:

- **desired base frame**: for each plan phase p, a support point: the mean of the target
  footholds of the feet in contact in both p and p+1 (the support the robot keeps while the
  next foot moves), pulled from the centre of all four targets towards it by
  ``support_shift``; the desired base xy moves from phase p-1's point to phase p's over
  phase p (smoothstep in its phase variable), its yaw follows the line from the hind to the
  front feet, its height the mean foothold height plus the default stance's base height;
- **stance feet** (target contact closed) are held at their anchor (where the foot touched
  down, or the planned foothold until it has) expressed in the *desired* base frame, so that
  the leg joints move the base; a leg that has just become a stance leg is blended from the
  measured into the desired frame over ``stance_blend_s``, so that its target does not jump;
- **swing feet** follow a lift-apex-touchdown curve from where they lifted off to their
  target foothold over the swing's planned interval (``swing_curve``: smoothstep horizontally,
  done by ``swing_horizontal_share`` of the swing so that the foot clears a step's edge before it
  lowers, ``swing_bump`` of ``clearance_m`` plus half the height difference vertically),
  expressed in the *measured* base frame, so that the foot follows its curve in the world
  whatever the base does (with ``early_touchdown_from_swing_share`` < 1, a foot that touches
  the ground late in its swing is held where it touched until its stance begins, rather than
  driven on through what it landed on; off by default);
- joint targets from the batched inverse kinematics (``robot/kinematics.py``), returned as the
  environment's actions ``(q* - q_default) / action_scale``.

It reads the plan and the robot's measured base pose and contacts from the environment (a
privileged view a policy does not get); it has no state but the anchors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from deepgait_warp.config import bounds
from deepgait_warp.frames import rpy_to_matrix, world_to_base
from deepgait_warp.robot.kinematics import inverse_kinematics


@dataclass
class ModelBasedConfig:
    # Share of the way from the four targets' centre to the kept support's centre (0: no shift).
    support_shift: float = field(default=0.4, metadata=bounds(0.0, 1.0))
    # Swing-foot apex above the higher of its lift-off and touchdown points.
    clearance_m: float = field(default=0.08, metadata=bounds(0.0, 0.4))
    # Stance and landing targets this far below the foothold (keeps the foot pressed on the ground).
    press_m: float = field(default=0.01, metadata=bounds(0.0, 0.1))
    # The swing target sinks by press_m from this share of the swing on (0: over the whole swing,
    # along its horizontal progress); later starts land the foot closer to the planned instant.
    press_from_swing_share: float = field(default=0.0, metadata=bounds(0.0, 0.99))
    # Desired base height above the default stance's (positive: straighter legs, less knee torque).
    base_height_offset_m: float = field(default=0.0, metadata=bounds(-0.15, 0.15))
    # Roll and pitch of the desired base frame: level (1) or the measured ones (0).
    attitude_correction: float = field(default=0.5, metadata=bounds(0.0, 1.0))
    # A new stance leg moves from the measured to the desired base frame over this time.
    stance_blend_s: float = field(default=0.2, metadata=bounds(0.0, 2.0))
    # A swing foot that touches the ground from this share of its swing on is held where it touched
    # (pressed by press_m) until its stance begins, instead of being driven on towards the planned
    # foothold through whatever it landed on (a step's edge); 1 turns it off.
    early_touchdown_from_swing_share: float = field(default=1.0, metadata=bounds(0.0, 1.0))
    # The swing foot reaches its target's xy by this share of the swing and then only descends, so
    # that it clears a step's edge before it lowers onto the tread below (1: over the whole swing).
    swing_horizontal_share: float = field(default=1.0, metadata=bounds(0.3, 1.0))
    # Vertical profile of a swing (swing_curve): "bump" (apex early, soft landing) or "box" (up to
    # clearance_m above the higher end in the first 1 - swing_horizontal_share of the swing, level
    # while the foot moves, straight down to the foothold after swing_horizontal_share).
    swing_profile: str = field(default="bump", metadata=bounds(choices=("bump", "box")))
    # The per-step math as one Warp kernel (model_based_kernel.py) or as the torch reference below
    # (the same formulas; a test holds them together).
    implementation: str = field(default="warp", metadata=bounds(choices=("warp", "torch")))


def smoothstep(s: torch.Tensor) -> torch.Tensor:
    s = s.clamp(0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def swing_bump(s: torch.Tensor) -> torch.Tensor:
    """Swing height profile in [0, 1] over swing progress s: 27/4 s (1-s)^2, a quick lift (slope
    6.75 at lift-off), its apex at s = 1/3 and a soft landing (zero slope at touchdown)."""
    s = s.clamp(0.0, 1.0)
    return 6.75 * s * (1.0 - s) * (1.0 - s)


def swing_curve(liftoff: torch.Tensor, landing: torch.Tensor, s: torch.Tensor, cfg: ModelBasedConfig) -> torch.Tensor:
    """World points (N, 4, 3) of swing curves from ``liftoff`` to ``landing`` (N, 4, 3) at swing
    progress ``s`` (N, 4) in [0, 1]: xy along a smoothstep that ends at ``swing_horizontal_share``
    of the swing; z by ``swing_profile``: "bump", from the lift-off to the landing height along a
    smoothstep over the whole swing plus ``swing_bump`` of ``clearance_m`` and half the height
    difference; "box", up, across and down (``ModelBasedConfig``); both sinking by ``press_m`` from
    ``press_from_swing_share`` on."""
    share = cfg.swing_horizontal_share
    xy = liftoff[..., :2] + (landing - liftoff)[..., :2] * smoothstep(s / share).unsqueeze(-1)
    z0, z1 = liftoff[..., 2], landing[..., 2]
    sink = smoothstep((s - cfg.press_from_swing_share) / (1.0 - cfg.press_from_swing_share))
    if cfg.swing_profile == "box" and share < 1.0:
        top = torch.maximum(z0, z1) + cfg.clearance_m
        rise = 1.0 - smoothstep(s / (1.0 - share))
        drop = smoothstep((s - share) / (1.0 - share))
        z = top - (top - z0) * rise - (top - z1) * drop
    else:
        z = z0 + (z1 - z0) * smoothstep(s) + (cfg.clearance_m + 0.5 * (z1 - z0).abs()) * swing_bump(s)
    return torch.cat([xy, (z - cfg.press_m * sink).unsqueeze(-1)], -1)


def _in_frame(points_w: torch.Tensor, rot: torch.Tensor, origin: torch.Tensor) -> torch.Tensor:
    """World points (N, 4, 3) in the frame (rot (N, 3, 3) base -> world, origin (N, 3))."""
    return world_to_base(rot, points_w - origin.unsqueeze(1))


def _gather_phase(x: torch.Tensor, phase: torch.Tensor) -> torch.Tensor:
    """x (N, P, 4, ...) at per-(robot, foot) phase indices (N, 4) -> (N, 4, ...)."""
    idx = phase.view(*phase.shape, *([1] * (x.dim() - 3)))
    idx = idx.unsqueeze(1).expand(x.shape[0], 1, 4, *x.shape[3:])
    return torch.gather(x, 1, idx).squeeze(1)


def support_points(plan, shift: float, phase: torch.Tensor | None = None
                   ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The desired base xy (N, K, 2), yaw (N, K) and mean target-foothold z (N, K) of the plan
    phases ``phase`` (N, K) of every robot (None: every phase, K = P)."""
    targets, contacts = plan.targets, plan.contacts
    if phase is None:
        following = torch.cat([contacts[:, 1:], contacts[:, -1:]], dim=1)
    else:
        rows = torch.arange(plan.num_envs, device=phase.device).unsqueeze(1)
        following = contacts[rows, (phase + 1).clamp(max=plan.num_phases - 1)]
        targets, contacts = targets[rows, phase], contacts[rows, phase]
    kept = contacts & following                                                   # closed in p and p+1
    kept = torch.where(kept.sum(-1, keepdim=True) >= 2, kept, torch.ones_like(kept))
    w = kept.float().unsqueeze(-1)
    support = (targets[..., :2] * w).sum(2) / w.sum(2)
    centre = targets[..., :2].mean(2)
    xy = centre + shift * (support - centre)
    front, hind = targets[:, :, :2, :2].mean(2), targets[:, :, 2:, :2].mean(2)
    axis = front - hind
    yaw = torch.atan2(axis[..., 1], axis[..., 0])
    return xy, yaw, targets[..., 2].mean(2)


class ModelBasedController:
    """Bound to one ``ControllerEnv`` (``for_env``); called like a policy (the observation is unused)."""

    def __init__(self, cfg: ModelBasedConfig | None = None):
        self.cfg = cfg or ModelBasedConfig()
        self.env = None
        self._kernel = None

    def for_env(self, env) -> "ModelBasedController":
        bound = type(self)(self.cfg)
        bound.env = env
        n = env.num_envs
        bound.anchor = torch.zeros(n, 4, 3, device=env.device)
        bound.anchored = torch.zeros(n, 4, dtype=torch.bool, device=env.device)
        bound.liftoff = torch.zeros(n, 4, 3, device=env.device)
        bound.lifted_from_anchor = torch.zeros(n, 4, dtype=torch.bool, device=env.device)
        bound.closed_before = torch.ones(n, 4, dtype=torch.bool, device=env.device)
        bound.landed_early = torch.zeros(n, 4, dtype=torch.bool, device=env.device)
        bound.early_point = torch.zeros(n, 4, 3, device=env.device)
        bound.base_height_m = float(-env._stance_feet_b[:, 2].mean())
        shank = env.cfg.reset.shank_length_m
        bound.shank_length_m = shank if shank else None
        return bound

    def joint_targets(self) -> torch.Tensor:
        """q* (N, 12) for the environment's current state, plan and clocks."""
        if self.cfg.implementation == "warp":
            if self._kernel is None:
                from deepgait_warp.controller.model_based_kernel import ModelBasedKernel

                self._kernel = ModelBasedKernel(self)
            return self._kernel.joint_targets().clone()
        return self.joint_targets_reference()

    def joint_targets_reference(self) -> torch.Tensor:
        """``joint_targets`` by the torch reference (module doc)."""
        env, cfg = self.env, self.cfg
        plan, state = env.plan, env.state
        n, p = plan.num_envs, plan.num_phases
        rows = torch.arange(n, device=env.device)
        t = env.time_s + plan.t0
        idx = (plan.phase_end <= t.unsqueeze(1)).sum(1).clamp(max=p - 1)
        start = plan.phase_end - plan.durations
        eta = ((t - start[rows, idx]) / plan.durations[rows, idx].clamp(min=1e-6)).clamp(0.0, 1.0)
        closed = plan.contacts[rows, idx]                                                # (N, 4)
        swing_t0, swing_t1, stance_t0, last_closed = self._intervals(plan, rows, idx)
        liftoff = self._update_anchors(plan, rows, idx, closed, last_closed)
        base_d, rot_d = self._desired_base(plan, rows, idx, eta)

        # Swing feet: the curve in the world, expressed in the measured base frame.
        landing = plan.targets[rows, idx]                                                # (N, 4, 3)
        s = ((t.unsqueeze(1) - swing_t0) / (swing_t1 - swing_t0).clamp(min=1e-3)).clamp(0.0, 1.0)
        curve = self._hold_early_touchdowns(swing_curve(liftoff, landing, s, cfg), closed, s)
        base, rot = state.base_pos_w, state.base_rot_w
        swing_b = _in_frame(curve, rot, base)

        # Stance feet: their anchors in the desired frame, blended from the measured one when new.
        stance_w = torch.where(self.anchored.unsqueeze(-1), self.anchor, plan.footholds[rows, idx])
        stance_w = stance_w - torch.tensor([0.0, 0.0, cfg.press_m], device=env.device)
        stance_desired = _in_frame(stance_w, rot_d, base_d)
        stance_measured = _in_frame(stance_w, rot, base)
        blend = ((t.unsqueeze(1) - stance_t0) / max(cfg.stance_blend_s, 1e-6)).clamp(0.0, 1.0).unsqueeze(-1)
        stance_b = stance_measured + (stance_desired - stance_measured) * blend

        feet_b = torch.where(closed.unsqueeze(-1), stance_b, swing_b)
        q, _ = inverse_kinematics(feet_b, self.shank_length_m)
        return q.to(torch.float32)

    @staticmethod
    def _intervals(plan, rows: torch.Tensor, idx: torch.Tensor):
        """Per (robot, foot) at the current phase: the swing's start and end (from the end of the
        last closed phase to the start of the next one), the current stance's start (plan time),
        and the index of the last closed phase (-1 if none) (``PhasePlan.foot_timing``)."""
        timing = plan.foot_timing.at(rows, idx)
        return timing.swing_t0, timing.swing_t1, timing.stance_t0, timing.last_closed

    def _hold_early_touchdowns(self, curve: torch.Tensor, closed: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """Swing curves (N, 4, 3) with every foot that touched down early (module doc, config) held
        at its touchdown point; a foot's hold ends when its stance begins or the env restarts."""
        cfg, env = self.cfg, self.env
        fresh = (env.time_s <= 0.0).unsqueeze(1)
        self.landed_early &= ~closed & ~fresh
        if cfg.early_touchdown_from_swing_share >= 1.0:
            return curve
        touch = ~closed & ~self.landed_early & env.state.contacts.bool() & (s >= cfg.early_touchdown_from_swing_share)
        point = env.state.feet_w - torch.tensor([0.0, 0.0, cfg.press_m], device=env.device)
        self.early_point = torch.where(touch.unsqueeze(-1), point, self.early_point)
        self.landed_early |= touch
        return torch.where(self.landed_early.unsqueeze(-1), self.early_point, curve)

    def _update_anchors(self, plan, rows, idx, closed, last_closed) -> torch.Tensor:
        """Stance anchors: where the foot touched down during this stance (else the planned
        foothold is used). Returns each foot's swing start point: the anchor of the stance before
        the swing, or that stance's planned foothold."""
        env, state = self.env, self.env.state
        fresh = (env.time_s <= 0.0).unsqueeze(1)   # a reset robot or a new plan
        lifting = self.closed_before & ~closed & ~fresh
        self.liftoff = torch.where(lifting.unsqueeze(-1), self.anchor, self.liftoff)
        self.lifted_from_anchor = torch.where(lifting, self.anchored, self.lifted_from_anchor & ~fresh)
        liftoff = torch.where(self.lifted_from_anchor.unsqueeze(-1), self.liftoff,
                              _gather_phase(plan.footholds, last_closed.clamp(min=0)))
        self.anchored &= closed & ~fresh
        touch = closed & state.contacts.bool() & ~self.anchored
        self.anchor = torch.where(touch.unsqueeze(-1), state.feet_w, self.anchor)
        self.anchored |= touch
        self.closed_before = closed.clone()
        return liftoff

    def _desired_base(self, plan, rows, idx, eta):
        """The desired base position (N, 3) and rotation (N, 3, 3) (module doc)."""
        base, yaw = self._support_pose(plan, idx, eta)
        return base, self._desired_rotation(yaw, self.env.state.base_rot_w)

    def _support_pose(self, plan, idx, eta):
        """The support-point base position (N, 3) and yaw (N,) rad, moving from phase idx-1's
        support point to phase idx's over phase idx (module doc)."""
        cfg = self.cfg
        sup_xy, sup_yaw, sup_z = support_points(plan, cfg.support_shift, torch.stack([(idx - 1).clamp(min=0), idx], 1))
        e = smoothstep(eta)
        xy = sup_xy[:, 0] + (sup_xy[:, 1] - sup_xy[:, 0]) * e.unsqueeze(1)
        dyaw = torch.remainder(sup_yaw[:, 1] - sup_yaw[:, 0] + torch.pi, 2 * torch.pi) - torch.pi
        yaw = sup_yaw[:, 0] + dyaw * e
        z = sup_z[:, 0] + (sup_z[:, 1] - sup_z[:, 0]) * e + self.base_height_m + cfg.base_height_offset_m
        return torch.cat([xy, z.unsqueeze(1)], 1), yaw

    def _desired_rotation(self, yaw_d: torch.Tensor, rot_w: torch.Tensor,
                          reference_rp: torch.Tensor | None = None) -> torch.Tensor:
        """(N, 3, 3): yaw ``yaw_d``; roll and pitch moved ``attitude_correction`` of the way from
        the measured ones towards ``reference_rp`` (N, 2) rad (default level)."""
        keep = 1.0 - self.cfg.attitude_correction
        measured = torch.stack([torch.atan2(rot_w[:, 2, 1], rot_w[:, 2, 2]),
                                torch.asin((-rot_w[:, 2, 0]).clamp(-1.0, 1.0))], 1)
        reference = torch.zeros_like(measured) if reference_rp is None else reference_rp.to(measured)
        roll_pitch = reference + (measured - reference) * keep
        return rpy_to_matrix(torch.cat([roll_pitch, yaw_d.unsqueeze(1)], 1))

    def __call__(self, obs=None) -> torch.Tensor:
        env = self.env
        if env is None:
            raise RuntimeError("ModelBasedController: bind it to an environment with for_env(env) first")
        q = self.joint_targets()
        return (q - env.default_joint_pos) / env.cfg.action_scale


class ResidualPolicy:
    """A policy trained with ``action_base`` "model_based" or "planned_base" (its actions are
    residuals on that controller's joint targets, ``action_base.py``), run in an environment whose
    actions move the default stance: it returns that environment's actions for
    q* = q_base_controller + action_scale * clip(a). Over the planned-base controller it takes the
    planner's phase bases like that controller (``set_phase_base``)."""

    def __init__(self, policy, action_scale: float, clip_actions: float, action_base: str = "model_based"):
        self.policy, self.action_scale, self.clip_actions = policy, float(action_scale), float(clip_actions)
        self.action_base = action_base
        self.source = getattr(policy, "source", "residual policy")
        self.meta = getattr(policy, "meta", None)
        self.controller = None

    def for_env(self, env) -> "ResidualPolicy":
        from deepgait_warp.controller.action_base import make_base_controller

        bound = ResidualPolicy(self.policy, self.action_scale, self.clip_actions, self.action_base)
        bound.controller = make_base_controller(self.action_base).for_env(env)
        for name in ("set_phase_base", "set_plan_base"):
            if hasattr(bound.controller, name):
                setattr(bound, name, getattr(bound.controller, name))
        return bound

    def __call__(self, obs) -> torch.Tensor:
        ctl = self.controller
        if ctl is None:
            raise RuntimeError("ResidualPolicy: bind it to an environment with for_env(env) first")
        env = ctl.env
        residual = self.policy(obs).clamp(-self.clip_actions, self.clip_actions)
        q = ctl.joint_targets() + self.action_scale * residual
        return (q - env.default_joint_pos) / env.cfg.action_scale


def as_env_controller(policy):
    """``policy`` as a controller for an environment whose actions move the default stance: a
    residual policy (its checkpoint's config names a residual ``action_base``) wrapped in
    ``ResidualPolicy`` with the base and action scale it was trained with; any other policy unchanged."""
    from deepgait_warp.controller.action_base import RESIDUAL_BASES
    from deepgait_warp.learning.run_config import env_table_of

    env_cfg = env_table_of(getattr(policy, "meta", None), "controller")
    base = env_cfg.get("action_base", "default_stance")
    if base not in RESIDUAL_BASES:
        return policy
    return ResidualPolicy(policy, env_cfg["action_scale"], env_cfg["clip_actions"], base)
