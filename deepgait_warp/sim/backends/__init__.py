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
}
BACKENDS = tuple(REGISTRY)
DEFAULT_BACKEND = "mujoco_c"


def make_backend(name: str, terrain, cfg, num_envs: int):
    """The engine ``name`` with ``num_envs`` robots on ``terrain`` (a ``PhysicsBackend``)."""
    if name not in REGISTRY:
        from deepgait_warp.errors import UserInputError

        raise UserInputError(f"backend: {name!r} is unknown; expected one of {', '.join(BACKENDS)}")
    module, cls = REGISTRY[name].split(":")
    return getattr(importlib.import_module(module), cls)(terrain, cfg, num_envs)
