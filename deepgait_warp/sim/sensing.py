"""Batched sensing helpers (torch, on the sim device, any float dtype).

Rotations follow ``deepgait_warp.frames``: ``R`` maps base-frame vectors to the world frame.
"""

from __future__ import annotations

import torch

from deepgait_warp.robot.kinematics import forward_kinematics


def foot_positions_world(base_pos_w: torch.Tensor, R: torch.Tensor, joint_pos: torch.Tensor,
                         shank_length_m: torch.Tensor) -> torch.Tensor:
    """(N, 4, 3) foot-sphere centres in the world frame."""
    p_b = forward_kinematics(joint_pos, shank_length_m)
    return base_pos_w.unsqueeze(1) + torch.matmul(p_b, R.transpose(1, 2))


def contact_flags(found: torch.Tensor, force_mag: torch.Tensor, threshold_n: float) -> torch.Tensor:
    """A foot is in contact when MuJoCo found a contact on it carrying more than ``threshold_n``."""
    return (found > 0) & (force_mag > threshold_n)
