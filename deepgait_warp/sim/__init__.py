"""Batched simulation: N ANYmal-B-like robots on one terrain (see docs/sim.md)."""

from deepgait_warp.sim.backends.base import SimulationError
from deepgait_warp.sim.pd import PDGains, pd_torque
from deepgait_warp.sim.sim import Sim
from deepgait_warp.sim.world import BACKENDS, DEFAULT_BACKEND, SimConfig

__all__ = ["BACKENDS", "DEFAULT_BACKEND", "PDGains", "Sim", "SimConfig", "SimulationError", "pd_torque"]
