"""Physics backends (engines) behind one typed interface (``base.PhysicsBackend``), by name.

A new engine is one module here implementing ``PhysicsBackend`` plus one row of ``REGISTRY``;
``Sim``, ``deepgait sim`` and the config's choices read the names from it.
"""

from __future__ import annotations

import importlib

# name -> "module:class", imported only when that engine is built.
REGISTRY: dict[str, str] = {
    "mujoco_c": "deepgait_warp.sim.backends.mujoco_c:MujocoCBackend",
    "mujoco_warp": "deepgait_warp.sim.backends.mujoco_warp:MujocoWarpBackend",
    "newton": "deepgait_warp.sim.backends.newton_mujoco:NewtonBackend",
}
BACKENDS = tuple(REGISTRY)
DEFAULT_BACKEND = "mujoco_c"
# The engine each device gets when none is named: on the CPU the fastest one measured here (MuJoCo
# C's native rollout threads), on CUDA Newton (thousands of worlds in one captured graph).
# docs/sim.md, "Backends", has the figures.
DEFAULT_BACKEND_ON = {"cpu": "mujoco_c", "cuda": "newton"}
CPU_ONLY_BACKENDS = ("mujoco_c",)


def default_backend(device: str | None) -> str:
    """The engine used on ``device`` ("cpu", "cuda" or "cuda:i"; None is the CPU) unless one is named."""
    return DEFAULT_BACKEND_ON["cuda" if device and str(device).startswith("cuda") else "cpu"]


def make_backend(name: str, terrain, cfg, num_envs: int):
    """The engine ``name`` with ``num_envs`` robots on ``terrain`` (a ``PhysicsBackend``)."""
    if name not in REGISTRY:
        from deepgait_warp.errors import UserInputError

        raise UserInputError(f"backend: {name!r} is unknown; expected one of {', '.join(BACKENDS)}")
    module, cls = REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)(terrain, cfg, num_envs)
