"""The planner's batched support-phase state (torch, no simulator).

A phase Φ = (R_B, r_B, v_B, r_F, c_F, t_E, t_S) (paper Eq. 1) is held here with the attitude as
Z-Y-X Euler angles (roll, pitch, yaw); ``to_support_phase`` converts to the project's exchange
type ``deepgait_warp.phases.SupportPhase``. Feet are ordered LF, RF, LH, RH; world-frame metres.

Why two phase types: the planner's MDP works in Euler angles (its actions are a change of yaw
and bounded roll/pitch, its observations and rewards read yaw) and edits phases in place
(``assign``), once per step for thousands of environments; ``SupportPhase`` is what the LP,
the plan files and the controller exchange, with the rotation matrix they all consume and a
strict JSON form. Converting at the one boundary (``to_support_phase``) keeps each side in
the form it computes with.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch

from deepgait_warp.frames import rpy_to_matrix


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
        return rpy_to_matrix(self.euler)

    def select(self, index) -> "PhaseBatch":
        """The phases picked by a bool mask (N,) or an index tensor (as ``SupportPhase.select``)."""
        return PhaseBatch(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @staticmethod
    def cat(batches: list["PhaseBatch"]) -> "PhaseBatch":
        """The phases of ``batches`` one after the other, in the first one's dtypes."""
        first = batches[0]
        out = {}
        for f in fields(first):
            dtype = getattr(first, f.name).dtype
            parts = [getattr(b, f.name) for b in batches]
            out[f.name] = torch.cat([p if p.dtype == dtype else p.to(dtype) for p in parts])
        return PhaseBatch(**out)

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
