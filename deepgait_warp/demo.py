"""``deepgait demo``: the main job on its embedded defaults, a few minutes on a laptop CPU.

1. Generates Temple-Ascent (mesh, preview picture, resolved config).
2. Evaluates the shipped Gait Planner on Flat-World and Temple-Ascent with the
   transition LP (ESR, phases to goal, infeasible endings).
3. Draws one planned episode per terrain, top-down on the terrain's elevation.
4. Evaluates the shipped Gait Controller tracking crawl plans in physics on Flat-World.

Everything lands under ``--out``; each step is the same CLI command a user would type.
"""

from __future__ import annotations

import time
from pathlib import Path

from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError


def _run(step: str, argv: list[str]) -> None:
    from deepgait_warp.cli import main

    print(f"\n== {step}\n$ deepgait {' '.join(argv)}", flush=True)
    t0 = time.monotonic()
    status = main(argv)
    if status != 0:
        raise UserInputError(f"demo step {step!r} failed with status {status}")
    print(f"({time.monotonic() - t0:.1f} s)", flush=True)


def cmd_demo(args) -> int:
    out = Path(args.out)
    episodes = str(args.episodes)
    _run("terrain", ["terrain", "generate", "temple_ascent", "--out", str(out / "terrain")])
    for terrain in ("flat_world", "temple_ascent"):
        _run(f"planner ESR on {terrain}", ["eval", "planner", "--terrain", terrain, "--episodes", episodes])
        _run(f"planned episode on {terrain}",
             ["plot", "plan", "--terrain", terrain, "--out", str(out / f"plan_{terrain}.png")])
    _run("controller on flat_world", ["eval", "controller", "--terrain", "flat_world", "--episodes", "8", "--num-envs", "8"])
    print(f"\ndemo done: pictures and files under {out}/")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="the main job: terrain, planner ESR and plans, controller tracking")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--episodes", type=int_at_least(1), default=20, help="planner episodes per terrain (default 20)")
    p.set_defaults(func=cmd_demo)
