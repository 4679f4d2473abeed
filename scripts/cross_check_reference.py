#!/usr/bin/env python
"""Our feasibility verdicts (both modes) against hpp-bezier-com-traj (needs the `reference` extra).

    python scripts/cross_check_reference.py [--num 300] [--seed 0] [--json]

The code is deepgait_warp.feasibility.bench.cross_check_reference (docs/feasibility.md,
"Cross-check against hpp-bezier-com-traj").
"""

import argparse
import json
import sys

from deepgait_warp.feasibility.bench import cross_check_reference
from deepgait_warp.feasibility.reference import unavailable_reason

if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="cross_check_reference.py")
    parser.add_argument("--num", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.num < 1:
        parser.error(f"--num: {args.num} is out of range; expected a value >= 1")
    reason = unavailable_reason()
    if reason is not None:
        print(reason, file=sys.stderr)
        sys.exit(2)
    out = cross_check_reference(args.num, args.seed)
    if args.json:
        print(json.dumps(out))
        sys.exit(0)
    print(f"{out['num']} dynamics-decided lifts/landings, seed {out['seed']}: reference "
          f"{out['reference_checks_per_s']:.0f} checks/s, verdicts {out['reference_verdicts']}, "
          f"{out['reference_cdd_perturbed']} with cddlib's perturbed retry")
    for mode, m in out["modes"].items():
        cats: dict[str, int] = {}
        for row in m["disagreements"]:
            for name in row["explained_by"] or ["UNEXPLAINED"]:
                cats[name] = cats.get(name, 0) + 1
        print(f"  {mode:<10} agreement {100 * m['agreement']:.1f} %, {len(m['disagreements'])} disagreements "
              f"(explained by: {cats or 'none'}), {m['unexplained']} unexplained")
