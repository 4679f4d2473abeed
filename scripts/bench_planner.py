"""Planner env throughput: env steps/s with the LP, against the static-check env as baseline.

    python scripts/bench_planner.py [--terrain flat_world] [--num-envs 256] [--steps 20] [--json]

Same as ``deepgait bench planner``; see deepgait_warp/planner/bench.py.
"""

import sys

from deepgait_warp.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "planner", *sys.argv[1:]]))
