"""Gait controllers across terrains and plan kinds: the honest foothold metric, one table and chart.

    python scripts/eval_controller_grid.py --out runs/controller_grid [--episodes 128] [--seed 101]
        [--policy NAME=FILE ...] [--rows flat_slow_crawl,flat_trot,...]

Every row runs ``deepgait eval controller --json`` (in-process): the first policy with zero actions
and the model-based controller beside it, further policies with ``--no-baselines``; all on the same
plans and starts (same seed). Rows: flat ground with each plan preset, flat ground with planner
rollouts (exported here with the shipped Flat-World planner at the same held-out seed), and
Random-Stairs and Temple-Ascent regions with slow-crawl plans. Writes ``grid.json``, ``grid.md``
(the table for docs/results.md) and ``grid.png`` (share within 5 cm per row and controller).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import time
from pathlib import Path

from deepgait_warp.cli import main as cli_main
from deepgait_warp.io_utils import atomic_write_text

# name: (terrain, extra eval arguments); "planner" rows take the exported plan file.
ROWS = {
    "flat_slow_crawl": ("flat_world", ["--plan-preset", "slow_crawl"]),
    "flat_training": ("flat_world", ["--plan-preset", "training"]),
    "flat_fast_crawl": ("flat_world", ["--plan-preset", "fast_crawl"]),
    "flat_trot": ("flat_world", ["--plan-preset", "trot"]),
    "flat_planner": ("flat_world", ["planner"]),
    "stairs_slow_crawl": ("random_stairs", ["--plan-preset", "slow_crawl"]),
    "stairs_training": ("random_stairs", ["--plan-preset", "training"]),
    "temple_stairs_slow_crawl": ("temple_ascent", ["--plan-preset", "slow_crawl", "--region", "stairs"]),
    "temple_bridge_slow_crawl": ("temple_ascent", ["--plan-preset", "slow_crawl", "--region", "bridge"]),
    "temple_flat_slow_crawl": ("temple_ascent", ["--plan-preset", "slow_crawl", "--region", "flat"]),
}
COLUMNS = (("within 5 cm", "footholds_within_5cm", "{:.1%}"), ("planned", "planned_touchdowns", "{}"),
           ("misses", "touchdown_misses", "{}"), ("lost to falls", "lost_to_falls", "{}"),
           ("unplanned", "unplanned_touchdowns", "{}"), ("error median", "touchdown_error_median_m", "{:.3f} m"),
           ("error p90", "touchdown_error_p90_m", "{:.3f} m"), ("falls/min", "falls_per_minute", "{:.2f}"),
           ("torque rms", "joint_torque_rms_nm", "{:.1f}"), ("torque peak", "joint_torque_peak_nm", "{:.1f}"))


def _cli_json(argv: list[str]) -> dict:
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        status = cli_main([*argv, "--json"])
    if status != 0:
        raise SystemExit(f"deepgait {' '.join(argv)} failed with status {status}")
    return json.loads(captured.getvalue())


def _fmt(value, fmt: str) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else fmt.format(value)


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["row"] for r in rows))
    labels = list(dict.fromkeys(r["label"] for r in rows))
    fig, ax = plt.subplots(figsize=(max(9, 1.2 * len(names)), 4))
    width = 0.8 / len(labels)
    for j, label in enumerate(labels):
        values = [next((r["footholds_within_5cm"] or 0.0 for r in rows if r["row"] == n and r["label"] == label), 0.0)
                  for n in names]
        ax.bar([i + (j - (len(labels) - 1) / 2) * width for i in range(len(names))],
               [100 * v for v in values], width, label=label)
    ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("planned footholds reached within 5 cm (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title("Gait controllers on the same plans (misses and falls count as failures)")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--episodes", type=int, default=128)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--seed", type=int, default=101, help="evaluation seed (default 101, never used in training)")
    ap.add_argument("--policy", action="append", default=[], metavar="NAME=FILE",
                    help="a controller policy to evaluate (repeatable; default: the shipped one)")
    ap.add_argument("--rows", default=",".join(ROWS), help=f"comma-separated rows (default all: {', '.join(ROWS)})")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    policies = [p.split("=", 1) for p in args.policy] or [["shipped", ""]]
    rows_wanted = [r for r in args.rows.split(",") if r]
    unknown = [r for r in rows_wanted if r not in ROWS]
    if unknown:
        raise SystemExit(f"--rows: {', '.join(unknown)} unknown; expected some of {', '.join(ROWS)}")
    plans_file = out / "planner_plans_flat_world.npz"
    if "flat_planner" in rows_wanted and not plans_file.is_file():
        cli_main(["plans", "export", "--terrain", "flat_world", "--episodes", str(args.episodes),
                  "--seed", str(args.seed), "--out", str(plans_file)])
    results = []
    t0 = time.monotonic()
    for row in rows_wanted:
        terrain, extra = ROWS[row]
        extra = ["--plans", str(plans_file)] if extra == ["planner"] else extra
        common = ["eval", "controller", "--terrain", terrain, "--episodes", str(args.episodes),
                  "--num-envs", str(args.num_envs), "--seed", str(args.seed), *extra]
        for i, (name, path) in enumerate(policies):
            argv = [*common, *(["--policy", path] if path else []), *([] if i == 0 else ["--no-baselines"])]
            res = _cli_json(argv)
            for r in res["rows"]:
                label = name if r["controller"] == "policy" else r["controller"]
                results.append({"row": row, "terrain": terrain, "label": label, **r})
            print(f"[{time.monotonic() - t0:6.0f} s] {row} / {name}: " + ", ".join(
                f"{(name if r['controller'] == 'policy' else r['controller'])} "
                f"{_fmt(r['footholds_within_5cm'], '{:.1%}')}" for r in res["rows"]), flush=True)
    lines = [f"Seed {args.seed}, {args.episodes} episodes per row and controller, 40 N m torque limit.", "",
             "| row | controller | " + " | ".join(c[0] for c in COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    for r in results:
        lines.append(f"| {r['row']} | {r['label']} | " + " | ".join(_fmt(r.get(k), f) for _, k, f in COLUMNS) + " |")
    atomic_write_text(out / "grid.json", json.dumps({"seed": args.seed, "episodes": args.episodes,
                                                      "rows": results}, indent=2))
    atomic_write_text(out / "grid.md", "\n".join(lines) + "\n")
    _plot(results, out / "grid.png")
    print("\n".join(lines))
    print(f"wrote {out}/grid.json, grid.md, grid.png ({time.monotonic() - t0:.0f} s)")


if __name__ == "__main__":
    main()
