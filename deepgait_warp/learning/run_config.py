"""A training run's ``config.toml``: one shape for every environment, read back by ``--config``.

    kind = "planner"                  # or "controller": the env registry's name
    package_version = "0.1.0"         # what wrote it
    git_commit = "3f2c...e1"          # the checkout's commit ("+dirty" with uncommitted changes)

    [run]                             # the command's settings
    seed = 0
    iterations = 300

    [planner]                         # the environment's config (table named after ``kind``),
    ...                               # nested tables as [planner.episode], [planner.lp], ...
    [sim]                             # controller runs: the physics (deepgait_warp.sim.SimConfig)
    ...
    [ppo]                             # the rsl-rl train config the run used
    num_steps_per_env = 16            # (--steps-per-env)
    ...

``deepgait train KIND --config FILE`` takes such a file (a run's own, or one a person wrote with
only some of the tables and keys): its values replace the defaults, and the command's flags,
where given, replace its values. So ``deepgait train KIND --config RUN/config.toml --run-dir NEW``
repeats RUN.
"""

from __future__ import annotations

import subprocess
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from deepgait_warp.errors import UserInputError

RUN_KEYS = ("seed", "iterations")
PROVENANCE_KEYS = ("kind", "package_version", "git_commit")


@dataclass
class RunConfigFile:
    """The tables of a ``--config`` file (each ``{}`` where the file has none)."""

    env: dict = field(default_factory=dict)
    ppo: dict = field(default_factory=dict)
    run: dict = field(default_factory=dict)


def git_commit() -> str:
    """The package checkout's commit, "+dirty" if it has uncommitted changes; "unknown" outside git."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "") if head else "unknown"


def run_config_document(kind: str, env: dict, ppo: dict, run: dict, sim: dict | None = None) -> dict:
    """The ``config.toml`` content of a run (plain data; ``None`` values are left out: TOML has no null)."""
    from deepgait_warp import __version__

    doc = {"kind": kind, "package_version": __version__, "git_commit": git_commit(),
           "run": {k: run[k] for k in RUN_KEYS if k in run}, kind: env}
    if sim is not None:
        doc["sim"] = sim
    doc["ppo"] = ppo
    return _drop_none(doc)


def _drop_none(value):
    if isinstance(value, dict):
        return {k: _drop_none(v) for k, v in value.items() if v is not None}
    return value


def read_run_config(path: str | None, kind: str, sim_table: bool = False, option: str = "--config") -> RunConfigFile:
    """The tables of the ``--config`` file ``path`` for a ``kind`` run (``None``: no file).

    ``sim_table``: the kind's config has a ``sim`` field, read from the file's top-level [sim].
    Anything else at the top level, a [run] key other than RUN_KEYS, or another kind's run config
    is a one-line ``UserInputError``.
    """
    if path is None:
        return RunConfigFile()
    p = Path(path)
    if not p.is_file():
        raise UserInputError(f"{option}: {str(p)!r} does not exist; expected a TOML file")
    try:
        doc = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserInputError(f"{option}: {str(p)!r} is not valid TOML ({exc})") from None
    if doc.get("kind", kind) != kind:
        raise UserInputError(f"{option}: {str(p)!r} is the config of a {doc['kind']!r} run; expected a {kind!r} one")
    tables = (kind, "run", "ppo") + (("sim",) if sim_table else ())
    allowed = PROVENANCE_KEYS + tables
    for key, value in doc.items():
        if key not in allowed:
            raise UserInputError(f"{option}: {str(p)!r} has an unknown top-level key {key!r}; "
                                 f"expected tables {', '.join(f'[{t}]' for t in tables)} (and {', '.join(PROVENANCE_KEYS)})")
        if key in tables and not isinstance(value, dict):
            raise UserInputError(f"{option}: {key!r} in {str(p)!r} must be a table [{key}]")
    run = dict(doc.get("run", {}))
    unknown = sorted(set(run) - set(RUN_KEYS))
    if unknown:
        raise UserInputError(f"{option}: [run] key {unknown[0]!r} is unknown; allowed keys: {', '.join(RUN_KEYS)}")
    for key in RUN_KEYS:
        value = run.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < (0 if key == "seed" else 1)):
            raise UserInputError(f"{option}: [run] {key} = {value!r}; expected an integer >= {0 if key == 'seed' else 1}")
    env = dict(doc.get(kind, {}))
    if sim_table and "sim" in doc:
        if "sim" in env:
            raise UserInputError(f"{option}: the physics is set twice ([{kind}.sim] and [sim]); keep [sim]")
        env["sim"] = doc["sim"]
    return RunConfigFile(env=env, ppo=dict(doc.get("ppo", {})), run=run)


def merge_ppo(defaults: dict, overrides: dict, where: str = "ppo") -> dict:
    """``defaults`` (an rsl-rl train config) with the [ppo] ``overrides`` merged key by key; a key
    the defaults do not have is a one-line ``UserInputError`` (a typo would otherwise be ignored)."""
    out = dict(defaults)
    for key, value in overrides.items():
        if key not in defaults:
            raise UserInputError(f"--config: [{where}] key {key!r} is unknown; allowed keys: {', '.join(sorted(defaults))}")
        if isinstance(defaults[key], dict):
            if not isinstance(value, dict):
                raise UserInputError(f"--config: [{where}.{key}] must be a table")
            out[key] = merge_ppo(defaults[key], value, f"{where}.{key}")
        else:
            out[key] = value
    return out


def comparable_settings(document: dict) -> dict:
    """What must not change when a run resumes: the document without its provenance and without
    the iteration total (a resumed run may go on to a larger one). Stored in the checkpoints'
    meta as ``env_config``."""
    out = {k: v for k, v in document.items() if k not in PROVENANCE_KEYS}
    out["run"] = {k: v for k, v in out.get("run", {}).items() if k != "iterations"}
    return out


def env_table_of(meta: dict | None, kind: str) -> dict:
    """The ``kind`` env config recorded in a checkpoint's meta, for every shape it was written in:
    ``{kind: table, ...}`` (``comparable_settings``), and the older flat planner table."""
    settings = (meta or {}).get("env_config") or {}
    if isinstance(settings.get(kind), dict):
        return settings[kind]
    return settings if kind == "planner" else {}


def training_seed_of(meta: dict | None) -> int | None:
    """The seed a checkpoint's run trained with, if recorded."""
    settings = (meta or {}).get("env_config") or {}
    seed = (settings.get("run") or {}).get("seed")
    return seed if seed is not None else settings.get("seed")
