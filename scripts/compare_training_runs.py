"""Learning curves of several training runs in one picture, and a table of their figures.

    python scripts/compare_training_runs.py runs/gc_mujoco_c runs/gc_newton --out docs/images/curves.png
        [--metric mean_step_reward] [--label mujoco_c --label newton]

Each run folder's ``history.json`` (``learning/run_dir.py``) gives one curve per metric; the table
prints the metric at a few iterations and the samples/s of each run. Used to check that a change of
physics backend keeps the same learning curve shape (same seed, same budget).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _history(run: Path) -> list[dict]:
    """The run's history.json, or (runs older than that file) its latest checkpoint's history."""
    from deepgait_warp.learning.checkpoint import load_checkpoint
    from deepgait_warp.learning.run_dir import RunDir

    path = RunDir(run).history
    if path.is_file():
        return json.loads(path.read_text())["history"]
    latest = RunDir(run).latest_checkpoint()
    if latest is None:
        raise SystemExit(f"compare_training_runs: {str(run)!r} has neither history.json nor a checkpoint; "
                         "expected a training run folder")
    return load_checkpoint(latest)["meta"]["history"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="training run folders")
    p.add_argument("--metric", action="append", default=None, help="history key(s) to draw (default mean_step_reward)")
    p.add_argument("--label", action="append", default=None, help="one label per run (default: folder names)")
    p.add_argument("--out", type=Path, required=True, help="PNG to write")
    args = p.parse_args(argv)
    metrics = args.metric or ["mean_step_reward"]
    labels = args.label or [r.name for r in args.runs]
    if len(labels) != len(args.runs):
        print(f"compare_training_runs: {len(labels)} labels for {len(args.runs)} runs; expected one each",
              file=sys.stderr)
        return 2
    histories = [_history(r) for r in args.runs]
    for metric in metrics:
        missing = [str(r) for r, h in zip(args.runs, histories) if not h or metric not in h[-1]]
        if missing:
            keys = sorted(histories[0][-1]) if histories[0] else []
            print(f"compare_training_runs: --metric {metric!r} is not in {missing}; expected one of {keys}",
                  file=sys.stderr)
            return 2

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from deepgait_warp.io_utils import atomic_path

    fig, axes = plt.subplots(1, len(metrics), figsize=(5.5 * len(metrics), 3.8), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for label, history in zip(labels, histories):
            ax.plot([row["iteration"] for row in history], [row[metric] for row in history], label=label)
        ax.set_xlabel("PPO iteration")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)

    print("| run | " + " | ".join(f"{m} at it. {k}" for m in metrics for k in ("1", "half", "last")) + " | samples/s |")
    print("|---|" + "---:|" * (3 * len(metrics) + 1))
    for label, history in zip(labels, histories):
        picks = [history[0], history[len(history) // 2], history[-1]]
        cells = [f"{row[m]:.3f}" for m in metrics for row in picks]
        rate = [row.get("samples_per_s") for row in history if row.get("samples_per_s")]
        median_rate = sorted(rate)[len(rate) // 2] if rate else float("nan")
        print(f"| {label} | " + " | ".join(cells) + f" | {median_rate:.0f} |")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
