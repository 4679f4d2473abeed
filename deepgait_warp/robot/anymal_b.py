"""Published figures of ANYbotics' ANYmal (B), read off its public description.

Source of the figures: ANYbotics' "anymal_b_simple_description" (BSD-3-Clause,
Copyright 2019 ANYbotics AG), as summarised in the project's shared robot notes. This
module holds numbers only; the project's own "ANYmal-B-like" model is written from them
(see ``deepgait_warp.robot``). Units: m, kg, kg m^2, rad. Frames: x forward, y left,
z up; all joint frames are parallel to the base at zero joint angles.

Legs are ordered LF, RF, LH, RH everywhere in the project; joints per leg HAA, HFE, KFE.
Other legs are the LF figures with sign flips: RF negates y, LH negates x, RH both.
"""

from __future__ import annotations

from dataclasses import dataclass

LEG_NAMES = ("LF", "RF", "LH", "RH")
JOINT_KINDS = ("HAA", "HFE", "KFE")
JOINT_NAMES = tuple(f"{leg}_{kind}" for leg in LEG_NAMES for kind in JOINT_KINDS)

# (sign_x, sign_y) of each leg relative to LF.
LEG_SIGNS = {"LF": (1.0, 1.0), "RF": (1.0, -1.0), "LH": (-1.0, 1.0), "RH": (-1.0, -1.0)}


def mirror(xyz: tuple[float, float, float], leg: str) -> tuple[float, float, float]:
    """An LF-frame vector mirrored onto ``leg`` by the sign flips above."""
    sx, sy = LEG_SIGNS[leg]
    return (sx * xyz[0], sy * xyz[1], xyz[2])


@dataclass(frozen=True)
class Link:
    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_diag: tuple[float, float, float]  # Ixx, Iyy, Izz about the CoM, kg m^2


@dataclass(frozen=True)
class AnymalBFigures:
    # Joint origins (LF), parent -> child.
    base_to_haa_m: tuple[float, float, float] = (0.277, 0.116, 0.0)
    haa_to_hfe_m: tuple[float, float, float] = (0.0635, 0.041, 0.0)
    hfe_to_kfe_m: tuple[float, float, float] = (0.0, 0.109, -0.25)
    kfe_to_adapter_m: tuple[float, float, float] = (0.1, -0.02, 0.0)
    adapter_to_foot_m: tuple[float, float, float] = (0.0, 0.0, -0.32125)

    base: Link = Link(16.7935, (-0.00196, -0.00141, 0.05021), (0.21739, 0.63943, 0.62414))
    hip: Link = Link(1.42462, (0.06452, -0.00379, -0.00015), (0.002430, 0.002303, 0.001981))
    thigh: Link = Link(1.63498, (-0.00390, 0.05423, -0.21458), (0.012037, 0.012064, 0.002494))
    shank: Link = Link(0.207204, (0.03082, -0.00462, 0.00089), (0.000210, 0.000676, 0.000545))
    adapter: Link = Link(0.140171, (0.0, 0.0, -0.24435), (0.0015994, 0.0015994, 0.0000544))

    # Collision primitives (LF frame of the named link).
    base_box_size_m: tuple[float, float, float] = (0.531, 0.27, 0.24)
    base_box_center_m: tuple[float, float, float] = (0.0, 0.0, 0.08)
    foot_radius_m: float = 0.031
    foot_sphere_above_foot_frame_m: float = 0.02325

    joint_velocity_limit_rad_s: float = 15.0
    joint_effort_limit_nm: float = 80.0
    joint_effort_continuous_nm: float = 40.0

    # Default "X" stance: HAA 0; HFE +0.4 front, -0.4 hind; KFE -0.8 front, +0.8 hind.
    stance_hfe_rad: float = 0.4
    stance_kfe_rad: float = -0.8
    stance_base_height_m: float = 0.50
    spawn_base_height_m: float = 0.60

    @property
    def total_mass_kg(self) -> float:
        legs = self.hip.mass_kg + self.thigh.mass_kg + self.shank.mass_kg + self.adapter.mass_kg
        return self.base.mass_kg + 4.0 * legs

    @property
    def shank_length_m(self) -> float:
        """KFE-to-foot distance in the sagittal plane (0.3365 m nominal)."""
        dx = self.kfe_to_adapter_m[0] + self.adapter_to_foot_m[0]
        dz = self.kfe_to_adapter_m[2] + self.adapter_to_foot_m[2]
        return (dx * dx + dz * dz) ** 0.5

    def default_joint_positions(self) -> tuple[float, ...]:
        """The 12 default-stance joint angles in JOINT_NAMES order."""
        q: list[float] = []
        for leg in LEG_NAMES:
            front = leg[1] == "F"
            q += [0.0, self.stance_hfe_rad if front else -self.stance_hfe_rad,
                  self.stance_kfe_rad if front else -self.stance_kfe_rad]
        return tuple(q)


ANYMAL_B = AnymalBFigures()
