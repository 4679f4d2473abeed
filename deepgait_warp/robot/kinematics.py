"""Batched leg kinematics of the ANYmal-B-like model (torch).

Joint vectors are (N, 12) in ``JOINT_NAMES`` order (LF, RF, LH, RH; HAA, HFE, KFE).
Foot positions are (N, 4, 3) in the base frame (x forward, y left, z up).

``point="centre"`` (default) is the foot-sphere centre, the point the simulator reports
(``Sim.foot_pos_w``); ``point="frame"`` is the description's FOOT frame, 0.02325 m below
the centre. The ground contact point of a foot on flat ground is the centre minus the
foot radius (0.031 m) along the ground normal.

Chain of one leg (LF figures; other legs mirrored):
    p = o_HAA + Rx(q_HAA) [ o_HFE + Ry(q_HFE) [ o_KFE + Ry(q_KFE) s ] ]
with s the KFE-to-foot vector (0.1 k, -0.02, -0.32125 k + e) (k the shank scale,
e = 0.02325 for the sphere centre, 0 for the foot frame).

Inverse kinematics (``inverse_kinematics``) returns the "X" solution of the default
stance: front knees negative KFE (bent backward), hind knees positive.
"""

from __future__ import annotations

import functools
import math

import torch

from deepgait_warp.robot.anymal_b import ANYMAL_B, LEG_NAMES, LEG_SIGNS

NOMINAL_SHANK_M = ANYMAL_B.shank_length_m


@functools.lru_cache(maxsize=32)
def _leg_constants(device, dtype):
    f = ANYMAL_B
    sx = torch.tensor([LEG_SIGNS[l][0] for l in LEG_NAMES], device=device, dtype=dtype)
    sy = torch.tensor([LEG_SIGNS[l][1] for l in LEG_NAMES], device=device, dtype=dtype)
    return f, sx, sy


def _shank_vectors(shank_length_m, n: int, point: str, device, dtype):
    """(n, 4, 3) KFE-to-foot vectors (per robot shank lengths allowed)."""
    f, sx, sy = _leg_constants(device, dtype)
    if shank_length_m is None:
        k = torch.ones(n, 1, device=device, dtype=dtype)
    else:
        L = torch.as_tensor(shank_length_m, device=device, dtype=dtype)
        k = (L.reshape(-1, 1) if L.ndim else L.reshape(1, 1)).expand(n, 1) / NOMINAL_SHANK_M
    e = f.foot_sphere_above_foot_frame_m if point == "centre" else 0.0
    if point not in ("centre", "frame"):
        raise ValueError(f"point: {point!r}; expected 'centre' or 'frame'")
    x = f.kfe_to_adapter_m[0] * k * sx
    y = (f.kfe_to_adapter_m[1] * sy).expand(n, 4)
    z = f.adapter_to_foot_m[2] * k + e
    return torch.stack([x, y, z.expand(n, 4)], dim=-1)


def _rx(v, a):
    c, s = torch.cos(a), torch.sin(a)
    return torch.stack([v[..., 0], c * v[..., 1] - s * v[..., 2], s * v[..., 1] + c * v[..., 2]], dim=-1)


def _ry(v, a):
    c, s = torch.cos(a), torch.sin(a)
    return torch.stack([c * v[..., 0] + s * v[..., 2], v[..., 1], -s * v[..., 0] + c * v[..., 2]], dim=-1)


@functools.lru_cache(maxsize=32)
def _origins(device, dtype):
    f, sx, sy = _leg_constants(device, dtype)

    def mir(xyz):
        return torch.stack([xyz[0] * sx, xyz[1] * sy, torch.full_like(sx, xyz[2])], dim=-1)  # (4,3)

    return mir(f.base_to_haa_m), mir(f.haa_to_hfe_m), mir(f.hfe_to_kfe_m)


def forward_kinematics(q: torch.Tensor, shank_length_m=None, point: str = "centre") -> torch.Tensor:
    """Foot positions in the base frame, (N, 12) -> (N, 4, 3).

    ``shank_length_m``: None (nominal 0.3365 m), a float, or an (N,) tensor.
    """
    q = torch.as_tensor(q)
    if not q.is_floating_point():
        q = q.to(torch.float64)
    n = q.shape[0]
    qa, qh, qk = q.reshape(n, 4, 3).unbind(-1)
    o_haa, o_hfe, o_kfe = _origins(q.device, q.dtype)
    s = _shank_vectors(shank_length_m, n, point, q.device, q.dtype)
    p = o_kfe + _ry(s, qk)
    p = o_hfe + _ry(p, qh)
    return o_haa + _rx(p, qa)


