"""Batched sensing helpers (torch, on the sim device, any float dtype).

Quaternions are MuJoCo's (w, x, y, z). ``R`` maps base-frame vectors to the world frame.
"""

from __future__ import annotations

import torch

from deepgait_warp.robot.kinematics import forward_kinematics


def quat_to_rotmat(q: torch.Tensor) -> torch.Tensor:
    """(N, 4) wxyz -> (N, 3, 3) rotation matrices (base -> world).

    R = (w^2 - v.v) I + 2 v v^T + 2 w [v]x, with q normalised; written with few, whole-batch
    ops (small-tensor torch ops cost microseconds each).
    """
    q = q / q.norm(dim=-1, keepdim=True)
    w, v = q[:, :1], q[:, 1:]
    wv = w * v
    x, y, z = wv.unbind(-1)
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(-1, 3, 3)
    diag = (w * w - (v * v).sum(-1, keepdim=True)).unsqueeze(-1)
    eye = torch.eye(3, dtype=q.dtype, device=q.device)
    return diag * eye + 2.0 * v.unsqueeze(-1) * v.unsqueeze(-2) + 2.0 * skew


def yaw_to_quat(yaw: torch.Tensor) -> torch.Tensor:
    """(N,) yaw (rad, about world z) -> (N, 4) wxyz."""
    h = 0.5 * yaw
    z = torch.zeros_like(h)
    return torch.stack([torch.cos(h), z, z, torch.sin(h)], dim=-1)


def world_to_base(v_w: torch.Tensor, R: torch.Tensor) -> torch.Tensor:
    """(N, 3) world vectors -> base frame (R^T v)."""
    return (R * v_w.unsqueeze(-1)).sum(dim=-2)


def base_to_world(v_b: torch.Tensor, R: torch.Tensor) -> torch.Tensor:
    return (R * v_b.unsqueeze(-2)).sum(dim=-1)


def foot_positions_world(base_pos_w: torch.Tensor, R: torch.Tensor, joint_pos: torch.Tensor,
                         shank_length_m: torch.Tensor) -> torch.Tensor:
    """(N, 4, 3) foot-sphere centres in the world frame."""
    p_b = forward_kinematics(joint_pos, shank_length_m)
    return base_pos_w.unsqueeze(1) + torch.matmul(p_b, R.transpose(1, 2))


def contact_flags(found: torch.Tensor, force_mag: torch.Tensor, threshold_n: float) -> torch.Tensor:
    """A foot is in contact when MuJoCo found a contact on it carrying more than ``threshold_n``."""
    return (found > 0) & (force_mag > threshold_n)
