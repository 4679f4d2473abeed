"""Planner commands: ``train planner``, ``eval planner``, ``plot plan``, ``bench planner``,
``plans export`` (planner rollouts as a plan file for the gait controller)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import add_init_from_argument, float_in_range, int_at_least, int_in_range
from deepgait_warp.errors import UserInputError
from deepgait_warp.terrain.scenario import scenario_names

TERRAINS = scenario_names()


def _terrain(text: str) -> str:
    if text not in TERRAINS:
        raise argparse.ArgumentTypeError(f"--terrain: unknown terrain {text!r}; expected one of {', '.join(TERRAINS)}")
    return text


def _add_common(p, policy: bool = True, seed_default: int | None = 0,
                seed_help: str = "seed of starts and goals (default 0)", terrain_required: bool = True) -> None:
    p.add_argument("--terrain", type=_terrain, required=terrain_required, default=None,
                   help=f"one of {', '.join(TERRAINS)}")
    p.add_argument("--seed", type=int_at_least(0), default=seed_default, help=seed_help)
    if policy:
        p.add_argument("--policy", default=None,
                       help="a planner .pt checkpoint or .onnx file (default: the shipped planner_<terrain>.pt)")


def register(subparsers) -> None:
    group = subparsers.add_parser("plans", help="phase plans from planner rollouts (for the gait controller)")
    sub = group.add_subparsers(dest="plans_command", required=True, parser_class=type(group))
    p = sub.add_parser("export", help="roll out the planner; write each episode's phase sequence to a .npz file")
    _add_common(p)
    p.add_argument("--episodes", type=int_at_least(1), required=True, help="episodes rolled out side by side")
    p.add_argument("--out", required=True, help="the .npz file to write")
    p.add_argument("--min-phases", type=int_at_least(1), default=None,
                   help="keep episodes with at least this many phases, the initial one included (default 5)")
    p.add_argument("--feasibility", choices=("lp", "static"), default="lp", help="transition check (default: the LP)")
    p.add_argument("--section", default=None,
                   help="episodes that cross this section of the terrain, or 'all' (shared out among its sections)")
    p.add_argument("--terrain-seed", type=int_at_least(0), default=None,
                   help="layout seed of the terrain (default: the one the policy trained on)")
    p.set_defaults(func=cmd_plans_export)


def register_train(subparsers) -> None:
    p = subparsers.add_parser("planner", help="train the gait planner with PPO (no physics: the transition LP)")
    _add_common(p, policy=False, seed_default=None, seed_help="seed of starts, goals and the policy (default 0)",
                terrain_required=False)
    p.add_argument("--num-envs", type=int_at_least(1), default=None, help="environments (default 256)")
    p.add_argument("--iterations", type=int_at_least(1), default=None,
                   help="total PPO iterations of the run (a resumed run continues to this total); required "
                        "unless --config gives [run] iterations")
    p.add_argument("--run-dir", required=True, help="folder for checkpoints, TensorBoard, config.toml, policy.onnx")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its last checkpoint")
    p.add_argument("--feasibility", choices=("lp", "static"), default=None,
                   help="transition check: the LP (default) or the quasi-static stand-in")
    p.add_argument("--steps-per-env", type=int_at_least(1), default=None,
                   help="phases per environment per PPO iteration (default 16)")
    add_init_from_argument(p, "planner", "e.g. a pre-training with --feasibility static")
    p.add_argument("--config", default=None, metavar="FILE.toml",
                   help="a run config (a run's config.toml repeats that run) or a TOML file with some of its "
                        "tables: [planner] env settings (docs/planner.md), [run] seed/iterations, [ppo]; "
                        "flags given override it")
    p.set_defaults(func=cmd_train)


def add_retry_arguments(p, what: str) -> None:
    """--retries / --retry-noise / --lookahead: the policy with LP-checked retries (planner/checked.py)."""
    p.add_argument("--retries", type=int_in_range(0, 256), default=0,
                   help=f"{what} with this many LP-checked retries per refused proposal (actions drawn around "
                        "its own, the first feasible taken; planner/checked.py, as the deployment retries); "
                        "default 0: none")
    p.add_argument("--retry-noise", type=float_in_range(0.0, 2.0), default=0.3,
                   help="with --retries: standard deviation of the retries' draws in the normalised action space "
                        "(default 0.3, the deployment's)")
    p.add_argument("--lookahead", type=int_in_range(0, 64), default=None,
                   help="with --retries: a candidate counts only where the policy's next phase from it (its mean "
                        "or one of this many draws) is feasible too; default: no lookahead")
    p.add_argument("--lookahead-depth", type=int_in_range(1, 3), default=1,
                   help="with --lookahead: phases looked ahead (default 1; (1 + L)^depth checks per candidate)")


def check_retry_arguments(args) -> None:
    """--lookahead needs --retries, --lookahead-depth needs --lookahead (one line each)."""
    if args.lookahead is not None and args.retries == 0:
        raise UserInputError("--lookahead: only with --retries K (K >= 1)")
    if args.lookahead_depth != 1 and args.lookahead is None:
        raise UserInputError("--lookahead-depth: only with --lookahead L")


def retry_settings(args) -> dict | None:
    """The retry options as reported beside a result (None without --retries)."""
    if args.retries == 0:
        return None
    return {"retries": args.retries, "retry_noise": args.retry_noise, "lookahead": args.lookahead,
            "lookahead_depth": args.lookahead_depth}


def checked_policy(args, policy):
    """``policy`` wrapped in its LP-checked retries where --retries asks for them (else itself)."""
    check_retry_arguments(args)
    if args.retries == 0:
        return policy
    from deepgait_warp.planner.checked import CheckedPlanner

    return CheckedPlanner(policy, args.retries, args.retry_noise, args.seed, args.lookahead, args.lookahead_depth)


def register_eval(subparsers) -> None:
    from deepgait_warp.planner.course import WAYPOINT_MODES
    from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED

    p = subparsers.add_parser("planner", help="ESR, phases to goal, infeasible endings of a planner policy")
    _add_common(p, seed_default=None,
                seed_help=f"seed of starts and goals (default 0; with --section/--sections {SECTION_EVAL_SEED}, "
                          "held out from the shipped planners' training and selection seeds)")
    p.add_argument("--episodes", type=int_at_least(1), default=100,
                   help="episodes (with --section/--sections: per section and policy)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--section", default=None,
                       help="episodes that cross this section of the terrain (start before it, goal beyond it); "
                            "the zero-action and scripted-crawl baselines run on the same episodes")
    which.add_argument("--sections", choices=("all",), default=None, help="every section of the terrain, one table")
    which.add_argument("--course", action="store_true",
                       help="whole courses from the start region to the goal region through waypoints "
                            "(--episodes courses); the share completed and where the others failed")
    p.add_argument("--terrain-seed", type=int_at_least(0), default=None,
                   help="layout seed of the terrain (default: the one the policy trained on): held-out layouts")
    p.add_argument("--terrain-file", default=None,
                   help="a scenario .toml of the same kind as --terrain, e.g. terrains/variants/*.toml")
    p.add_argument("--start-stance", default=None, metavar="STANCE",
                   help="episodes start around this stance (default, hfe or reach; robot/reach.py) instead of the "
                        "one the policy was trained from: how a policy fares from another stance")
    p.add_argument("--spacing", type=float, default=None,
                   help="with --course: metres between waypoints (default 1.5)")
    p.add_argument("--plot", default=None, help="with --course: a bar chart of where the courses end (.png)")
    p.add_argument("--waypoints", default=None, choices=WAYPOINT_MODES,
                   help="with --course: standing poses nearest to points every --spacing (spaced, the default) or "
                        "only those on the landings (landings: the course as a chain of section crossings)")
    p.add_argument("--no-baselines", action="store_true", help="with --section/--sections/--course: the policy only")
    p.add_argument("--search-baseline", action="store_true",
                   help="with --section/--sections/--course: the LP-search crawl too (planner/search.py; 120-320 LP "
                        "checks per environment and phase, 100-300 times the heightmap crawl's time)")
    add_retry_arguments(p, "with --section/--sections/--course: also the policy")
    p.add_argument("--feasibility", choices=("lp", "static"), default="lp",
                   help="transition check to evaluate under (default: the LP)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_eval)


def register_plot(subparsers) -> None:
    p = subparsers.add_parser("plan", help="one planner episode drawn top-down on the terrain (PNG)")
    _add_common(p, seed_default=None, seed_help="seed of the start and goal (default 0; with --section 7)")
    p.add_argument("--out", required=True, help="the .png file to write")
    p.add_argument("--feasibility", choices=("lp", "static"), default="lp", help="transition check (default: the LP)")
    p.add_argument("--section", default=None,
                   help="draw a crossing of this section (its episodes, seed 7 unless --seed) instead of a mixed episode")
    p.add_argument("--baseline", default=None,
                   help="draw a baseline of the section table instead of the policy ('heightmap crawl', "
                        "'scripted crawl', 'zero actions', 'LP-search crawl'), in its own decoding")
    add_retry_arguments(p, "draw the policy")
    p.set_defaults(func=cmd_plot)


def register_bench(subparsers) -> None:
    p = subparsers.add_parser("planner", help="planner env steps/s; shares of LP, heightmaps, policy")
    p.add_argument("--terrain", type=_terrain, default="flat_world")
    p.add_argument("--num-envs", type=int_at_least(1), default=256)
    p.add_argument("--steps", type=int_at_least(1), default=20)
    p.add_argument("--policy", default=None, help="policy in the loop (default: shipped, else an untrained one)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)


# --- implementations ----------------------------------------------------------------------
def cmd_train(args) -> int:
    from deepgait_warp.learning.train_command import train_from_args

    def build_config(table: dict, seed: int):
        from deepgait_warp.planner.config import default_config

        terrain = args.terrain or table.get("terrain")
        if terrain is None:
            raise UserInputError(f"--terrain: required; one of {', '.join(TERRAINS)} (or a --config whose "
                                 "[planner] table names terrain)")
        flags = {"num_envs": args.num_envs, "feasibility": args.feasibility}
        tables = {k: v for k, v in table.items() if k != "terrain"}
        return default_config(terrain, **{**tables, "seed": seed, **{k: v for k, v in flags.items() if v is not None}})

    return train_from_args("planner", args, build_config)


def _terrain_overrides(args) -> dict:
    """--terrain-seed / --terrain-file as config overrides (eval planner; plans export: --terrain-seed)."""
    out = {}
    if getattr(args, "terrain_seed", None) is not None:
        out["terrain_seed"] = args.terrain_seed
    if getattr(args, "terrain_file", None) is not None:
        if not Path(args.terrain_file).is_file():
            raise UserInputError(f"--terrain-file: {args.terrain_file!r} does not exist; expected a scenario .toml")
        out["terrain_file"] = args.terrain_file
    return out


def _policy_and_config(args, num_envs: int):
    from deepgait_warp.planner.evaluate import env_config_for
    from deepgait_warp.learning.shipped import resolve_policy
    from deepgait_warp.planner.policy import load_planner_policy

    path = resolve_policy(args.policy, "planner", args.terrain)
    policy = load_planner_policy(path)
    cfg = env_config_for(policy.meta, args.terrain, num_envs, args.seed, _start_stance(args),
                         feasibility=args.feasibility, **_terrain_overrides(args))
    return path, policy, cfg


def _start_stance(args) -> str | None:
    """--start-stance, checked against the stance names (eval planner; None where not given)."""
    stance = getattr(args, "start_stance", None)
    if stance is not None:
        from deepgait_warp.robot.reach import STANCE_NAMES

        if stance not in STANCE_NAMES:
            raise UserInputError(f"--start-stance: unknown stance {stance!r}; expected one of {', '.join(STANCE_NAMES)}")
    return stance


def cmd_eval(args) -> int:
    from deepgait_warp.planner.evaluate import evaluate_policy, format_report

    if (args.spacing is not None or args.plot is not None or args.waypoints is not None) and not args.course:
        raise UserInputError("--spacing/--plot/--waypoints: only with --course")
    if args.search_baseline and args.section is None and args.sections is None and not args.course:
        raise UserInputError("--search-baseline: only with --section, --sections or --course")
    if args.search_baseline and args.no_baselines:
        raise UserInputError("--search-baseline: not with --no-baselines; expected one of the two")
    if args.retries > 0 and args.section is None and args.sections is None and not args.course:
        raise UserInputError("--retries: only with --section, --sections or --course")
    check_retry_arguments(args)
    if args.course:
        return _cmd_eval_course(args)
    section = args.section or args.sections
    if section is not None:
        return _cmd_eval_sections(args, section)
    if args.no_baselines:
        raise UserInputError("--no-baselines: the mixed ESR has no baselines; expected it with --section or --sections")
    args.seed = 0 if args.seed is None else args.seed
    with quiet_stdout(args.json):
        path, policy, cfg = _policy_and_config(args, args.episodes)
        result = evaluate_policy(policy, cfg)
    result["policy"] = str(path)
    print(json.dumps(result, indent=2) if args.json else format_report(result, path))
    return 0


def _cmd_eval_sections(args, section: str) -> int:
    from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED, evaluate_sections, format_section_table
    from deepgait_warp.learning.shipped import resolve_policy
    from deepgait_warp.planner.policy import load_planner_policy

    seed = SECTION_EVAL_SEED if args.seed is None else args.seed
    with quiet_stdout(args.json):
        path = resolve_policy(args.policy, "planner", args.terrain)
        policy = load_planner_policy(path)
        result = evaluate_sections(policy, policy.meta, args.terrain, section, args.episodes, seed,
                                   feasibility=args.feasibility, baselines=not args.no_baselines,
                                   search=args.search_baseline, retries=args.retries,
                                   retry_noise=args.retry_noise, lookahead=args.lookahead,
                                   lookahead_depth=args.lookahead_depth, start_stance=_start_stance(args),
                                   **_terrain_overrides(args))
    result["policy_path"] = str(path)
    print(json.dumps(result, indent=2) if args.json else format_section_table(result, path))
    return 0


def _cmd_eval_course(args) -> int:
    from deepgait_warp.planner.course import (DEFAULT_SPACING_M, WAYPOINT_MODES, course_axis, format_course_report,
                                              plot_course_failures, run_courses)
    from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED

    if args.plot is not None and Path(args.plot).suffix.lower() != ".png":
        raise UserInputError(f"--plot: {args.plot!r} must end in .png")
    course_axis(args.terrain)  # a terrain without a course fails before any work
    args.seed = SECTION_EVAL_SEED if args.seed is None else args.seed
    spacing = DEFAULT_SPACING_M if args.spacing is None else args.spacing
    with quiet_stdout(args.json):
        path, policy, cfg = _policy_and_config(args, args.episodes)
        cfg = dataclasses.replace(cfg, episode=dataclasses.replace(cfg.episode, start_region="start", goal_region=""))
        mode = args.waypoints or WAYPOINT_MODES[0]
        result = run_courses(policy, cfg, spacing, waypoint_mode=mode)
        if args.retries > 0:  # the same courses, the policy's refused proposals retried
            result["with_retries"] = (run_courses(checked_policy(args, policy), cfg, spacing, waypoint_mode=mode)
                                      | retry_settings(args))
        if not args.no_baselines:  # the same courses (same seed, starts and waypoints)
            from deepgait_warp.planner.baselines import baseline_env_config, baseline_policies

            baseline_cfg = baseline_env_config(cfg)
            result["baselines"] = {name: run_courses(base, baseline_cfg, spacing, waypoint_mode=mode) for name, base in
                                   baseline_policies(cfg.action, cfg.episode.max_phases, cfg.episode.gap_depth_m).items()}
            if args.search_baseline:
                from deepgait_warp.planner.search import SEARCH_NAME, search_baseline

                search, search_cfg = search_baseline(cfg, cfg.episode.max_phases)
                result["baselines"][SEARCH_NAME] = run_courses(search, search_cfg, spacing, waypoint_mode=mode)
    result["policy"] = str(path)
    if args.plot is not None:
        plot_course_failures(result, args.plot)
        result["plot"] = args.plot
    print(json.dumps(result, indent=2) if args.json else format_course_report(result, path))
    return 0


def cmd_plot(args) -> int:
    from deepgait_warp.planner.plot import draw_plan, rollout_episode

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise UserInputError(f"--out: {str(out)!r} must end in .png")
    env = None
    if args.section is not None:
        from deepgait_warp.planner.config import load_env_terrain
        from deepgait_warp.planner.env import PlannerEnv
        from deepgait_warp.planner.evaluate import SECTION_EVAL_SEED
        from deepgait_warp.planner.sections import select_sections, with_phase_budget

        if args.section == "all":
            raise UserInputError("--section: one section (its name) per plot, not 'all'")
        args.seed = SECTION_EVAL_SEED if args.seed is None else args.seed
        path, policy, cfg = _policy_and_config(args, 1)
        (section,) = select_sections(load_env_terrain(cfg), args.section)
        cfg = with_phase_budget(cfg, section)
    else:
        args.seed = 0 if args.seed is None else args.seed
        path, policy, cfg = _policy_and_config(args, 1)
    name = path.name
    if args.retries > 0 and args.baseline is not None:
        raise UserInputError("--retries: the policy's retries; not with --baseline")
    policy = checked_policy(args, policy)
    if args.retries > 0:
        name = f"{name} with {args.retries} LP-checked retries" + (
            f", lookahead {args.lookahead} x {args.lookahead_depth}" if args.lookahead is not None else "")
    if args.baseline is not None:
        from deepgait_warp.planner.baselines import baseline_env_config, baseline_policies

        from deepgait_warp.planner.search import SEARCH_NAME, search_baseline

        baselines = baseline_policies(cfg.action, cfg.episode.max_phases, cfg.episode.gap_depth_m)
        if args.baseline not in (*baselines, SEARCH_NAME):
            raise UserInputError(f"--baseline: {args.baseline!r} is not a baseline; expected one of "
                                 + ", ".join(repr(b) for b in (*baselines, SEARCH_NAME)))
        if args.baseline == SEARCH_NAME:
            policy, cfg = search_baseline(cfg, cfg.episode.max_phases)
        else:
            policy, cfg = baselines[args.baseline], baseline_env_config(cfg)
        name = args.baseline
    if args.section is not None:
        env = PlannerEnv(cfg, section=section)
    run = rollout_episode(policy, cfg, env)
    where = f"{args.terrain}, section {args.section}" if args.section else args.terrain
    title = (f"{where} (seed {args.seed}), {name}: {len(run['phases']) - 1} phases, {run['outcome']}")
    draw_plan(run, out, title)
    print(f"wrote {out} ({len(run['phases']) - 1} phases, {run['outcome']})")
    return 0


def cmd_plans_export(args) -> int:
    from deepgait_warp.planner.rollouts import DEFAULT_MIN_PHASES, export_plan_library, format_summary

    if Path(args.out).suffix.lower() != ".npz":
        raise UserInputError(f"--out: {args.out!r} must end in .npz")
    path, policy, cfg = _policy_and_config(args, args.episodes)
    min_phases = DEFAULT_MIN_PHASES if args.min_phases is None else args.min_phases
    summary = export_plan_library(policy, cfg, args.out, policy_path=path, min_phases=min_phases,
                                  section=args.section)
    print(format_summary(summary))
    return 0


def cmd_bench(args) -> int:
    from deepgait_warp.planner.bench import format_bench, run_bench
    from deepgait_warp.learning.shipped import shipped_policy_path

    policy = args.policy
    if policy is not None and not Path(policy).is_file():
        raise UserInputError(f"--policy: {policy!r} does not exist; expected a .pt checkpoint or .onnx file")
    if policy is None and shipped_policy_path("planner", args.terrain).is_file():
        policy = str(shipped_policy_path("planner", args.terrain))
    with quiet_stdout(args.json):
        result = run_bench(args.terrain, args.num_envs, args.steps, policy)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return 0
