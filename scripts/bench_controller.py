"""Benchmark the controller environment's overhead against bare physics (same run).

    python scripts/bench_controller.py [--num-envs 64 256] [--steps 100] [--json]

For each N: bare physics of a policy step (4 PD steps of 2.5 ms) vs a full environment
step (sensing, rewards, terminations, resets, observation), and the parts timed alone.
Goal (issue #6): overhead <= 30 % of the physics step. Same as ``deepgait bench controller``
for one N.
"""

from __future__ import annotations

import argparse
import json
import platform

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.controller.bench import run_bench
from deepgait_warp.controller.config import ControllerEnvConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, nargs="+", default=[64, 256])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    with quiet_stdout(args.json):
        rows = [run_bench(ControllerEnvConfig(num_envs=n), steps=args.steps) for n in args.num_envs]
    if args.json:
        print(json.dumps({"machine": platform.processor() or platform.machine(), "rows": rows}, indent=2))
        return
    print(f"{'N':>5} {'physics ms':>11} {'env ms':>8} {'overhead':>9}  parts (ms)")
    for r in rows:
        parts = ", ".join(f"{k} {v:.2f}" for k, v in r["parts_ms"].items())
        print(f"{r['num_envs']:>5} {r['physics_step_ms']:>11.2f} {r['env_step_ms']:>8.2f} "
              f"{100 * r['overhead_share']:>8.1f}%  {parts}")


if __name__ == "__main__":
    main()
