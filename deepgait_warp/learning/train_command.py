"""``deepgait train NAME``: one path for every registered environment (``deepgait_warp.envs``).

The run's settings come from the env's defaults, then a ``--config`` file (any run's
``config.toml``, or a hand-written part of one; ``run_config.py``), then the command's flags
where given. The env's command module supplies ``build_config(table, seed)``, which applies its
own flags; everything else (seed, iterations, the PPO table, resume, ``--init-from``, the run
folder) is handled here, the same way for every env.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from deepgait_warp.errors import UserInputError


def train_from_args(name: str, args, build_config: Callable[[dict, int], Any]) -> int:
    from deepgait_warp.config import to_dict
    from deepgait_warp.envs import env_spec
    from deepgait_warp.learning.init_from import resume_or_init_from
    from deepgait_warp.learning.run_config import (comparable_settings, merge_ppo, read_run_config,
                                                   run_config_document)
    from deepgait_warp.learning.trainer import train_policy

    spec = env_spec(name)
    config_path = args.config
    if config_path is None and args.resume and (Path(args.run_dir) / "config.toml").is_file():
        # A bare --resume continues the run with the settings it was started with (flags given
        # still override them, and a changed setting is refused below).
        config_path = str(Path(args.run_dir) / "config.toml")
    file = read_run_config(config_path, spec.name, sim_table=spec.has_sim_table)
    seed = args.seed if args.seed is not None else file.run.get("seed", file.env.get("seed", 0))
    iterations = args.iterations if args.iterations is not None else file.run.get("iterations")
    if iterations is None:
        raise UserInputError("--iterations: required; give it, or a --config whose [run] table has iterations")
    run_dir = Path(args.run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise UserInputError(f"--run-dir: {str(run_dir)!r} is a file; expected a folder")
    cfg = build_config(file.env, seed)
    ppo = merge_ppo(spec.make_train_config(), file.ppo)
    if args.steps_per_env is not None:
        ppo["num_steps_per_env"] = args.steps_per_env
    env_table = to_dict(cfg)
    sim_table = env_table.pop("sim") if spec.has_sim_table else None
    document = run_config_document(spec.name, env_table, ppo, {"seed": seed, "iterations": iterations}, sim_table)
    settings = comparable_settings(document)
    resume = resume_or_init_from(args, str(run_dir), settings, kind=spec.name, iterations=iterations)
    env = spec.make_env(cfg, seed)
    train_policy(env, ppo, run_dir, iterations, resume=resume, seed=seed, kind=spec.name,
                 resolved_config=settings, config_document=document)
    return 0
