"""Rotations and frames, batched (torch, any device and float dtype). The one place they are defined.

Conventions used everywhere in the package:

- world frame: x forward, y left, z up; the *base frame* is the robot's trunk frame;
- ``rot_w`` (N, 3, 3) maps base-frame vectors to the world frame (its columns are the base
  axes in world coordinates), so world -> base is ``rot_w^T v``;
- attitudes as Z-Y-X Euler angles ``rpy`` = (roll, pitch, yaw) in rad, R = Rz(yaw) Ry(pitch) Rx(roll);
- quaternions are MuJoCo's (w, x, y, z);
- the *heading* (yaw) frame of a pose is the world frame turned by its yaw about world z;
- functions taking a rotation and a vector take the rotation first: ``world_to_base(rot_w, vec_w)``.
"""

from __future__ import annotations

import torch


def rpy_to_matrix(rpy: torch.Tensor) -> torch.Tensor:
    """(N,3) roll, pitch, yaw in rad -> (N,3,3) rotation R = Rz(yaw) Ry(pitch) Rx(roll) (base -> world)."""
    r, p, y = rpy.unbind(-1)
    cr, sr, cp, sp, cy, sy = r.cos(), r.sin(), p.cos(), p.sin(), y.cos(), y.sin()
    row0 = torch.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1)
    row1 = torch.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1)
    row2 = torch.stack([-sp, cp * sr, cp * cr], -1)
    return torch.stack([row0, row1, row2], -2)


def matrix_to_rpy(rot: torch.Tensor) -> torch.Tensor:
    """(N,3,3) rotation -> (N,3) roll, pitch, yaw in rad (inverse of ``rpy_to_matrix``)."""
    pitch = torch.asin((-rot[..., 2, 0]).clamp(-1.0, 1.0))
    roll = torch.atan2(rot[..., 2, 1], rot[..., 2, 2])
    return torch.stack([roll, pitch, yaw_of_matrix(rot)], -1)


def yaw_of_matrix(rot: torch.Tensor) -> torch.Tensor:
    """(N,3,3) rotation -> (N,) yaw in rad: the heading of the base x axis in the world xy plane."""
    return torch.atan2(rot[..., 1, 0], rot[..., 0, 0])


def quat_to_matrix(quat: torch.Tensor) -> torch.Tensor:
    """(N,4) wxyz -> (N,3,3) rotation (base -> world); the quaternion need not be normalised.

    R = (w^2 - v.v) I + 2 v v^T + 2 w [v]x, written with few whole-batch ops (small-tensor torch
    ops cost microseconds each).
    """
    quat = quat / quat.norm(dim=-1, keepdim=True)
    w, v = quat[:, :1], quat[:, 1:]
    x, y, z = (w * v).unbind(-1)
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(-1, 3, 3)
    diag = (w * w - (v * v).sum(-1, keepdim=True)).unsqueeze(-1)
    eye = torch.eye(3, dtype=quat.dtype, device=quat.device)
    return diag * eye + 2.0 * v.unsqueeze(-1) * v.unsqueeze(-2) + 2.0 * skew


def rpy_to_quat(rpy: torch.Tensor) -> torch.Tensor:
    """(N,3) roll, pitch, yaw in rad -> (N,4) wxyz of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    half = 0.5 * rpy
    cr, cp, cy = half.cos().unbind(-1)
    sr, sp, sy = half.sin().unbind(-1)
    return torch.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                        cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], dim=-1)


def yaw_to_quat(yaw: torch.Tensor) -> torch.Tensor:
    """(N,) yaw in rad about world z -> (N,4) wxyz."""
    half = 0.5 * yaw
    zero = torch.zeros_like(half)
    return torch.stack([half.cos(), zero, zero, half.sin()], dim=-1)


def world_to_base(rot_w: torch.Tensor, vec_w: torch.Tensor) -> torch.Tensor:
    """World-frame vectors (N,3) or (N,K,3) in the base frame: rot_w^T v."""
    if vec_w.dim() == 2:
        return (rot_w * vec_w.unsqueeze(-1)).sum(dim=-2)
    return torch.matmul(vec_w, rot_w)  # each row v^T R = (R^T v)^T


def base_to_world(rot_w: torch.Tensor, vec_b: torch.Tensor) -> torch.Tensor:
    """Base-frame vectors (N,3) or (N,K,3) in the world frame: rot_w v."""
    if vec_b.dim() == 2:
        return (rot_w * vec_b.unsqueeze(-2)).sum(dim=-1)
    return torch.matmul(vec_b, rot_w.transpose(-1, -2))


def rotate_xy_by_yaw(xy: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """(N,...,2) planar vectors turned by yaw (N,) rad about z (heading frame -> world); -yaw turns back."""
    c, s = yaw.cos(), yaw.sin()
    while c.dim() < xy.dim() - 1:
        c, s = c.unsqueeze(-1), s.unsqueeze(-1)
    x, y = xy[..., 0], xy[..., 1]
    return torch.stack([c * x - s * y, s * x + c * y], -1)


def heading_axes(yaw: torch.Tensor) -> torch.Tensor:
    """(N,3,3) whose rows are the heading frame's x and y axes and world z, in world coordinates
    (so ``heading_axes(yaw) @ v_w`` is ``v_w`` in the heading frame)."""
    c, s = yaw.cos(), yaw.sin()
    z, o = torch.zeros_like(c), torch.ones_like(c)
    return torch.stack([torch.stack([c, s, z], -1), torch.stack([-s, c, z], -1), torch.stack([z, z, o], -1)], -2)


def wrap_angle(angle_rad: torch.Tensor) -> torch.Tensor:
    """Angles wrapped into [-pi, pi)."""
    return torch.remainder(angle_rad + torch.pi, 2 * torch.pi) - torch.pi
