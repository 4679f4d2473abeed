"""Physics backends behind one interface (see ``base.Backend``)."""

from __future__ import annotations


def make_backend(name: str, terrain, cfg, num_envs: int):
    if name == "mujoco_c":
        from deepgait_warp.sim.backends.mujoco_c import MujocoCBackend

        return MujocoCBackend(terrain, cfg, num_envs)
    if name == "mujoco_warp":
        from deepgait_warp.sim.backends.mujoco_warp import MujocoWarpBackend

        return MujocoWarpBackend(terrain, cfg, num_envs)
    from deepgait_warp.errors import UserInputError
    from deepgait_warp.sim.world import BACKENDS

    raise UserInputError(f"backend: {name!r} is unknown; expected one of {', '.join(BACKENDS)}")
