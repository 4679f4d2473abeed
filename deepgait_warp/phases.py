"""Support phases: the paper's Eq. (1), batched.

A support phase is Φ = (R_B, r_B, v_B, r_F, c_F, t_E, t_S): the base attitude, position
and linear velocity, the four foot positions, which feet are in contact, the time elapsed
since the switch to this contact configuration (t_E) and the time left until the next
switch (t_S). The phase describes the robot at one instant inside the window
[t − t_E, t + t_S] during which the contact set ``contacts`` holds (paper Fig. 2b).

Everything is in the world frame (x forward, y left, z up), metres, seconds, m/s.
Feet are ordered LF, RF, LH, RH. A foot's position is its contact point on the terrain.

``SupportPhase`` holds N phases as torch tensors with leading dimension N. Its JSON form
(one phase) is::

    {"base_position": [x, y, z], "base_rpy": [roll, pitch, yaw], "base_velocity": [vx, vy, vz],
     "feet": [[x, y, z], [x, y, z], [x, y, z], [x, y, z]], "contacts": [1, 1, 1, 0],
     "t_elapsed": 0.3, "t_switch": 0.6}

``base_rpy`` is in rad, the rotation R = Rz(yaw) Ry(pitch) Rx(roll). Parsing is strict:
missing or extra fields, wrong lengths, non-finite numbers and negative durations raise a
``UserInputError`` that names the field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.frames import matrix_to_rpy, rpy_to_matrix, yaw_of_matrix

NUM_FEET = 4
JSON_FIELDS = ("base_position", "base_rpy", "base_velocity", "feet", "contacts", "t_elapsed", "t_switch")


@dataclass
class SupportPhase:
    """N support phases (paper Eq. 1), world frame, SI units; see the module doc."""

    base_rotation: torch.Tensor  # (N,3,3) R_B, base -> world
    base_position: torch.Tensor  # (N,3) r_B, m
    base_velocity: torch.Tensor  # (N,3) v_B, m/s
    feet: torch.Tensor  # (N,4,3) r_F, contact points, m, order LF RF LH RH
    contacts: torch.Tensor  # (N,4) bool c_F, True = closed contact
    t_elapsed: torch.Tensor  # (N,) t_E, s since the switch to this contact set
    t_switch: torch.Tensor  # (N,) t_S, s until the next switch

    def __post_init__(self) -> None:
        n = self.base_position.shape[0]
        shapes = {
            "base_rotation": (n, 3, 3), "base_position": (n, 3), "base_velocity": (n, 3),
            "feet": (n, NUM_FEET, 3), "contacts": (n, NUM_FEET), "t_elapsed": (n,), "t_switch": (n,),
        }
        for name, shape in shapes.items():
            value = getattr(self, name)
            if tuple(value.shape) != shape:
                raise ValueError(f"SupportPhase.{name}: shape {tuple(value.shape)}, expected {shape}")
        if self.contacts.dtype != torch.bool:
            self.contacts = self.contacts.bool()

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_rpy(cls, base_rpy, base_position, base_velocity, feet, contacts, t_elapsed, t_switch,
                 dtype: torch.dtype = torch.float64) -> "SupportPhase":
        """Build from roll/pitch/yaw (rad); array-likes are converted to tensors of ``dtype``."""
        as_t = lambda v: torch.as_tensor(v, dtype=dtype)  # noqa: E731
        rpy = as_t(base_rpy).reshape(-1, 3)
        return cls(rpy_to_matrix(rpy), as_t(base_position).reshape(-1, 3), as_t(base_velocity).reshape(-1, 3),
                   as_t(feet).reshape(-1, NUM_FEET, 3), torch.as_tensor(contacts).reshape(-1, NUM_FEET).bool(),
                   as_t(t_elapsed).reshape(-1), as_t(t_switch).reshape(-1))

    # --- views --------------------------------------------------------------------------
    def __len__(self) -> int:
        return self.base_position.shape[0]

    def rpy(self) -> torch.Tensor:
        """(N,3) roll, pitch, yaw in rad."""
        return matrix_to_rpy(self.base_rotation)

    def yaw(self) -> torch.Tensor:
        """(N,) heading in rad: the angle of the base x axis projected on the ground."""
        return yaw_of_matrix(self.base_rotation)

    def num_contacts(self) -> torch.Tensor:
        """(N,) number of stance feet."""
        return self.contacts.sum(-1)

    def _map(self, fn) -> "SupportPhase":
        return SupportPhase(**{f.name: fn(getattr(self, f.name)) for f in dataclasses.fields(self)})

    def select(self, index) -> "SupportPhase":
        """The phases picked by a bool mask (N,), an index tensor or a slice."""
        if isinstance(index, int):
            index = slice(index, index + 1)
        return self._map(lambda t: t[index])

    index = select  # alias: phases.index(mask)

    def to(self, device=None, dtype: torch.dtype | None = None) -> "SupportPhase":
        """Move to ``device``; ``dtype`` converts the float fields (contacts stay bool)."""
        return self._map(lambda t: t.to(device=device, dtype=dtype if (dtype and t.is_floating_point()) else None))

    def clone(self) -> "SupportPhase":
        return self._map(lambda t: t.clone())

    @staticmethod
    def cat(phases: list["SupportPhase"]) -> "SupportPhase":
        """Concatenate along the batch dimension."""
        if not phases:
            raise ValueError("SupportPhase.cat: empty list")
        names = [f.name for f in dataclasses.fields(SupportPhase)]
        return SupportPhase(**{n: torch.cat([getattr(p, n) for p in phases]) for n in names})

    # --- JSON ---------------------------------------------------------------------------
    def to_json(self) -> list[dict]:
        """One JSON-ready dict per phase (the module doc's form)."""
        rpy = self.rpy()
        out = []
        for i in range(len(self)):
            out.append({
                "base_position": self.base_position[i].tolist(),
                "base_rpy": rpy[i].tolist(),
                "base_velocity": self.base_velocity[i].tolist(),
                "feet": self.feet[i].tolist(),
                "contacts": [int(c) for c in self.contacts[i].tolist()],
                "t_elapsed": float(self.t_elapsed[i]),
                "t_switch": float(self.t_switch[i]),
            })
        return out

    @classmethod
    def from_json(cls, items: list[dict] | dict, where: str = "phase") -> "SupportPhase":
        """Parse one phase dict or a list of them (strict; errors name ``where[i].field``)."""
        if isinstance(items, dict):
            items = [items]
            wheres = [where]
        else:
            if not isinstance(items, list) or not items:
                raise UserInputError(f"{where}: expected a non-empty list of phases")
            wheres = [f"{where}[{i}]" for i in range(len(items))]
        parsed = [parse_phase_dict(d, w) for d, w in zip(items, wheres)]
        cols = {k: [p[k] for p in parsed] for k in JSON_FIELDS}
        return cls.from_rpy(cols["base_rpy"], cols["base_position"], cols["base_velocity"], cols["feet"],
                            cols["contacts"], cols["t_elapsed"], cols["t_switch"])


def _number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserInputError(f"{where}: expected a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise UserInputError(f"{where}: expected a finite number, got {v!r}")
    return v


def _vector(v: Any, length: int, where: str) -> list[float]:
    if not isinstance(v, (list, tuple)):
        raise UserInputError(f"{where}: expected a list of {length} numbers, got {v!r}")
    if len(v) != length:
        raise UserInputError(f"{where}: expected {length} values, got {len(v)}")
    return [_number(x, f"{where}[{i}]") for i, x in enumerate(v)]


def parse_phase_dict(data: Any, where: str = "phase") -> dict:
    """Validate one JSON phase; returns plain lists/floats. Raises UserInputError naming the field."""
    if not isinstance(data, dict):
        raise UserInputError(f"{where}: expected an object with fields {', '.join(JSON_FIELDS)}")
    extra = sorted(set(data) - set(JSON_FIELDS))
    if extra:
        raise UserInputError(f"{where}.{extra[0]}: unknown field; allowed: {', '.join(JSON_FIELDS)}")
    missing = [k for k in JSON_FIELDS if k not in data]
    if missing:
        raise UserInputError(f"{where}.{missing[0]}: missing field")
    out: dict = {}
    for k in ("base_position", "base_rpy", "base_velocity"):
        out[k] = _vector(data[k], 3, f"{where}.{k}")
    feet = data["feet"]
    if not isinstance(feet, (list, tuple)) or len(feet) != NUM_FEET:
        raise UserInputError(f"{where}.feet: expected 4 positions [x, y, z] (LF, RF, LH, RH)")
    out["feet"] = [_vector(f, 3, f"{where}.feet[{i}]") for i, f in enumerate(feet)]
    contacts = data["contacts"]
    if not isinstance(contacts, (list, tuple)) or len(contacts) != NUM_FEET:
        raise UserInputError(f"{where}.contacts: expected 4 values 0 or 1 (LF, RF, LH, RH)")
    for i, c in enumerate(contacts):
        if not (isinstance(c, bool) or (isinstance(c, int) and c in (0, 1))):
            raise UserInputError(f"{where}.contacts[{i}]: expected 0 or 1, got {c!r}")
    out["contacts"] = [bool(c) for c in contacts]
    for k in ("t_elapsed", "t_switch"):
        v = _number(data[k], f"{where}.{k}")
        if v < 0.0:
            raise UserInputError(f"{where}.{k}: negative duration {v!r}; expected a value >= 0 s")
        out[k] = v
    return out
