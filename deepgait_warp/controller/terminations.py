"""GC terminations (paper IV.C): attitude, body contact, and the time-out.

    T_attitude : angle between the base z-axis and the world z-axis exceeds 60 deg
    T_contact  : the base or any non-foot body touches the terrain
    time-out   : the episode reached its maximum length (reported as extras["time_outs"],
                 a truncation rather than a terminal state)
"""

from __future__ import annotations

import math

import torch

from deepgait_warp.controller.config import TerminationConfig
from deepgait_warp.controller.observations import RobotState, gravity_axis_b


def attitude_exceeded(rot_w: torch.Tensor, max_tilt_rad: float) -> torch.Tensor:
    """(N,) bool: tilt of the base z-axis beyond ``max_tilt_rad``."""
    return gravity_axis_b(rot_w)[:, 2] < math.cos(max_tilt_rad)


def terminations(state: RobotState, episode_length: torch.Tensor, max_episode_length: int,
                 cfg: TerminationConfig) -> dict[str, torch.Tensor]:
    """(N,) bool flags: "attitude", "contact", "time_out", "terminated" (a failure), "done"."""
    attitude = attitude_exceeded(state.base_rot_w, cfg.max_tilt_rad)
    contact = state.base_collision.bool()
    terminated = attitude | contact
    time_out = (episode_length >= max_episode_length) & ~terminated
    return {"attitude": attitude, "contact": contact, "time_out": time_out,
            "terminated": terminated, "done": terminated | time_out}
