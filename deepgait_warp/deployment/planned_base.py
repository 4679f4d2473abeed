"""The model-based controller with the planner's base motion: in deployment the plan comes with
the base position and heading the planner proposed for each phase (at its reference instant,
checked by the transition LP), so the desired base frame follows them instead of the
controller's own support-point heuristic. Roll and pitch are corrected towards level by default;
``follow_planned_attitude`` corrects them towards the planned ones instead (on stairs the planner
tilts the base with the flight), which cost Random-Stairs' steps up 72 -> 31 % ESR in physics
(docs/results.md, "Stairs in the LP").

Between the reference instants of consecutive phases the desired base moves along a smoothstep
from one planned pose to the next; after the last planned one it holds it. Its xy is then pulled
``support_weight`` of the way towards the model-based controller's own support point (with
``support_shift`` 1: the centre of the feet that stay on the ground through this phase and the
next): the planner keeps its base only a few centimetres inside a three-foot support triangle,
less than the base tracking error, and robots that followed its base alone tipped over the
triangle's edge during hind-leg swings. Swing and stance feet, the IK and the PD are those of
``controller.model_based``.
"""

from __future__ import annotations

import torch

from deepgait_warp.controller.model_based import ModelBasedConfig, ModelBasedController, smoothstep


class PlannedBaseController(ModelBasedController):
    """``ModelBasedController`` whose desired base follows ``base_w`` (N,P,3) and ``base_euler``
    (N,P,3) (roll, pitch, yaw) reached at plan times ``ref_time_s`` (N,P) (+inf for phases not
    planned yet); the deployment fills them as it writes phases."""

    def __init__(self, cfg: ModelBasedConfig | None = None, support_weight: float = 0.3, lead_s: float = 0.15,
                 follow_planned_attitude: bool = False):
        super().__init__(cfg or ModelBasedConfig(support_shift=1.0, press_from_swing_share=0.9))
        self.support_weight = float(support_weight)
        self.lead_s = float(lead_s)
        self.follow_planned_attitude = bool(follow_planned_attitude)

    def for_env(self, env) -> "PlannedBaseController":
        bound = super().for_env(env)
        bound.support_weight = self.support_weight
        bound.lead_s = self.lead_s
        bound.follow_planned_attitude = self.follow_planned_attitude
        n, p, dev = env.num_envs, env.plan.num_phases, env.device
        bound.base_w = torch.zeros(n, p, 3, device=dev)
        bound.base_euler = torch.zeros(n, p, 3, device=dev)
        bound.ref_time_s = torch.full((n, p), float("inf"), device=dev)
        return bound

    def set_phase_base(self, rows: torch.Tensor, slot: torch.Tensor, base_w: torch.Tensor,
                       euler: torch.Tensor, ref_time_s: torch.Tensor) -> None:
        """Phase ``slot`` (M,) of robots ``rows`` (M,): its planned base pose and plan time; later
        phases are cleared (not planned yet)."""
        later = torch.arange(self.ref_time_s.shape[1], device=slot.device).unsqueeze(0) > slot.unsqueeze(1)
        self.ref_time_s[rows] = torch.where(later, torch.full_like(self.ref_time_s[rows], float("inf")),
                                            self.ref_time_s[rows])
        self.base_w[rows, slot] = base_w.float()
        self.base_euler[rows, slot] = euler.float()
        self.ref_time_s[rows, slot] = ref_time_s.float()

    def _desired_base(self, plan, rows, idx, eta):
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
            support, _ = super()._desired_base(plan, rows, idx, eta)
            base[:, :2] += self.support_weight * (support[:, :2] - base[:, :2])
        reference = roll_pitch if self.follow_planned_attitude else None
        return base, self._desired_rotation(ya + dyaw * s, self.env.state.base_rot_w, reference)