def _wrap(a):
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi


def inverse_kinematics(foot_pos_b: torch.Tensor, shank_length_m=None, point: str = "centre"):
    """Joint angles (N, 12) placing the feet at ``foot_pos_b`` (N, 4, 3), "X" knees.

    Returns ``(q, reachable)`` with ``reachable`` (N, 4) bool; unreachable targets are
    clamped to the nearest fully stretched / folded leg in the solved plane.
    """
    p = torch.as_tensor(foot_pos_b)
    if not p.is_floating_point():
        p = p.to(torch.float64)
    n = p.shape[0]
    dev, dt = p.device, p.dtype
    f, sx, sy = _leg_constants(dev, dt)
    o_haa, o_hfe, o_kfe = _origins(dev, dt)
    s = _shank_vectors(shank_length_m, n, point, dev, dt)  # (n,4,3)
    r_hip = p - o_haa
    # Lateral offset in the HIP frame is fixed: y_hfe + y_kfe + y_shank.
    dy = o_hfe[:, 1] + o_kfe[:, 1] + s[..., 1]  # (n,4)
    py, pz = r_hip[..., 1], r_hip[..., 2]
    r = torch.sqrt(py * py + pz * pz).clamp_min(1e-9)
    phi = torch.atan2(pz, py)
    cosv = dy / r
    reach_haa = cosv.abs() <= 1.0
    alpha = torch.acos(cosv.clamp(-1.0, 1.0))
    cands = torch.stack([phi + alpha, phi - alpha], dim=-1)  # (n,4,2)
    # z in the HIP frame for each candidate: -sin(a) py + cos(a) pz; keep the foot below.
    zc = -torch.sin(cands) * py.unsqueeze(-1) + torch.cos(cands) * pz.unsqueeze(-1)
    pick = torch.argmin(zc, dim=-1, keepdim=True)
    q_haa = _wrap(torch.gather(cands, -1, pick).squeeze(-1))
    ph = _rx(r_hip, -q_haa) - o_hfe  # in the HFE frame (y is the fixed lateral offset)
    X, Z = ph[..., 0], ph[..., 2]
    lt = -o_kfe[:, 2]  # thigh length (0.25), (4,)
    Tz = o_kfe[:, 2]  # thigh vector (0, ., -0.25)
    sxk, szk = s[..., 0], s[..., 2]
    ls = torch.sqrt(sxk * sxk + szk * szk)
    gamma = torch.atan2(sxk, szk)
    d2 = X * X + Z * Z
    c = (lt * lt + ls * ls - d2) / (2.0 * lt * ls)
    reach_knee = c.abs() <= 1.0
    knee_sign = torch.sign(sxk)
    q_kfe = _wrap(-gamma + knee_sign * torch.acos(c.clamp(-1.0, 1.0)))
    # V = T + Ry(k) S in the sagittal plane.
    ck, sk = torch.cos(q_kfe), torch.sin(q_kfe)
    vx = ck * sxk + sk * szk
    vz = Tz + (-sk * sxk + ck * szk)
    q_hfe = _wrap(torch.atan2(X, Z) - torch.atan2(vx, vz))
    q = torch.stack([q_haa, q_hfe, q_kfe], dim=-1).reshape(n, 12)
    return q, reach_haa & reach_knee


def default_stance(n: int = 1, device=None, dtype=torch.float32) -> torch.Tensor:
    """(n, 12) default "X" stance joint angles."""
    return torch.tensor(ANYMAL_B.default_joint_positions(), device=device, dtype=dtype).expand(n, 12).clone()


def nominal_stance_height_m(shank_length_m=None) -> float:
    """Base height above flat ground in the default stance (feet spheres touching)."""
    q = default_stance(1, dtype=torch.float64)
    p = forward_kinematics(q, shank_length_m)
    return float(-p[0, :, 2].mean()) + ANYMAL_B.foot_radius_m
