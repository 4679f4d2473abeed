"""The interface every physics backend implements.

State lives in the backend as (N, ...) arrays exposed as torch views (zero-copy):
``qpos`` (N, nq) [base xyz, base quat wxyz, 12 joints in model order], ``qvel`` (N, nv)
[base linear velocity (world), base angular velocity (base frame), 12 joint rates],
``sensordata`` (N, nsensordata) (values of the last physics step, see docs/sim.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import torch


class SimulationError(RuntimeError):
    """The physics cannot be trusted any more (contact buffer overflow, instability)."""


class Backend(ABC):
    name: str
    num_envs: int
    device: torch.device
    qpos: torch.Tensor
    qvel: torch.Tensor
    sensordata: torch.Tensor
    last_core_s: float = 0.0  # seconds of the last step() spent in the engine (C rollout / kernel launches)

    @abstractmethod
    def step(self, ctrl: torch.Tensor, nsteps: int) -> None:
        """Hold actuator targets ``ctrl`` (N, nu) for ``nsteps`` physics steps."""


    @abstractmethod
    def set_state(self, ids: np.ndarray, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Overwrite the state of robots ``ids`` (others untouched)."""

    @abstractmethod
    def set_params(self, ids: np.ndarray, base_mass_kg: np.ndarray, shank_length_m: np.ndarray) -> None:
        """Set base mass and shank length of robots ``ids``."""

    @abstractmethod
    def refresh(self, ids: np.ndarray, ctrl: torch.Tensor) -> None:
        """Recompute sensordata of robots ``ids`` at their current state (others untouched)."""

