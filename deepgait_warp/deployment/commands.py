"""``deepgait run``: the planner and the controller deployed together in physics (``evaluate.py``)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.robot.model import FRICTION_CONE, FRICTION_CONES, IMPRATIO_OF_CONE


def _names(text: str, allowed: tuple[str, ...], flag: str) -> tuple[str, ...]:
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    bad = [n for n in names if n not in allowed]
    if not names or bad:
        raise UserInputError(f"{flag}: {text!r} is not allowed; expected a comma-separated list of "
                             f"{', '.join(allowed)}")
    return names


def register(subparsers) -> None:
    from deepgait_warp.deployment.evaluate import CONTROLLERS, DEPLOY_EVAL_SEED, PLANNERS
    from deepgait_warp.planner.commands import add_retry_arguments

    p = subparsers.add_parser("run", help="GP -> GC -> PD in physics: ESR beside the planner-only ESR")
    p.add_argument("--terrain", help="terrain scenario (deepgait terrain list; default flat_world, with --table "
                                     "every terrain)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--section", help="episodes that cross this section of the terrain")
    where.add_argument("--sections", choices=["all"], help="one row per section of the terrain")
    where.add_argument("--table", action="store_true",
                       help="Table III: every section, nominal robot, +5/+10 kg, shank -/+10 %%, and each learned "
                            "half replaced by its baseline; table.md and table.json in --out (default runs/table_iii)")
    p.add_argument("--episodes", type=int_at_least(1), default=32, help="robots (episodes) per row (default 32)")
    p.add_argument("--seed", type=int_at_least(0), default=DEPLOY_EVAL_SEED,
                   help=f"evaluation seed: starts, goals, spawn (default {DEPLOY_EVAL_SEED}, held out)")
    p.add_argument("--planner", default="policy",
                   help=f"comma-separated planners ({', '.join(PLANNERS)}; default policy)")
    p.add_argument("--planner-policy", help="planner .pt (default: the shipped one deployed on --terrain: its own, "
                                            "on temple_ascent the random_stairs one)")
    add_retry_arguments(p, "with --planner policy: the learned planner proposes")
    p.add_argument("--controller", default="planned_base",
                   help=f"comma-separated controllers ({', '.join(CONTROLLERS)}; default planned_base)")
    p.add_argument("--controller-policy", help="controller .pt for --controller policy")
    p.add_argument("--payload-kg", type=float, default=0.0, help="mass added to the base (kg, default 0)")
    p.add_argument("--shank-scale", type=float, default=1.0,
                   help="shank length as a multiple of the robot's (0.8 to 1.2, default 1; the planner is not told)")
    p.add_argument("--torque-limit-nm", type=float, default=40.0, help="joint torque limit (N m, default 40)")
    p.add_argument("--friction-cone", choices=FRICTION_CONES, default=FRICTION_CONE,
                   help=f"contact model: elliptic cones, impratio {IMPRATIO_OF_CONE['elliptic']:g} (default), or "
                        f"MuJoCo's default pyramidal cones, impratio {IMPRATIO_OF_CONE['pyramidal']:g} (docs/sim.md)")
    p.add_argument("--replan-window", type=int_at_least(1), default=None, metavar="STEPS",
                   help="replans batched over this many 10 ms control steps (1 to 50; default "
                        "DeploymentConfig.replan_window_steps; docs/deployment.md, \"Timing\")")
    p.add_argument("--record", metavar="FILE.mp4|FILE.gif",
                   help="video of the first row's first robots, camera following each (.mp4 needs the 'record' "
                        "extra; .gif needs nothing)")
    p.add_argument("--record-robots", type=int_at_least(1), default=2, help="robots shown in --record (default 2)")
    p.add_argument("--trajectory", help="the first row's trajectories as a .npz (deployment/recording.py)")
    p.add_argument("--out", help="folder for table.md and result.json")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_run)


def register_plot(subparsers) -> None:
    p = subparsers.add_parser("trajectory", help="one deployed robot's walk (deepgait run --trajectory) drawn "
                                                 "top-down on the terrain, its measured footholds (PNG)")
    p.add_argument("--file", required=True, help="a trajectory file written by deepgait run --trajectory FILE.npz")
    p.add_argument("--robot", type=int_at_least(0), default=0, help="the robot (episode) to draw (default 0)")
    p.add_argument("--out", required=True, help="the .png file to write")
    p.set_defaults(func=cmd_plot_trajectory)


def cmd_plot_trajectory(args) -> int:
    from deepgait_warp.deployment.recording import load_trajectory, measured_episode
    from deepgait_warp.planner.plot import draw_plan
    from deepgait_warp.planner.terrain_view import TerrainView
    from deepgait_warp.robot.anymal_b import ANYMAL_B
    from deepgait_warp.terrain import load_terrain

    out = _writable(args.out, ".png", "--out")
    data = load_trajectory(args.file)
    run = measured_episode(data, args.robot, ANYMAL_B.foot_radius_m)
    terrain = load_terrain(str(data["terrain"]), int(data.get("terrain_seed", 0)))
    run["view"] = TerrainView(terrain)
    touchdowns = len(run["phases"]) - 1
    draw_plan(run, out, title=f"{Path(args.file).name}, robot {args.robot} in physics: {touchdowns} measured "
                              f"touchdowns, {run['outcome']}")
    print(f"wrote {out}")
    return 0


def _controller_policy(path: str | None):
    if path is None:
        return None
    from deepgait_warp.controller.evaluate import load_controller_policy

    return load_controller_policy(path, "--controller-policy")


def _controller_config(payload_kg: float, torque_limit_nm: float, shank_scale: float = 1.0,
                       friction_cone: str = FRICTION_CONE):
    import dataclasses

    from deepgait_warp.config import validate
    from deepgait_warp.controller.config import ControllerEnvConfig, with_torque_limit
    from deepgait_warp.robot.anymal_b import ANYMAL_B

    if not 0.0 <= payload_kg <= 30.0:
        raise UserInputError(f"--payload-kg: {payload_kg:g} is out of range; expected 0 to 30 kg")
    if not 0.8 <= shank_scale <= 1.2:
        raise UserInputError(f"--shank-scale: {shank_scale:g} is out of range; expected 0.8 to 1.2")
    cfg = with_torque_limit(ControllerEnvConfig(), torque_limit_nm)
    if friction_cone != cfg.sim.friction_cone:
        cfg = dataclasses.replace(cfg, sim=cfg.sim.with_friction_cone(friction_cone))
    if payload_kg:
        cfg = dataclasses.replace(cfg, reset=dataclasses.replace(cfg.reset, base_mass_kg=ANYMAL_B.base.mass_kg + payload_kg))
    if shank_scale != 1.0:
        cfg = dataclasses.replace(cfg, reset=dataclasses.replace(cfg.reset,
                                                                 shank_length_m=ANYMAL_B.shank_length_m * shank_scale))
    validate(cfg, "controller")
    return cfg


def _deployment_config(replan_window: int | None):
    from deepgait_warp.config import validate
    from deepgait_warp.deployment.config import DeploymentConfig

    cfg = DeploymentConfig()
    if replan_window is None:
        return cfg
    if replan_window > 50:
        raise UserInputError(f"--replan-window: {replan_window} is out of range; expected 1 to 50 control steps")
    cfg = DeploymentConfig(replan_window_steps=replan_window)
    validate(cfg, "deployment")
    return cfg


def _writable(path: str | None, suffixes: str | tuple[str, ...], flag: str) -> Path | None:
    """The output file of ``flag``, checked before any work: its suffix and that its folder can take it."""
    if path is None:
        return None
    p = Path(path)
    suffixes = (suffixes,) if isinstance(suffixes, str) else suffixes
    if p.suffix.lower() not in suffixes:
        raise UserInputError(f"{flag}: {path!r} must end in {' or '.join(suffixes)}")
    parent = p.parent if str(p.parent) else Path(".")
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK) or p.is_dir():
        raise UserInputError(f"{flag}: {path!r} cannot be written; expected a file in a writable folder")
    return p


# Options the table sets itself (deployment/table.py), with their defaults.
_SET_BY_TABLE = {"replan_window": None, "planner": "policy", "planner_policy": None, "controller": "planned_base", "controller_policy": None,
                 "payload_kg": 0.0, "shank_scale": 1.0, "friction_cone": FRICTION_CONE, "record": None,
                 "trajectory": None, "retries": 0, "lookahead": None, "lookahead_depth": 1}


def cmd_table(args) -> int:
    import sys

    from deepgait_warp.deployment.table import format_table_iii, run_table
    from deepgait_warp.io_utils import atomic_write_text
    from deepgait_warp.terrain.scenario import scenario_names

    given = [name for name, default in _SET_BY_TABLE.items() if getattr(args, name) != default]
    if given:
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        raise UserInputError(f"--table: {flags} cannot be combined with it (the table sets planners, controllers "
                             "and robot variants itself); allowed: --terrain, --episodes, --seed, --torque-limit-nm, "
                             "--out, --json")
    if args.terrain is not None and args.terrain not in scenario_names():
        raise UserInputError(f"--terrain: {args.terrain!r} is not a terrain; expected one of {', '.join(scenario_names())}")
    terrains = (args.terrain,) if args.terrain else scenario_names()
    out_dir = Path(args.out or "runs/table_iii")
    if out_dir.exists() and not out_dir.is_dir():
        raise UserInputError(f"--out: {str(out_dir)!r} is a file; expected a folder")
    _controller_config(0.0, args.torque_limit_nm)  # a bad limit fails before any work
    with quiet_stdout(args.json):
        table = run_table(terrains, args.episodes, args.seed, args.torque_limit_nm, _controller_config,
                          progress=lambda line: print(line, file=sys.stderr, flush=True))
    text = format_table_iii(table)
    atomic_write_text(out_dir / "table.json", json.dumps(table, indent=2))
    atomic_write_text(out_dir / "table.md", text + "\n")
    print(json.dumps(table, indent=2) if args.json else text + f"\nwrote {out_dir / 'table.md'} and {out_dir / 'table.json'}")
    return 0


def cmd_run(args) -> int:
    from deepgait_warp.deployment.evaluate import CONTROLLERS, PLANNERS, evaluate_deployment, format_table
    from deepgait_warp.planner.commands import check_retry_arguments, checked_policy, retry_settings
    from deepgait_warp.io_utils import atomic_write_text
    from deepgait_warp.deployment.config import deployed_planner_path
    from deepgait_warp.planner.policy import load_planner_policy

    if args.table:
        return cmd_table(args)
    args.terrain = args.terrain or "flat_world"

    planners = _names(args.planner, PLANNERS, "--planner")
    controllers = _names(args.controller, CONTROLLERS, "--controller")
    check_retry_arguments(args)
    if args.retries > 0 and "policy" not in planners:
        raise UserInputError("--retries: the learned planner's retries; expected --planner policy among the planners")
    if "policy" in controllers and args.controller_policy is None:
        raise UserInputError("--controller policy: needs --controller-policy FILE")
    ccfg = _controller_config(args.payload_kg, args.torque_limit_nm, args.shank_scale, args.friction_cone)
    deploy_cfg = _deployment_config(args.replan_window)
    out_dir = Path(args.out) if args.out else None
    if out_dir is not None and out_dir.exists() and not out_dir.is_dir():
        raise UserInputError(f"--out: {str(out_dir)!r} is a file; expected a folder")
    from deepgait_warp.controller.video import FRAME_FORMATS, check_frame_path

    video = _writable(args.record, FRAME_FORMATS, "--record")
    if video is not None:
        check_frame_path(video)
    npz = _writable(args.trajectory, ".npz", "--trajectory")
    recorders = []
    if video is not None:
        from deepgait_warp.controller.video import FrameRecorder

        recorders.append(lambda h: FrameRecorder(h, robots=tuple(range(args.record_robots))))
    if npz is not None:
        from deepgait_warp.deployment.recording import TrajectoryRecorder

        recorders.append(lambda h: TrajectoryRecorder(h))
    with quiet_stdout(args.json):
        planner_path = deployed_planner_path(args.planner_policy, args.terrain)
        planner = checked_policy(args, load_planner_policy(planner_path))
        controller_policy = _controller_policy(args.controller_policy)
        section = args.section if args.section else args.sections
        result = evaluate_deployment(planner, args.terrain, section, args.episodes, args.seed, planners=planners,
                                     controllers=controllers, controller_policy=controller_policy,
                                     controller_cfg=ccfg, deploy_cfg=deploy_cfg, recorders=recorders)
    attached = result.pop("recorders")
    written = []
    for recorder in attached:
        if hasattr(recorder, "contact_sheet"):
            recorder.save(video)
            written.append(str(video))
            sheet = video.with_suffix(".png")
            recorder.contact_sheet(sheet)
            written.append(str(sheet))
        else:
            recorder.save(npz, args.terrain)
            written.append(str(npz))
    result["planner_policy"] = str(planner_path)
    result["payload_kg"] = args.payload_kg
    result["shank_scale"] = args.shank_scale
    result["planner_retries"] = retry_settings(args)
    result["files"] = written
    table = format_table(result)
    if out_dir is not None:
        atomic_write_text(out_dir / "result.json", json.dumps(result, indent=2))
        atomic_write_text(out_dir / "table.md", table + "\n")
    print(json.dumps(result, indent=2) if args.json else table + "".join(f"\nwrote {w}" for w in written))
    return 0
