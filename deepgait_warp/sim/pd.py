"""Joint-space PD: tau = clip(Kp (q* - q) - Kd qdot, -limit, +limit), zero target velocity.

The PD runs inside the physics at every physics step (400 Hz with the default 2.5 ms step)
as MuJoCo position actuators (``gainprm = Kp``, ``biasprm = (0, -Kp, -Kd)``,
``forcerange = +-limit``), with the implicit-fast integrator treating the damping term
implicitly. The controller holds its joint targets for ``decimation`` (4) physics steps,
i.e. 100 Hz. ``pd_torque`` is the same law in torch, for checks and for consumers.

Default gains Kp 400 N m/rad, Kd 8 N m s/rad: with Kp 80 (legged_gym's figure, meant
for an actuator network) the default stance sags 14 cm under its own weight; Kp 400 holds
the base within 2 cm of the kinematic stance height (see docs/sim.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class PDGains:
    kp_nm_per_rad: float = 400.0
    kd_nms_per_rad: float = 8.0
    effort_limit_nm: float = 80.0


def pd_torque(q: torch.Tensor, qd: torch.Tensor, q_target: torch.Tensor, gains: PDGains) -> torch.Tensor:
    tau = gains.kp_nm_per_rad * (q_target - q) - gains.kd_nms_per_rad * qd
    return tau.clamp(-gains.effort_limit_nm, gains.effort_limit_nm)
