"""Scenario files (terrains/NAME.toml) -> validated configs -> Terrain.

A scenario file::

    kind = "temple_ascent"        # a key of TERRAIN_KINDS
    seed = 0                      # default seed (``--seed`` / ``seed=`` overrides it)
    description = "..."           # optional, shown by ``deepgait terrain list``
    [params]                      # the kind's config; omitted keys take the defaults
    width_m = 4.0
    [params.stairs_up]
    riser_m = 0.12

The scenario files live in the package's ``scenarios`` folder (a link to the repository's
``terrains/``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from deepgait_warp.config import from_dict, to_dict
from deepgait_warp.errors import UserInputError
from deepgait_warp.terrain.kinds import TERRAIN_KINDS
from deepgait_warp.terrain.terrain import Terrain, terrain_from_mesh

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
_TOP_KEYS = ("description", "kind", "params", "seed")
MAX_SEED = 2**63 - 1


@dataclass
class Scenario:
    name: str
    kind: str
    seed: int
    description: str
    config: Any

    def to_dict(self) -> dict:
        """Fully resolved scenario, ready for ``config.dump_toml``."""
        return {"kind": self.kind, "seed": self.seed, "description": self.description,
                "params": to_dict(self.config)}


def scenario_names() -> tuple[str, ...]:
    """The names of the scenarios (terrains/*.toml): the one list of terrain names every command,
    config and test reads."""
    return tuple(sorted(path.stem for path in SCENARIO_DIR.glob("*.toml")))


def list_scenarios() -> dict[str, str]:
    """Scenario name -> one-line description, for every terrains/*.toml."""
    out = {}
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        try:
            out[path.stem] = load_scenario(str(path)).description
        except UserInputError as exc:  # a broken file should not hide the others
            out[path.stem] = f"(invalid: {exc})"
    return out


def _resolve_path(name_or_path: str) -> Path:
    if name_or_path.endswith(".toml") or "/" in name_or_path or "\\" in name_or_path:
        return Path(name_or_path)
    path = SCENARIO_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        names = ", ".join(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
        raise UserInputError(f"terrain: unknown scenario {name_or_path!r}; expected one of {names} "
                             f"or a path to a .toml file")
    return path


def _check_seed(seed: Any, where: str) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise UserInputError(f"{where}: expected an integer in [0, {MAX_SEED}], got {seed!r}")
    return seed


def load_scenario(name_or_path: str, seed: int | None = None) -> Scenario:
    path = _resolve_path(str(name_or_path))
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise UserInputError(f"{path}: cannot read the file ({exc.strerror or exc}); "
                             f"expected a readable scenario .toml file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserInputError(f"{path}: not valid TOML ({exc}); expected a scenario file") from None
    name = path.stem
    unknown = sorted(set(data) - set(_TOP_KEYS))
    if unknown:
        raise UserInputError(f"{name}: unknown key {unknown[0]!r}; allowed keys: {', '.join(_TOP_KEYS)}")
    kind = data.get("kind")
    if kind not in TERRAIN_KINDS:
        raise UserInputError(f"{name}.kind: {kind!r} is not a terrain kind; expected one of "
                             f"{', '.join(TERRAIN_KINDS)}")
    file_seed = _check_seed(data.get("seed", 0), f"{name}.seed")
    seed = file_seed if seed is None else _check_seed(seed, "seed")
    description = data.get("description", TERRAIN_KINDS[kind].description)
    if not isinstance(description, str):
        raise UserInputError(f"{name}.description: expected a string, got {description!r}")
    config = from_dict(TERRAIN_KINDS[kind].config_cls, data.get("params", {}), where=f"{name}.params")
    return Scenario(name=name, kind=kind, seed=seed, description=description, config=config)


def build_terrain(scenario: Scenario) -> Terrain:
    kind = TERRAIN_KINDS[scenario.kind]
    mesh = kind.generate(scenario.config, np.random.default_rng(scenario.seed))
    return terrain_from_mesh(mesh, name=scenario.name, kind=scenario.kind, config=scenario.config,
                             seed=scenario.seed)


def load_terrain(name_or_path: str, seed: int | None = None) -> Terrain:
    """A scenario name (terrains/NAME.toml) or a path to a .toml file -> Terrain."""
    return build_terrain(load_scenario(name_or_path, seed))
