"""``deepgait train|eval|bench controller``: train, evaluate and benchmark the gait controller.

    deepgait train controller --terrain flat_world --num-envs 64 --iterations 300 --run-dir runs/gc [--resume]
                              [--plans FILE.npz [--plans-share 0.5] | --plan-preset NAME]
                              [--action-base model_based --action-scale 0.1]
    deepgait eval controller [--controller policy|zero|model_based] [--policy FILE] --terrain flat_world
                             --episodes 32 [--plans FILE.npz | --plan-preset NAME] [--no-baselines] [--json]
    deepgait bench controller [--num-envs 64] [--json]

``train``, ``eval`` and ``bench`` are groups shared with other parts (the planner); this
module adds its ``controller`` target to them through the cli's register_<group> hooks.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import add_init_from_argument, int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.sim.backends import BACKENDS, CPU_ONLY_BACKENDS


def _share(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; expected a share in [0, 1]") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{value} is out of range; expected a share in [0, 1]")
    return value


def _common(p, default_envs: int | None = None, train: bool = False) -> None:
    """``default_envs``: this command's robot count when neither flag nor config sets one
    (None: the config's default)."""
    from deepgait_warp.controller.config import ControllerEnvConfig

    shown = default_envs or ControllerEnvConfig().num_envs
    p.add_argument("--terrain", default=None, help="terrain scenario name (default flat_world)")
    p.add_argument("--terrain-seed", type=int_at_least(0), default=None,
                   help="layout seed of the terrain (default 0; plan files say theirs): held-out layouts")
    p.add_argument("--num-envs", type=int_at_least(1), default=None, help=f"parallel robots (default {shown})")
    p.add_argument("--device", default=None, choices=("cpu", "cuda"), help="simulation/learning device (default cpu)")
    p.add_argument("--backend", default=None, choices=BACKENDS,
                   help="physics engine (default: the config's; mujoco_c on cpu, newton on cuda)")
    p.add_argument("--seed", type=int_at_least(0), default=None if train else 0, help="random seed (default 0)")
    p.add_argument("--config", default=None, metavar="FILE.toml",
                   help="a run config (a controller run's config.toml repeats that run) or a TOML file with some "
                        "of its tables: [controller] env settings, [sim] physics" + (", [run] seed/iterations, [ppo]"
                                                                                      if train else "")
                        + "; flags given override it")
    p.set_defaults(default_num_envs=default_envs)


def register_train(train_subparsers) -> None:
    from deepgait_warp.controller.action_base import ACTION_BASES

    t = train_subparsers.add_parser("controller", help="train the gait controller with PPO (rsl-rl)")
    _common(t, train=True)
    t.add_argument("--iterations", type=int_at_least(1), default=None,
                   help="total PPO iterations of the run (a resumed run continues to this total); required "
                        "unless --config gives [run] iterations")
    t.add_argument("--run-dir", required=True, help="run folder (checkpoints, TensorBoard, config.toml, policy.onnx)")
    t.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its last checkpoint")
    t.add_argument("--steps-per-env", type=int_at_least(1), default=None,
                   help="rollout length per iteration (default 24)")
    add_init_from_argument(t, "controller", "e.g. under changed env settings")
    t.add_argument("--plans", default=None, metavar="FILE.npz",
                   help="also train on planner rollouts from this file (deepgait plans export)")
    t.add_argument("--plans-share", type=_share, default=None,
                   help="share of resets that draw a plan from --plans (default 0.5; the rest: the cyclic generator)")
    _plan_and_limits(t)
    t.add_argument("--action-base", default=None, choices=ACTION_BASES,
                   help="what the actions move: the default stance (the paper's policy; the config's default), "
                        "the model-based controller's joint targets (a residual policy), or those of the "
                        "controller following the planner's base poses (planned_base: needs --plans FILE "
                        "--plans-share 1, the controller deployed under the planner)")
    t.add_argument("--action-scale", type=float, default=None,
                   help="rad per unit action (default: the config's, 0.5; about 0.1 suits a residual policy)")
    t.set_defaults(func=cmd_train)


def _plan_and_limits(p) -> None:
    from deepgait_warp.controller.config import plan_presets

    p.add_argument("--plan-preset", default=None, choices=tuple(plan_presets()),
                   help="cyclic plans of these settings (default: the [controller.plan] table or 'training')")
    p.add_argument("--torque-limit-nm", type=float, default=None,
                   help="joint torque limit in N m (default: the config's, 40)")
    p.add_argument("--region", default=None,
                   help="robots spawn in this named region of the terrain (e.g. temple_ascent: stairs, bridge)")


def register_eval(eval_subparsers) -> None:
    from deepgait_warp.controller.evaluate import CONTROLLERS

    e = eval_subparsers.add_parser("controller", help="foothold tracking of a gait controller, beside baselines "
                                                      "on the same plans")
    _common(e, 16)
    e.add_argument("--controller", default="policy", choices=CONTROLLERS,
                   help="what tracks the plans: a learned policy (default), zero actions (the default stance "
                        "held), the model-based controller, or (plans from --plans) the model-based controller "
                        "following the planner's base poses")
    e.add_argument("--policy", default=None, help="a .pt checkpoint or .onnx file (default: the shipped flat-world policy)")
    e.add_argument("--episodes", type=int_at_least(1), default=16, help="episodes to run (default 16)")
    e.add_argument("--no-baselines", action="store_true",
                   help="evaluate --controller alone (default: zero actions and the model-based controller "
                        "beside it, same plans and seeds)")
    e.add_argument("--plans", default=None, metavar="FILE.npz",
                   help="track planner rollouts from this file (deepgait plans export) instead of cyclic plans")
    _plan_and_limits(e)
    e.add_argument("--json", action="store_true", help="print the metrics as JSON")
    e.set_defaults(func=cmd_eval)


def register_bench(bench_subparsers) -> None:
    b = bench_subparsers.add_parser("controller", help="controller env overhead vs bare physics step time")
    _common(b)
    b.add_argument("--steps", type=int_at_least(1), default=100, help="timed steps (default 100)")
    b.add_argument("--json", action="store_true", help="print the figures as JSON")
    b.set_defaults(func=cmd_bench)


# --------------------------------------------------------------------------- helpers
def env_config(args, table: dict | None = None):
    """The env config: the defaults, then ``table`` (the --config file's [controller] table with its
    [sim] as ``sim``; read here when not given), then the flags given."""
    import dataclasses

    from deepgait_warp.controller.config import default_config, with_device, with_torque_limit

    if table is None:
        from deepgait_warp.learning.run_config import read_run_config

        table = read_run_config(args.config, "controller", sim_table=True).env
    terrain = args.terrain or table.get("terrain", "flat_world")
    _check_terrain(terrain)
    tables = {k: v for k, v in table.items() if k != "terrain"}
    num_envs = args.num_envs or table.get("num_envs", args.default_num_envs)
    if num_envs is not None:
        tables["num_envs"] = num_envs
    if getattr(args, "terrain_seed", None) is not None:
        tables["terrain_seed"] = args.terrain_seed
    cfg = default_config(terrain, **tables)
    backend = getattr(args, "backend", None)
    if backend is not None:
        if backend in CPU_ONLY_BACKENDS and args.device not in (None, "cpu"):
            raise UserInputError(f"--backend: {backend!r} runs on cpu only; expected newton or mujoco_warp "
                                 f"with --device {args.device}")
        cfg = dataclasses.replace(cfg, sim=dataclasses.replace(cfg.sim, backend=backend))
    if args.device is not None:
        cfg = with_device(cfg, args.device)
    cfg = _with_plans(cfg, args)
    preset = getattr(args, "plan_preset", None)
    if preset is not None:
        from deepgait_warp.controller.config import plan_presets

        cfg = dataclasses.replace(cfg, plan=dataclasses.replace(
            plan_presets()[preset], library_path=cfg.plan.library_path, library_share=cfg.plan.library_share))
    limit = getattr(args, "torque_limit_nm", None)
    if limit is not None:
        if not 1.0 <= limit <= 1000.0:
            raise UserInputError(f"--torque-limit-nm: {limit!r} is out of range; expected 1 to 1000 N m")
        cfg = with_torque_limit(cfg, limit)
    if getattr(args, "action_base", None) is not None:
        cfg = dataclasses.replace(cfg, action_base=args.action_base)
    scale = getattr(args, "action_scale", None)
    if scale is not None:
        if not 0.01 <= scale <= 5.0:
            raise UserInputError(f"--action-scale: {scale!r} is out of range; expected 0.01 to 5 rad")
        cfg = dataclasses.replace(cfg, action_scale=scale)
    region = getattr(args, "region", None)
    if region is not None:
        cfg = dataclasses.replace(cfg, spawn_region=_check_region(cfg.terrain, region))
    if cfg.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise UserInputError("--device: 'cuda' is not available on this machine; expected 'cpu'")
    return cfg


def _with_plans(cfg, args):
    """--plans / --plans-share into cfg.plan (train: share 0.5 unless given; eval: 1.0). The path is
    stored absolute, so the run's config.toml still finds the file from elsewhere."""
    import dataclasses

    plans, share = getattr(args, "plans", None), getattr(args, "plans_share", None)
    if plans is None:
        if share is not None:
            raise UserInputError("--plans-share: needs --plans FILE.npz; expected both or neither")
        return cfg
    path = Path(plans)
    if not path.is_file():
        raise UserInputError(f"--plans: {plans!r} does not exist; expected a .npz file from 'deepgait plans export'")
    if share is None:
        share = 0.5 if hasattr(args, "plans_share") else 1.0
    plan = dataclasses.replace(cfg.plan, library_path=str(path.resolve()), library_share=share)
    return dataclasses.replace(cfg, plan=plan)


def _check_terrain(name: str) -> None:
    from deepgait_warp.terrain.scenario import scenario_names

    names = scenario_names()
    if name not in names:
        raise UserInputError(f"--terrain: {name!r} is unknown; expected one of {', '.join(names)}")


def _check_region(terrain: str, region: str) -> str:
    from deepgait_warp.sim.world import resolve_terrain

    names = sorted(resolve_terrain(terrain).regions)
    if region not in names:
        raise UserInputError(f"--region: {region!r} is not a region of {terrain}; expected one of "
                             f"{', '.join(names) or '(none)'}")
    return region


# --------------------------------------------------------------------------- commands
def _cpu_threads(cfg) -> None:
    """Small-tensor torch work gains nothing from threads; leave the cores to the physics."""
    if cfg.device == "cpu":
        import torch

        torch.set_num_threads(1)


def cmd_train(args) -> int:
    from deepgait_warp.learning.train_command import train_from_args

    def build_config(table: dict, seed: int):
        cfg = env_config(args, table)
        _cpu_threads(cfg)
        return cfg

    return train_from_args("controller", args, build_config)


def _load(path: str | None):
    from deepgait_warp.controller.evaluate import load_controller_policy

    return load_controller_policy(path)


# The figures `deepgait eval controller` prints per row (JSON carries every metric).
_PRINTED = (("footholds within 5 cm", "footholds_within_5cm", "{:.1%}"),
            ("planned touchdowns", "planned_touchdowns", "{}"),
            ("misses", "touchdown_misses", "{}"),
            ("unplanned", "unplanned_touchdowns", "{}"),
            ("error median", "touchdown_error_median_m", "{:.3f} m"),
            ("error p90", "touchdown_error_p90_m", "{:.3f} m"),
            ("clearance", "swing_clearance_m", "{:.3f} m"),
            ("contact agreement", "contact_schedule_agreement", "{:.1%}"),
            ("falls/min", "falls_per_minute", "{:.2f}"),
            ("torque rms", "joint_torque_rms_nm", "{:.1f} N m"),
            ("torque peak", "joint_torque_peak_nm", "{:.1f} N m"))


def _controller(name: str, policy_path: str | None):
    """(what evaluate() takes, its label) for a --controller name."""
    from deepgait_warp.controller.model_based import ModelBasedController

    if name == "zero":
        return None, "zero actions"
    if name == "model_based":
        return ModelBasedController(), "model-based"
    if name == "planned_base":
        from deepgait_warp.controller.planned_base import PlannedBaseController

        return PlannedBaseController(), "model-based on the planner's base"
    from deepgait_warp.controller.model_based import as_env_controller

    policy = _load(policy_path)
    return as_env_controller(policy), str(policy.source)


def _format(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return fmt.format(value)


def cmd_eval(args) -> int:
    from deepgait_warp.controller.env import ControllerEnv
    from deepgait_warp.controller.evaluate import CONTROLLERS, evaluate

    if args.policy is not None and args.controller != "policy":
        raise UserInputError(f"--policy: not allowed with --controller {args.controller}; expected --controller policy")
    cfg = env_config(args)
    _cpu_threads(cfg)
    rows = []
    with quiet_stdout(args.json):
        env = ControllerEnv(cfg, seed=args.seed)
        with_bases = env.plan_library is not None and env.plan_library.has_base_poses and cfg.plan.library_share >= 1.0
        if args.controller == "planned_base" and not with_bases:
            raise UserInputError("--controller planned_base: follows the planner's base poses; expected --plans FILE "
                                 "from a current 'deepgait plans export' (a file with base poses)")
        names = [args.controller] + ([] if args.no_baselines else
                                     [c for c in CONTROLLERS if c != args.controller and (with_bases or c != "planned_base")])
        controllers = [(name, *_controller(name, args.policy)) for name in names]
        for name, controller, label in controllers:
            row = {"controller": name, "policy": label, **evaluate(controller, cfg, args.episodes, seed=args.seed, env=env)}
            rows.append({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()})
    out = {"terrain": cfg.terrain, "backend": cfg.sim.backend, "seed": args.seed, "episodes": rows[0]["episodes"],
           "plans": cfg.plan.library_path or None, "plans_share": cfg.plan.library_share,
           "plan_preset": args.plan_preset, "joint_torque_limit_nm": cfg.joint_torque_limit_nm, "rows": rows}
    if args.json:
        print(json.dumps(out, indent=2))  # NaN (e.g. no touchdowns) becomes null
        return 0
    plans = (f"{100 * cfg.plan.library_share:.0f} % from {cfg.plan.library_path}" if cfg.plan.library_path
             else f"cyclic ({args.plan_preset or 'config'})")
    print(f"gait controllers on {cfg.terrain}: {out['episodes']} episodes each, seed {args.seed}, plans {plans}, "
          f"torque limit {cfg.joint_torque_limit_nm:g} N m (same plans and starts for every row)")
    for row in rows:
        figures = ", ".join(f"{label} {_format(row.get(key), fmt)}" for label, key, fmt in _PRINTED)
        print(f"  {row['policy']}: {figures}")
    return 0


def cmd_bench(args) -> int:
    from deepgait_warp.controller.bench import run_bench

    cfg = env_config(args)
    _cpu_threads(cfg)
    with quiet_stdout(args.json):
        out = run_bench(cfg, steps=args.steps, seed=args.seed)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        parts = ", ".join(f"{k} {v:.2f} ms" for k, v in out["parts_ms"].items())
        print(f"controller env, {out['num_envs']} robots ({out['device']}): physics "
              f"{out['physics_step_ms']:.2f} ms/step, env step {out['env_step_ms']:.2f} ms/step -> overhead "
              f"{100 * out['overhead_share']:.1f} % of physics (goal <= 30 %)")
        print(f"  parts: {parts}")
    return 0
