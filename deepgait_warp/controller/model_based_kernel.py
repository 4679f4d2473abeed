"""The model-based controller's per-step math in one Warp kernel (one thread per robot).

``model_based.py`` (and ``planned_base.py``) stay the readable reference: the kernel computes the
same formulas (phase lookup, swing and stance intervals, anchors, desired base, swing curves,
stance blending, leg IK) and updates the same per-foot state in place; a test checks both against
each other on walking robots. Why two versions: the torch reference is ~250 small tensor ops per
control step, which on a CPU cost about as much as the physics step of 64 robots; the kernel costs
one launch (docs/benchmarks.md, "Deployment: the controller in one kernel").

Arrays are float32 except the per-foot flags (bool); (N, 4, 3) quantities are passed as (N, 12)
rows (LF RF LH RH x y z), per-phase ones as (N, P * width) rows.
"""

from __future__ import annotations

import math

import torch
import warp as wp

from deepgait_warp.controller.step_kernels import _contact, _rot, _vec
from deepgait_warp.robot.kinematics import _origins, _shank_vectors
from deepgait_warp.sim.state_kernel import S_BASE_POS, S_FEET
from deepgait_warp.warp_launch import RecordedLaunch

TWO_PI = wp.constant(2.0 * math.pi)
PI = wp.constant(math.pi)


