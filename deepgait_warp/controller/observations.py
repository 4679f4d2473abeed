"""The GC observation of Eq. (3), as batched torch functions of the robot state.

    o_C = ( B r_F,err , c*_F , B e_z^W , z_BF , B v_B , B w_B , c_F , q_j , qdot_j , q*_j , eta )

``OBS_LAYOUT`` lists the terms in order with their sizes (67 values in all); the fixed
scales applied to some of them are in ``ObsScaleConfig`` (documented in docs/controller.md).
All functions take (N, ...) tensors and return (N, ...) tensors; nothing loops over robots.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from deepgait_warp.columns import column_slices
from deepgait_warp.controller.config import ObsScaleConfig
from deepgait_warp.frames import world_to_base

OBS_LAYOUT: tuple[tuple[str, int], ...] = (
    ("foothold_error_b", 12),   # target - foot, base frame, LF RF LH RH x y z (m, x scale)
    ("target_contacts", 4),     # c*_F in {0, 1}
    ("gravity_axis_b", 3),      # world z-axis in base coordinates (unit vector)
    ("height_above_stance", 1), # base z - lowest stance foot z (m)
    ("lin_vel_b", 3),           # base linear velocity, base frame (m/s, x scale)
    ("ang_vel_b", 3),           # base angular velocity, base frame (rad/s, x scale)
    ("contacts", 4),            # c_F in {0, 1}
    ("joint_pos", 12),          # q_j - q_default (rad)
    ("joint_vel", 12),          # qdot_j (rad/s, x scale)
    ("prev_targets", 12),       # q*_j - q_default of the previous action (rad)
    ("phase", 1),               # eta in [0, 1]
)
OBS_DIM = sum(size for _, size in OBS_LAYOUT)


def obs_slices() -> dict[str, slice]:
    """Name -> slice of the flat observation vector."""
    return column_slices(OBS_LAYOUT)


@dataclass
class RobotState:
    """What the controller's MDP reads from the simulator (all batched over N robots)."""

    base_pos_w: torch.Tensor      # (N, 3)
    base_rot_w: torch.Tensor      # (N, 3, 3), base -> world
    lin_vel_b: torch.Tensor       # (N, 3)
    ang_vel_b: torch.Tensor       # (N, 3)
    joint_pos: torch.Tensor       # (N, 12)
    joint_vel: torch.Tensor       # (N, 12)
    feet_w: torch.Tensor          # (N, 4, 3)
    contacts: torch.Tensor        # (N, 4) bool
    joint_torque: torch.Tensor    # (N, 12) N m
    base_collision: torch.Tensor  # (N,) bool: base or another non-foot body touches terrain
    def packed_rows(self) -> torch.Tensor:
        """The state as (N, 71) float32 rows in ``deepgait_warp.sim.state_kernel.STATE_LAYOUT``
        order (what the Warp kernels read; ``PackedRobotState`` already holds them)."""
        from deepgait_warp.sim.state_kernel import STATE_LAYOUT

        n = self.base_pos_w.shape[0]
        return torch.cat([getattr(self, name).reshape(n, -1).float() for name, _ in STATE_LAYOUT], dim=1)


class PackedRobotState:
    """A ``RobotState`` over one packed (N, 71) float32 block (``STATE_LAYOUT`` of
    ``deepgait_warp.sim.state_kernel``), its fields made as views on first use.

    The env's step only hands ``packed`` to its kernels; building the ten field views eagerly
    cost ~15 small torch ops per step, which run cold right after the physics step."""

    _SHAPES = {"base_rot_w": (3, 3), "feet_w": (4, 3)}
    _FLAGS = ("contacts", "base_collision")

    _cols: dict[str, slice] | None = None   # STATE_LAYOUT columns, looked up once

    def __init__(self, packed: torch.Tensor):
        self.packed = packed
        if PackedRobotState._cols is None:
            from deepgait_warp.sim.state_kernel import state_columns

            PackedRobotState._cols = state_columns()

    def packed_rows(self) -> torch.Tensor:
        return self.packed

    def __getattr__(self, name: str):
        cols = PackedRobotState._cols
        if name.startswith("_") or name not in cols:
            raise AttributeError(name)
        n = self.packed.shape[0]
        value = self.packed[:, cols[name]]
        if name in self._SHAPES:
            value = value.view(n, *self._SHAPES[name])
        elif name in self._FLAGS:
            value = (value > 0.5).squeeze(1) if name == "base_collision" else value > 0.5
        self.__dict__[name] = value
        return value


def foothold_errors_b(state: RobotState, targets_w: torch.Tensor) -> torch.Tensor:
    """(N, 4, 3): target foothold minus foot position, in the base frame."""
    return world_to_base(state.base_rot_w, targets_w - state.feet_w)


def gravity_axis_b(rot_w: torch.Tensor) -> torch.Tensor:
    """(N, 3): the world z-axis in base coordinates, R^T e_z (the third row of R)."""
    return rot_w[:, 2, :]


def height_above_stance(state: RobotState) -> torch.Tensor:
    """(N,): base z minus the lowest grounded foot's z (all feet if none is grounded)."""
    z = state.feet_w[..., 2]
    any_contact = state.contacts.any(dim=1, keepdim=True)
    mask = torch.where(any_contact, state.contacts, torch.ones_like(state.contacts))
    lowest = torch.where(mask, z, torch.full_like(z, float("inf"))).min(dim=1).values
    return state.base_pos_w[:, 2] - lowest


def build_observation(
    state: RobotState,
    targets_w: torch.Tensor,
    target_contacts: torch.Tensor,
    eta: torch.Tensor,
    prev_targets: torch.Tensor,
    default_joint_pos: torch.Tensor,
    scale: ObsScaleConfig,
) -> torch.Tensor:
    """The flat (N, OBS_DIM) observation in ``OBS_LAYOUT`` order."""
    n = state.base_pos_w.shape[0]
    terms = [
        foothold_errors_b(state, targets_w).reshape(n, 12) * scale.foothold_error,
        target_contacts.float(),
        gravity_axis_b(state.base_rot_w),
        height_above_stance(state).unsqueeze(1),
        state.lin_vel_b * scale.lin_vel,
        state.ang_vel_b * scale.ang_vel,
        state.contacts.float(),
        state.joint_pos - default_joint_pos,
        state.joint_vel * scale.joint_vel,
        prev_targets - default_joint_pos,
        eta.unsqueeze(1),
    ]
    obs = torch.cat(terms, dim=1)
    return obs.clamp(-scale.clip, scale.clip)
