"""The interface every physics backend (engine) implements: ``PhysicsBackend``, a typed protocol.

State lives in the backend as (N, ...) arrays exposed as torch views (zero-copy):
``qpos`` (N, nq) [base xyz, base quat wxyz, 12 joints in model order], ``qvel`` (N, nv)
[base linear velocity (world), base angular velocity (base frame), 12 joint rates],
``sensordata`` (N, nsensordata) (values of the last physics step, see docs/sim.md).
``layout`` says where each quantity sits in those rows (``sim.world.ModelLayout``); ``Sim`` and
the state kernel read every index from it, so an engine whose model orders things differently
only has to report its own layout.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
import torch

if TYPE_CHECKING:
    from deepgait_warp.sim.world import ModelLayout


class SimulationError(RuntimeError):
    """The physics cannot be trusted any more (contact buffer overflow, instability)."""


@runtime_checkable
class PhysicsBackend(Protocol):
    """Attributes: ``name`` (the registry name), ``num_envs`` (N robots), ``device`` (where
    ``qpos``/``qvel``/``sensordata`` live), ``layout`` (indices into them), ``last_core_s``
    (seconds of the last ``step`` spent inside the engine, for the benchmarks)."""

    name: str
    num_envs: int
    device: torch.device
    layout: "ModelLayout"
    qpos: torch.Tensor
    qvel: torch.Tensor
    sensordata: torch.Tensor
    last_core_s: float

    def step(self, ctrl: torch.Tensor, nsteps: int) -> None:
        """Hold actuator targets ``ctrl`` (N, nu) for ``nsteps`` physics steps."""

    def set_state(self, ids: np.ndarray, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Overwrite the state of robots ``ids`` (others untouched)."""

    def set_params(self, ids: np.ndarray, base_mass_kg: np.ndarray, shank_length_m: np.ndarray) -> None:
        """Set base mass and shank length of robots ``ids``."""

    def refresh(self, ids: np.ndarray, ctrl: torch.Tensor) -> None:
        """Recompute sensordata of robots ``ids`` at their current state (others untouched)."""
