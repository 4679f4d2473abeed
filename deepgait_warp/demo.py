"""``deepgait demo``: the main job on its embedded defaults, a few minutes on a laptop CPU.

1. Generates Temple-Ascent (mesh, preview picture, resolved config).
2. Evaluates the shipped Gait Planner on Flat-World and Temple-Ascent with the
   transition LP, section by section (a success is a crossing; held-out seed 7), beside the
   zero-action, scripted-crawl and heightmap-crawl baselines on the same episodes.
3. Draws one planned episode per terrain, top-down on the terrain's elevation and from the side (on
   Temple-Ascent a climb of the stairs).
4. Evaluates the shipped Gait Controller tracking crawl plans in physics on Flat-World at the
   real robot's 40 N m torque limit, beside zero actions (the default stance held) and the
   model-based controller on the same plans and starts, with the honest foothold metric
   (planned touchdowns matched to real ones; misses count as failures).
5. Deploys the hierarchy (GP -> GC -> PD, ``deepgait run``) with the shipped planners and the
   model-based controller following the planner's base, on a Temple-Ascent section (the bridge,
   recorded as an animated GIF with a contact sheet of its frames) and on Random-Stairs (steps up):
   physics ESR beside the planner-only ESR of the same episodes.
6. Prints the figures as one table and writes them to ``summary.json`` and ``summary.md``.

Everything lands under ``--out``; each step is the same CLI command a user would type.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import time
from pathlib import Path

from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.io_utils import atomic_write_text

PLANNER_TERRAINS = ("flat_world", "temple_ascent")
# The episode drawn per terrain: a crossing the planner makes (Temple-Ascent: the stairs up).
PLOTTED_SECTION = {"temple_ascent": ("--section", "stairs_up")}
CONTROLLER_TERRAIN = "flat_world"
CONTROLLER_ROBOTS = 16
# The hierarchy's rows: (terrain, section); the first is recorded.
HIERARCHY_ROWS = (("temple_ascent", "bridge"), ("random_stairs", "step_up"))


def _run(step: str, argv: list[str], figures: bool = False) -> dict | None:
    """Run one CLI command, showing the command line. With ``figures`` it runs with ``--json``
    and returns the figures (the summary table shows them); otherwise its own output shows."""
    from deepgait_warp.cli import main

    argv = [*argv, "--json"] if figures else argv
    print(f"\n== {step}\n$ deepgait {' '.join(argv)}", flush=True)
    t0 = time.monotonic()
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured) if figures else contextlib.nullcontext():
        status = main(argv)
    if status != 0:
        raise UserInputError(f"demo step {step!r} failed with status {status}")
    print(f"({time.monotonic() - t0:.1f} s)", flush=True)
    return json.loads(captured.getvalue()) if figures else None


def _percent(share: float | None) -> str:
    return "-" if share is None or (isinstance(share, float) and math.isnan(share)) else f"{100 * share:.1f} %"


def _number(value: float | None, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def summary_markdown(summary: dict) -> str:
    """The demo's figures as Markdown tables (printed, and written to summary.md)."""
    lines = ["### Gait Planner by section (LP transitions, shipped policies, held-out seed 7; "
             "baselines on the same episodes)", "",
             "| terrain | section | policy | episodes | ESR | mean phases to goal | infeasible endings | time-outs |",
             "|---|---|---|---|---|---|---|---|"]
    for terrain, result in summary["planner"].items():
        for r in result["rows"]:
            lines.append(f"| {terrain} | {r['section']} | {r['policy']} | {r['episodes']} | {_percent(r['esr'])} | "
                         f"{_number(r['mean_phases_to_goal'], '.1f')} | {_percent(r['infeasible_rate'])} | "
                         f"{_percent(r['time_out_rate'])} |")
    ctl = summary["controller"]
    lines += ["", f"### Gait Controller on {CONTROLLER_TERRAIN} (cyclic crawl plans, physics, "
              f"{ctl['joint_torque_limit_nm']:g} N m; same plans and starts per row)", "",
              "| controller | episodes | footholds within 5 cm | planned touchdowns | misses | unplanned | "
              "error median | contact agreement | falls per minute |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in ctl["rows"]:
        lines.append(f"| {r['controller']} | {r['episodes']} | {_percent(r['footholds_within_5cm'])} | "
                     f"{r['planned_touchdowns']} | {r['touchdown_misses']} | {r['unplanned_touchdowns']} | "
                     f"{_number(r['touchdown_error_median_m'], '.3f')} m | "
                     f"{_percent(r['contact_schedule_agreement'])} | {r['falls_per_minute']:.2f} |")
    lines += ["", "### GP -> GC -> PD in physics (shipped planners, model-based controller following the planner's "
              "base; same episodes in the planner's MDP beside)", "",
              "| terrain | section | robots | physics ESR | planner-only ESR | fell | infeasible | time-outs | "
              "LP rejections per episode | footholds within 5 cm |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for result in summary["hierarchy"]:
        for r in result["rows"]:
            lines.append(f"| {result['terrain']} | {r['section']} | {r['episodes']} | {_percent(r['esr'])} | "
                         f"{_percent(r['planner_only_esr'])} | {_percent(r['fell_rate'])} | "
                         f"{_percent(r['infeasible_rate'])} | {_percent(r['time_out_rate'])} | "
                         f"{r['lp_rejections_per_episode']:.2f} | {_percent(r['footholds_within_5cm'])} |")
    return "\n".join(lines) + "\n"


def cmd_demo(args) -> int:
    out = Path(args.out)
    episodes = str(args.episodes)
    _run("terrain", ["terrain", "generate", "temple_ascent", "--out", str(out / "terrain")])
    summary: dict = {"planner": {}}
    for terrain in PLANNER_TERRAINS:
        summary["planner"][terrain] = _run(
            f"planner ESR by section on {terrain}",
            ["eval", "planner", "--terrain", terrain, "--sections", "all", "--episodes", episodes], figures=True)
        _run(f"planned episode on {terrain}",
             ["plot", "plan", "--terrain", terrain, *PLOTTED_SECTION.get(terrain, ()),
              "--out", str(out / f"plan_{terrain}.png")])
    controller_argv = ["eval", "controller", "--terrain", CONTROLLER_TERRAIN,
                       "--episodes", str(CONTROLLER_ROBOTS), "--num-envs", str(CONTROLLER_ROBOTS)]
    summary["controller"] = _run(f"controllers on {CONTROLLER_TERRAIN}: shipped policy, zero actions, model-based",
                                 controller_argv, figures=True)
    summary["hierarchy"] = []
    for i, (terrain, section) in enumerate(HIERARCHY_ROWS):
        record = ["--record", str(out / f"hierarchy_{terrain}_{section}.gif")] if i == 0 else []
        summary["hierarchy"].append(_run(
            f"GP -> GC -> PD on {terrain}, section {section}",
            ["run", "--terrain", terrain, "--section", section, "--episodes", str(args.robots), *record], figures=True))
    table = summary_markdown(summary)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    atomic_write_text(out / "summary.md", table)
    print("\n" + table)
    print(f"demo done: pictures and files under {out}/ (figures: summary.json, summary.md)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="the main job: terrain, planner ESR and plans, controller tracking, the hierarchy in physics")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--episodes", type=int_at_least(1), default=20, help="planner episodes per section and policy (default 20)")
    p.add_argument("--robots", type=int_at_least(1), default=8,
                   help="robots per row of the hierarchy in physics (default 8)")
    p.set_defaults(func=cmd_demo)
