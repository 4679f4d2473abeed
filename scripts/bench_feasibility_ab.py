#!/usr/bin/env python
"""One JSON line of feasibility rates for whichever deepgait_warp is imported: for A/B timing of
two versions on the same cases, in one session.

    git worktree add /tmp/before <commit>
    for i in 1 2 3; do
      (cd /tmp/before && PYTHONPATH=/tmp/before python /path/to/scripts/bench_feasibility_ab.py)
      python scripts/bench_feasibility_ab.py
    done

Each line: the package's folder, the batched rate of both modes on the 2,000 crawl steps of
``random_crawl_steps(2000, 0)`` (median of 5 timed calls after a warm-up), their feasible counts,
and the one-by-one rate on the first 200 (default config). Used for docs/benchmarks.md.
"""

import json
import statistics
import time
from pathlib import Path

import deepgait_warp
from deepgait_warp.feasibility.bench import random_crawl_steps
from deepgait_warp.feasibility.check import check_transitions
from deepgait_warp.feasibility.config import FeasibilityConfig

NUM, REPEATS, SEQUENTIAL = 2000, 5, 200


def main() -> None:
    prev, nxt = random_crawl_steps(NUM, 0)
    out = {"code": str(Path(deepgait_warp.__file__).parents[1])}
    for mode in ("discrete", "continuous"):
        cfg = FeasibilityConfig(mode=mode)
        res = check_transitions(prev, nxt, 0.7, cfg)
        times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            res = check_transitions(prev, nxt, 0.7, cfg)
            times.append(time.perf_counter() - t0)
        out[mode] = round(NUM / statistics.median(times))
        out[f"{mode}_feasible"] = res.counts["feasible"]
    t0 = time.perf_counter()
    for i in range(SEQUENTIAL):
        check_transitions(prev.select(i), nxt.select(i), 0.7, FeasibilityConfig())
    out["one_by_one"] = round(SEQUENTIAL / (time.perf_counter() - t0))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
