"""The model-based controller with the planner's base motion: a plan from the planner comes with
the base position and heading it proposed for each phase (at its reference instant, checked by
the transition LP), so the desired base frame follows them instead of the controller's own
support-point heuristic. In deployment the hierarchy tells it each phase as it writes it
(``set_phase_base``); in training, plan files with base poses (``plan_library.py``) give whole
plans at a reset (``set_plan_base``), so a residual policy (``action_base = "planned_base"``)
learns on the base it is deployed on. Roll and pitch are corrected towards the planned ones
(``follow_planned_attitude``, the default: a planner whose attitude follows the ground pitches the
base with a flight of stairs, and the LP checks the next phase from the attitude the robot
measures, so a level base makes its reach boxes disagree with the plan's); off, towards level
(docs/deployment.md, "Attitude on a flight").

Between the reference instants of consecutive phases the desired base moves along a smoothstep
from one planned pose to the next; after the last planned one it holds it. Its xy is then pulled
``support_weight`` of the way towards the model-based controller's own support point (with
``support_shift`` 1: the centre of the feet that stay on the ground through this phase and the
next): the planner keeps its base only a few centimetres inside a three-foot support triangle,
less than the base tracking error, and robots that followed its base alone tipped over the
triangle's edge during hind-leg swings. Swing and stance feet, the IK and the PD are those of
``controller.model_based``; a swing reaches its foothold's xy by 80 % of its time and then only
descends (``swing_horizontal_share`` 0.8), so that a foot stepping down clears the step's edge
instead of catching it and pushing the robot over. Stance and landing targets lie on the foothold
(``press_m`` 0), not pressed below it: under the hard elliptic friction the pressed stance legs
loaded the front feet on the treads' edges sideways until they rolled off (docs/deployment.md,
"Stance press and support pull on the way down").
"""

from __future__ import annotations

import torch

from deepgait_warp.controller.model_based import ModelBasedConfig, ModelBasedController, smoothstep


class PlannedBaseController(ModelBasedController):
    """``ModelBasedController`` whose desired base follows ``base_w`` (N,P,3) and ``base_euler``
    (N,P,3) (roll, pitch, yaw) reached at plan times ``ref_time_s`` (N,P) (+inf for phases not
    planned yet); the deployment fills them as it writes phases."""

    def __init__(self, cfg: ModelBasedConfig | None = None, support_weight: float = 0.45, lead_s: float = 0.15,
                 follow_planned_attitude: bool = True):
        super().__init__(cfg or ModelBasedConfig(support_shift=1.0, press_from_swing_share=0.9,
                                                 swing_horizontal_share=0.8, press_m=0.0))
        self.support_weight = float(support_weight)
        self.lead_s = float(lead_s)
        self.follow_planned_attitude = bool(follow_planned_attitude)

    def for_env(self, env) -> "PlannedBaseController":
        bound = super().for_env(env)
        bound.support_weight = self.support_weight
        bound.lead_s = self.lead_s
        bound.follow_planned_attitude = self.follow_planned_attitude
        bound._allocate(env.plan.num_phases if env.plan is not None else 1)
        if hasattr(env, "add_plan_base_listener"):   # plans from a file with base poses
            env.add_plan_base_listener(bound)
        return bound

    def _allocate(self, num_phases: int) -> None:
        n, dev = self.env.num_envs, self.env.device
        self.base_w = torch.zeros(n, num_phases, 3, device=dev)
        self.base_euler = torch.zeros(n, num_phases, 3, device=dev)
        self.ref_time_s = torch.full((n, num_phases), float("inf"), device=dev)

    def _match_plan(self) -> None:
        """The env's plan may be replaced by one with another number of phases (the deployment's):
        the per-phase buffers follow it, empty (nothing planned)."""
        p = self.env.plan.num_phases
        if self.ref_time_s.shape[1] != p:
            self._allocate(p)

    def set_phase_base(self, rows: torch.Tensor, slot: torch.Tensor, base_w: torch.Tensor,
                       euler: torch.Tensor, ref_time_s: torch.Tensor) -> None:
        """Phase ``slot`` (M,) of robots ``rows`` (M,): its planned base pose and plan time; later
        phases are cleared (not planned yet)."""
        self._match_plan()
        later = torch.arange(self.ref_time_s.shape[1], device=slot.device).unsqueeze(0) > slot.unsqueeze(1)
        self.ref_time_s[rows] = torch.where(later, torch.full_like(self.ref_time_s[rows], float("inf")),
                                            self.ref_time_s[rows])
        self.base_w[rows, slot] = base_w.float()
        self.base_euler[rows, slot] = euler.float()
        self.ref_time_s[rows, slot] = ref_time_s.float()

    def set_plan_base(self, rows: torch.Tensor, base_w: torch.Tensor, euler: torch.Tensor,
                      ref_time_s: torch.Tensor) -> None:
        """Every phase of robots ``rows`` (M,) at once: base poses (M, P, 3), (M, P, 3) and plan
        times (M, P) (+inf: not planned), P the env plan's phases."""
        self._match_plan()
        self.base_w[rows] = base_w.float()
        self.base_euler[rows] = euler.float()
        self.ref_time_s[rows] = ref_time_s.float()

    def _desired_base(self, plan, rows, idx, eta):
        self._match_plan()
        t = self.env.time_s + plan.t0 + self.lead_s
        p = self.ref_time_s.shape[1]
        nxt = (self.ref_time_s <= t.unsqueeze(1)).sum(1).clamp(1, p - 1)            # first pose ahead
        last = torch.isinf(self.ref_time_s[rows, nxt])                                # none planned yet: hold
        prev = nxt - 1
        t0, t1 = self.ref_time_s[rows, prev], self.ref_time_s[rows, nxt]
        s = smoothstep(torch.where(last, torch.zeros_like(t), (t - t0) / (t1 - t0).clamp(min=1e-3)))
        a, b = self.base_w[rows, prev], torch.where(last.unsqueeze(1), self.base_w[rows, prev], self.base_w[rows, nxt])
        ea = self.base_euler[rows, prev]
        eb = torch.where(last.unsqueeze(1), ea, self.base_euler[rows, nxt])
        ya, yb = ea[:, 2], eb[:, 2]
        dyaw = torch.remainder(yb - ya + torch.pi, 2 * torch.pi) - torch.pi
        roll_pitch = ea[:, :2] + (eb[:, :2] - ea[:, :2]) * s.unsqueeze(1)
        base = a + (b - a) * s.unsqueeze(1)
        base[:, 2] += self.cfg.base_height_offset_m
        if self.support_weight > 0.0:
            support, _ = self._support_pose(plan, idx, eta)
            base[:, :2] += self.support_weight * (support[:, :2] - base[:, :2])
        reference = roll_pitch if self.follow_planned_attitude else None
        return base, self._desired_rotation(ya + dyaw * s, self.env.state.base_rot_w, reference)