@wp.func
def _smoothstep(s: float):
    s = wp.clamp(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


@wp.func
def _bump(s: float):
    s = wp.clamp(s, 0.0, 1.0)
    return 6.75 * s * (1.0 - s) * (1.0 - s)


@wp.func
def _wrap(a: float):
    x = a + PI
    return x - wp.floor(x / TWO_PI) * TWO_PI - PI


@wp.func
def _rpy_matrix(r: float, p: float, y: float):
    cr = wp.cos(r)
    sr = wp.sin(r)
    cp = wp.cos(p)
    sp = wp.sin(p)
    cy = wp.cos(y)
    sy = wp.sin(y)
    return wp.mat33(cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
                    sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
                    -sp, cp * sr, cp * cr)


@wp.func
def _row3(a: wp.array2d(dtype=wp.float32), i: int, j: int):
    return wp.vec3(a[i, 3 * j], a[i, 3 * j + 1], a[i, 3 * j + 2])


@wp.func
def _support(targets: wp.array2d(dtype=wp.float32), contacts: wp.array2d(dtype=wp.bool), i: int, q: int,
             num_phases: int, shift: float):
    """Phase q's support point (model_based.support_points): (x, y, yaw, mean z)."""
    nxt = wp.min(q + 1, num_phases - 1)
    kept_count = int(0)
    for k in range(4):
        if contacts[i, 4 * q + k] and contacts[i, 4 * nxt + k]:
            kept_count += 1
    sx = float(0.0)
    sy = float(0.0)
    w_sum = float(0.0)
    cx = float(0.0)
    cy = float(0.0)
    z = float(0.0)
    for k in range(4):
        p = _row3(targets, i, 4 * q + k)
        w = float(1.0)
        if kept_count >= 2 and not (contacts[i, 4 * q + k] and contacts[i, 4 * nxt + k]):
            w = 0.0
        sx += p[0] * w
        sy += p[1] * w
        w_sum += w
        cx += p[0]
        cy += p[1]
        z += p[2]
    cx = cx / 4.0
    cy = cy / 4.0
    lf = _row3(targets, i, 4 * q)
    rf = _row3(targets, i, 4 * q + 1)
    lh = _row3(targets, i, 4 * q + 2)
    rh = _row3(targets, i, 4 * q + 3)
    ax = (lf[0] + rf[0]) / 2.0 - (lh[0] + rh[0]) / 2.0
    ay = (lf[1] + rf[1]) / 2.0 - (lh[1] + rh[1]) / 2.0
    return wp.vec4(cx + shift * (sx / w_sum - cx), cy + shift * (sy / w_sum - cy), wp.atan2(ay, ax), z / 4.0)


@wp.func
def _leg_ik(p: wp.vec3, o_haa: wp.vec3, o_hfe: wp.vec3, o_kfe: wp.vec3, s: wp.vec3):
    """Joint angles (HAA, HFE, KFE) of one leg placing its foot at ``p`` (base frame), "X" knees
    (robot/kinematics.inverse_kinematics)."""
    r_hip = p - o_haa
    dy = o_hfe[1] + o_kfe[1] + s[1]
    py = r_hip[1]
    pz = r_hip[2]
    r = wp.max(wp.sqrt(py * py + pz * pz), 1e-9)
    phi = wp.atan2(pz, py)
    alpha = wp.acos(wp.clamp(dy / r, -1.0, 1.0))
    c0 = phi + alpha
    c1 = phi - alpha
    z0 = -wp.sin(c0) * py + wp.cos(c0) * pz
    z1 = -wp.sin(c1) * py + wp.cos(c1) * pz
    q_haa = _wrap(wp.where(z1 < z0, c1, c0))
    ca = wp.cos(-q_haa)
    sa = wp.sin(-q_haa)
    ph = wp.vec3(r_hip[0], ca * r_hip[1] - sa * r_hip[2], sa * r_hip[1] + ca * r_hip[2]) - o_hfe
    X = ph[0]
    Z = ph[2]
    lt = -o_kfe[2]
    sxk = s[0]
    szk = s[2]
    ls = wp.sqrt(sxk * sxk + szk * szk)
    gamma = wp.atan2(sxk, szk)
    c = (lt * lt + ls * ls - (X * X + Z * Z)) / (2.0 * lt * ls)
    knee_sign = wp.sign(sxk)
    q_kfe = _wrap(-gamma + knee_sign * wp.acos(wp.clamp(c, -1.0, 1.0)))
    ck = wp.cos(q_kfe)
    sk = wp.sin(q_kfe)
    vx = ck * sxk + sk * szk
    vz = o_kfe[2] + (-sk * sxk + ck * szk)
    q_hfe = _wrap(wp.atan2(X, Z) - wp.atan2(vx, vz))
    return wp.vec3(q_haa, q_hfe, q_kfe)


@wp.kernel
def _model_based_kernel(
    st: wp.array2d(dtype=wp.float32), time_s: wp.array(dtype=wp.float32),
    plan_end: wp.array2d(dtype=wp.float32), plan_durations: wp.array2d(dtype=wp.float32),
    plan_footholds: wp.array2d(dtype=wp.float32), plan_targets: wp.array2d(dtype=wp.float32),
    plan_contacts: wp.array2d(dtype=wp.bool), plan_t0: wp.array(dtype=wp.float32), num_phases: int,
    # per-foot state, updated in place (ModelBasedController.for_env)
    anchor: wp.array2d(dtype=wp.float32), anchored: wp.array2d(dtype=wp.bool),
    liftoff: wp.array2d(dtype=wp.float32), lifted_from_anchor: wp.array2d(dtype=wp.bool),
    closed_before: wp.array2d(dtype=wp.bool), landed_early: wp.array2d(dtype=wp.bool),
    early_point: wp.array2d(dtype=wp.float32),
    # the planner's phase bases (planned_base.py), read when follow_plan_base
    follow_plan_base: int, base_w: wp.array2d(dtype=wp.float32), base_euler: wp.array2d(dtype=wp.float32),
    ref_time_s: wp.array2d(dtype=wp.float32), lead_s: float, support_weight: float, follow_planned_attitude: int,
    # ModelBasedConfig and the robot
    support_shift: float, clearance_m: float, press_m: float, press_from_swing_share: float,
    base_height_m: float, base_height_offset_m: float, attitude_correction: float, stance_blend_s: float, early_share: float,
    horizontal_share: float, box_profile: int,
    o_haa: wp.array2d(dtype=wp.float32), o_hfe: wp.array2d(dtype=wp.float32), o_kfe: wp.array2d(dtype=wp.float32),
    shank: wp.array2d(dtype=wp.float32),
    q_out: wp.array2d(dtype=wp.float32),
):
    i = wp.tid()
    P = num_phases
    t = time_s[i] + plan_t0[i]
    fresh = time_s[i] <= 0.0
    idx = int(0)
    for p in range(P):
        if plan_end[i, p] <= t:
            idx += 1
    idx = wp.min(idx, P - 1)
    dur = plan_durations[i, idx]
    eta = wp.clamp((t - (plan_end[i, idx] - dur)) / wp.max(dur, 1e-6), 0.0, 1.0)

    # Desired base: the support points' motion (model_based._support_pose) ...
    sup_prev = _support(plan_targets, plan_contacts, i, wp.max(idx - 1, 0), P, support_shift)
    sup_now = _support(plan_targets, plan_contacts, i, idx, P, support_shift)
    e = _smoothstep(eta)
    sup_x = sup_prev[0] + (sup_now[0] - sup_prev[0]) * e
    sup_y = sup_prev[1] + (sup_now[1] - sup_prev[1]) * e
    dyaw = _wrap(sup_now[2] - sup_prev[2])
    yaw_d = sup_prev[2] + dyaw * e
    base_d = wp.vec3(sup_x, sup_y, sup_prev[3] + (sup_now[3] - sup_prev[3]) * e + base_height_m
                     + base_height_offset_m)
    ref_roll = float(0.0)
    ref_pitch = float(0.0)
    if follow_plan_base != 0:
        # ... or the planner's phase bases, pulled towards the support point (planned_base._desired_base)
        tl = t + lead_s
        nxt = int(0)
        for p in range(P):
            if ref_time_s[i, p] <= tl:
                nxt += 1
        nxt = wp.clamp(nxt, 1, P - 1)
        prev = nxt - 1
        last = wp.isinf(ref_time_s[i, nxt])
        s_b = float(0.0)
        a = _row3(base_w, i, prev)
        b = a
        ea = _row3(base_euler, i, prev)
        eb = ea
        if not last:
            t0r = ref_time_s[i, prev]
            s_b = (tl - t0r) / wp.max(ref_time_s[i, nxt] - t0r, 1e-3)
            b = _row3(base_w, i, nxt)
            eb = _row3(base_euler, i, nxt)
        s_b = _smoothstep(s_b)
        dyaw_b = _wrap(eb[2] - ea[2])
        base_p = a + (b - a) * s_b
        base_p = wp.vec3(base_p[0], base_p[1], base_p[2] + base_height_offset_m)
        if support_weight > 0.0:
            base_p = wp.vec3(base_p[0] + support_weight * (sup_x - base_p[0]),
                             base_p[1] + support_weight * (sup_y - base_p[1]), base_p[2])
        base_d = base_p
        yaw_d = ea[2] + dyaw_b * s_b
        if follow_planned_attitude != 0:
            ref_roll = ea[0] + (eb[0] - ea[0]) * s_b
            ref_pitch = ea[1] + (eb[1] - ea[1]) * s_b
    rot = _rot(st, i)
    keep = 1.0 - attitude_correction
    roll_m = wp.atan2(rot[2, 1], rot[2, 2])
    pitch_m = wp.asin(wp.clamp(-rot[2, 0], -1.0, 1.0))
    rot_d = _rpy_matrix(ref_roll + (roll_m - ref_roll) * keep, ref_pitch + (pitch_m - ref_pitch) * keep, yaw_d)
    base = _vec(st, i, S_BASE_POS)
    rot_t = wp.transpose(rot)
    rot_d_t = wp.transpose(rot_d)
    start0 = plan_end[i, 0] - plan_durations[i, 0]

    for k in range(4):
        closed = plan_contacts[i, 4 * idx + k]
        # swing and stance intervals (PhasePlan.foot_timing)
        last_closed = int(-1)
        last_open = int(-1)
        next_closed = int(P)
        for p in range(P):
            if p <= idx:
                if plan_contacts[i, 4 * p + k]:
                    last_closed = p
                else:
                    last_open = p
            elif next_closed == P and plan_contacts[i, 4 * p + k]:
                next_closed = p
        if closed:
            next_closed = idx
        swing_t0 = start0
        if last_closed >= 0:
            swing_t0 = plan_end[i, last_closed]
        swing_t1 = plan_end[i, P - 1]
        if next_closed < P:
            swing_t1 = plan_end[i, next_closed] - plan_durations[i, next_closed]
        stance_t0 = float(-1e6)
        if last_open >= 0:
            stance_t0 = plan_end[i, last_open]
        # anchors and lift-off points (ModelBasedController._update_anchors)
        lifting = closed_before[i, k] and not closed and not fresh
        if lifting:
            for j in range(3):
                liftoff[i, 3 * k + j] = anchor[i, 3 * k + j]
            lifted_from_anchor[i, k] = anchored[i, k]
        else:
            lifted_from_anchor[i, k] = lifted_from_anchor[i, k] and not fresh
        lift_pt = _row3(plan_footholds, i, 4 * wp.max(last_closed, 0) + k)
        if lifted_from_anchor[i, k]:
            lift_pt = _row3(liftoff, i, k)
        anchored[i, k] = anchored[i, k] and closed and not fresh
        foot_w = _vec(st, i, S_FEET + 3 * k)
        touching = _contact(st, i, k)
        if closed and touching and not anchored[i, k]:
            for j in range(3):
                anchor[i, 3 * k + j] = foot_w[j]
            anchored[i, k] = True
        closed_before[i, k] = closed

        # swing foot: the curve in the world, in the measured base frame (model_based.swing_curve)
        landing = _row3(plan_targets, i, 4 * idx + k)
        s = wp.clamp((t - swing_t0) / wp.max(swing_t1 - swing_t0, 1e-3), 0.0, 1.0)
        h = _smoothstep(s / horizontal_share)
        z0 = lift_pt[2]
        z1 = landing[2]
        sink = _smoothstep((s - press_from_swing_share) / (1.0 - press_from_swing_share))
        z = float(0.0)
        if box_profile != 0 and horizontal_share < 1.0:
            top = wp.max(z0, z1) + clearance_m
            rise = 1.0 - _smoothstep(s / (1.0 - horizontal_share))
            drop = _smoothstep((s - horizontal_share) / (1.0 - horizontal_share))
            z = top - (top - z0) * rise - (top - z1) * drop
        else:
            z = z0 + (z1 - z0) * _smoothstep(s) + (clearance_m + 0.5 * wp.abs(z1 - z0)) * _bump(s)
        curve = wp.vec3(lift_pt[0] + (landing[0] - lift_pt[0]) * h, lift_pt[1] + (landing[1] - lift_pt[1]) * h,
                        z - press_m * sink)
        # early touchdowns held where they touched (ModelBasedController._hold_early_touchdowns)
        landed_early[i, k] = landed_early[i, k] and not closed and not fresh
        if early_share < 1.0:
            if not closed and not landed_early[i, k] and touching and s >= early_share:
                early_point[i, 3 * k] = foot_w[0]
                early_point[i, 3 * k + 1] = foot_w[1]
                early_point[i, 3 * k + 2] = foot_w[2] - press_m
                landed_early[i, k] = True
            if landed_early[i, k]:
                curve = _row3(early_point, i, k)
        foot_b = rot_t * (curve - base)
        if closed:
            # stance foot: its anchor in the desired frame, blended from the measured one when new
            stance_w = _row3(plan_footholds, i, 4 * idx + k)
            if anchored[i, k]:
                stance_w = _row3(anchor, i, k)
            stance_w = wp.vec3(stance_w[0], stance_w[1], stance_w[2] - press_m)
            desired = rot_d_t * (stance_w - base_d)
            measured = rot_t * (stance_w - base)
            blend = wp.clamp((t - stance_t0) / wp.max(stance_blend_s, 1e-6), 0.0, 1.0)
            foot_b = measured + (desired - measured) * blend
        q = _leg_ik(foot_b, _row3(o_haa, 0, k), _row3(o_hfe, 0, k), _row3(o_kfe, 0, k), _row3(shank, i, k))
        for j in range(3):
            q_out[i, 3 * k + j] = q[j]


def _rows(t: torch.Tensor, width: int) -> wp.array:
    return wp.from_torch(t.reshape(t.shape[0], width))


class ModelBasedKernel:
    """The kernel bound to one controller (``ModelBasedController.for_env``): cached Warp views of
    its persistent tensors, one recorded launch per call."""

    def __init__(self, controller):
        env = controller.env
        n, dev = env.num_envs, env.device
        self.controller = controller
        self.wdev = wp.device_from_torch(dev)
        f32 = torch.float32
        o_haa, o_hfe, o_kfe = (o.to(dev, f32).reshape(1, 12).contiguous() for o in _origins(torch.device("cpu"), f32))
        shank = _shank_vectors(controller.shank_length_m, n, "centre", dev, f32).reshape(n, 12).contiguous()
        self.q = torch.zeros(n, 12, device=dev)
        self._const = (o_haa, o_hfe, o_kfe, shank, self.q)
        self._const_wp = tuple(wp.from_torch(x) for x in self._const)
        self._views: dict[str, tuple[torch.Tensor, wp.array]] = {}
        self._launch = RecordedLaunch(_model_based_kernel, n, self.wdev)
        self._dummy = torch.full((n, 3), float("inf"), device=dev)
        self._scalars: tuple = ()
        self._extra: tuple = ()

    def _view(self, name: str, tensor: torch.Tensor, width: int | None = None) -> wp.array:
        cached = self._views.get(name)
        if cached is None or cached[0] is not tensor:
            view = _rows(tensor, width) if width else wp.from_torch(tensor)
            self._views[name] = cached = (tensor, view)
        return cached[1]

    def joint_targets(self) -> torch.Tensor:
        ctl = self.controller
        env, cfg = ctl.env, ctl.cfg
        plan = env.plan
        p = plan.num_phases
        follow = getattr(ctl, "base_w", None) is not None
        if follow:
            ctl._match_plan()
            bases = (self._view("base_w", ctl.base_w, 3 * p), self._view("base_euler", ctl.base_euler, 3 * p),
                     self._view("ref_time_s", ctl.ref_time_s))
            extra = (float(ctl.lead_s), float(ctl.support_weight), int(ctl.follow_planned_attitude))
        else:
            bases = (self._view("dummy", self._dummy), self._view("dummy", self._dummy), self._view("dummy", self._dummy))
            extra = (0.0, 0.0, 0)
        scalars = (float(cfg.support_shift), float(cfg.clearance_m), float(cfg.press_m),
                   float(cfg.press_from_swing_share), float(ctl.base_height_m), float(cfg.base_height_offset_m),
                   float(cfg.attitude_correction), float(cfg.stance_blend_s),
                   float(cfg.early_touchdown_from_swing_share), float(cfg.swing_horizontal_share),
                   int(cfg.swing_profile == "box"))
        if scalars != self._scalars:   # the same objects while unchanged: the recorded launch keeps them
            self._scalars = scalars
        if extra != self._extra:
            self._extra = extra
        v = self._view
        self._launch([
            v("state", env.state.packed_rows()), v("time_s", env.time_s),
            v("plan_end", plan.phase_end), v("plan_durations", plan.durations),
            v("plan_footholds", plan.footholds, 12 * p), v("plan_targets", plan.targets, 12 * p),
            v("plan_contacts", plan.contacts, 4 * p), v("plan_t0", plan.t0), p,
            v("anchor", ctl.anchor, 12), v("anchored", ctl.anchored), v("liftoff", ctl.liftoff, 12),
            v("lifted_from_anchor", ctl.lifted_from_anchor), v("closed_before", ctl.closed_before),
            v("landed_early", ctl.landed_early), v("early_point", ctl.early_point, 12),
            int(follow), *bases, *self._extra, *self._scalars,
            *self._const_wp])
        return self.q
