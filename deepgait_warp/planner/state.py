"""The planner's batched support-phase state and its small geometry helpers (torch, no simulator).

A phase Φ = (R_B, r_B, v_B, r_F, c_F, t_E, t_S) (paper Eq. 1) is held here with the attitude as
Z-Y-X Euler angles (roll, pitch, yaw) so that the planner can reason about yaw directly;
``to_support_phase`` converts to the project's ``deepgait_warp.phases.SupportPhase``.
Feet are ordered LF, RF, LH, RH. All positions are world-frame metres.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch

from deepgait_warp.phases import rpy_to_matrix


def rotation_from_euler(euler: torch.Tensor) -> torch.Tensor:
    """(N,3) roll, pitch, yaw (rad) -> (N,3,3) R = Rz(yaw) Ry(pitch) Rx(roll) (base -> world)."""
    return rpy_to_matrix(euler)


def yaw_rotate(xy: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Rotate (N,...,2) vectors by yaw (N,) about z (yaw frame -> world)."""
    c, s = yaw.cos(), yaw.sin()
    while c.dim() < xy.dim() - 1:
        c, s = c.unsqueeze(-1), s.unsqueeze(-1)
    x, y = xy[..., 0], xy[..., 1]
    return torch.stack([c * x - s * y, s * x + c * y], -1)


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a + torch.pi, 2 * torch.pi) - torch.pi


@dataclass
class PhaseBatch:
    """N support phases. Shapes: euler (N,3) rad, position (N,3) m, velocity (N,3) m/s (world),
    feet (N,4,3) m, contacts (N,4) bool, t_elapsed (N,) s, t_switch (N,) s."""

    euler: torch.Tensor
    position: torch.Tensor
    velocity: torch.Tensor
    feet: torch.Tensor
    contacts: torch.Tensor
    t_elapsed: torch.Tensor
    t_switch: torch.Tensor

    @property
    def num(self) -> int:
        return self.position.shape[0]

    @property
    def yaw(self) -> torch.Tensor:
        return self.euler[:, 2]

    def rotation(self) -> torch.Tensor:
        return rotation_from_euler(self.euler)

    def select(self, index) -> "PhaseBatch":
        """The phases picked by a bool mask (N,) or an index tensor (as ``SupportPhase.select``)."""
        return PhaseBatch(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def clone(self) -> "PhaseBatch":
        return PhaseBatch(**{f.name: getattr(self, f.name).clone() for f in fields(self)})

    def assign(self, mask: torch.Tensor, other: "PhaseBatch") -> None:
        """In place: rows where ``mask`` (N,) is true take ``other``'s rows (same N)."""
        for f in fields(self):
            dst, src = getattr(self, f.name), getattr(other, f.name)
            m = mask.view(-1, *([1] * (dst.dim() - 1)))
            dst.copy_(torch.where(m, src, dst))

    def set_rows(self, idx: torch.Tensor, other: "PhaseBatch") -> None:
        """In place: rows ``idx`` (M,) take ``other``'s M rows."""
        for f in fields(self):
            getattr(self, f.name)[idx] = getattr(other, f.name)

    def to_support_phase(self):
        """The project's ``SupportPhase`` (deepgait_warp.phases) for the feasibility check."""
        from deepgait_warp.phases import SupportPhase

        return SupportPhase(
            base_rotation=self.rotation(),
            base_position=self.position,
            base_velocity=self.velocity,
            feet=self.feet,
            contacts=self.contacts,
            t_elapsed=self.t_elapsed,
            t_switch=self.t_switch,
        )
