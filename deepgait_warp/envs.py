"""The environment registry: name -> env class, default config, train config.

Read by the CLI (``deepgait train NAME``), the trainer's run configs (``learning/run_config.py``:
the config table is named after the env) and the registry smoke test (tests/test_envs.py). Its
entries are import paths, so reading the registry imports no simulator: the planner's modules
stay free of physics, and each env is imported only when it is built.

A new environment is one module with its env class (an rsl-rl ``VecEnv``) and a
``default_config(terrain, **tables)``, one ``train_config(num_steps_per_env)`` and one row here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable


def _load(path: str) -> Any:
    module, name = path.split(":")
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class EnvSpec:
    name: str                    # command target and config-table name
    env_class: str               # "module:Class"; built as Class(cfg, seed=seed)
    default_config: str          # "module:function": (terrain, **tables) -> config dataclass
    train_config: str            # "module:function": (num_steps_per_env=its default) -> rsl-rl train config
    has_sim_table: bool          # its config has a ``sim`` field, written as the run config's [sim]

    def make_config(self, terrain: str, **tables) -> Any:
        return _load(self.default_config)(terrain, **tables)

    def make_train_config(self, num_steps_per_env: int | None = None) -> dict:
        """The env's train config (its own rollout length unless ``num_steps_per_env`` is given)."""
        make = _load(self.train_config)
        return make() if num_steps_per_env is None else make(num_steps_per_env=num_steps_per_env)

    def make_env(self, cfg, seed: int = 0):
        return _load(self.env_class)(cfg, seed=seed)

    @property
    def env_type(self) -> Callable:
        return _load(self.env_class)


ENVS: dict[str, EnvSpec] = {spec.name: spec for spec in (
    # The Gait Planner MDP: support phases checked by the transition LP, no physics.
    EnvSpec("planner", "deepgait_warp.planner.env:PlannerEnv", "deepgait_warp.planner.config:default_config",
            "deepgait_warp.planner.policy:planner_train_cfg", has_sim_table=False),
    # The Gait Controller MDP: batched robots in physics tracking phase plans.
    EnvSpec("controller", "deepgait_warp.controller.env:ControllerEnv", "deepgait_warp.controller.config:default_config",
            "deepgait_warp.controller.policy:controller_train_cfg", has_sim_table=True),
)}


def env_spec(name: str) -> EnvSpec:
    if name not in ENVS:
        from deepgait_warp.errors import UserInputError

        raise UserInputError(f"env: {name!r} is unknown; expected one of {', '.join(ENVS)}")
    return ENVS[name]
