"""CLI: ``deepgait feasibility check FILE.json [--json]`` and ``deepgait bench feasibility``.

FILE holds a list of cases ``{"from": PHASE, "to": PHASE, "mu": optional number}`` (PHASE as in
deepgait_warp.phases). Bad input prints one line naming the case and field, exit 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.phases import SupportPhase, parse_phase_dict

CASE_FIELDS = ("from", "to", "mu")


def load_cases(path: str) -> tuple[SupportPhase, SupportPhase, torch.Tensor]:
    """Parse a cases file strictly; errors name ``cases[i].field``."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise UserInputError(f"{path}: cannot read file ({exc.strerror or exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserInputError(f"{path}: bad JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    if not isinstance(data, list) or not data:
        raise UserInputError(f"{path}: expected a non-empty JSON list of cases {{\"from\", \"to\", \"mu\"}}")
    prevs, nxts, mus = [], [], []
    for i, case in enumerate(data):
        where = f"cases[{i}]"
        if not isinstance(case, dict):
            raise UserInputError(f"{where}: expected an object with fields from, to, mu (optional)")
        extra = sorted(set(case) - set(CASE_FIELDS))
        if extra:
            raise UserInputError(f"{where}.{extra[0]}: unknown field; allowed: from, to, mu")
        for key in ("from", "to"):
            if key not in case:
                raise UserInputError(f"{where}.{key}: missing field")
        a = parse_phase_dict(case["from"], f"{where}.from")
        b = parse_phase_dict(case["to"], f"{where}.to")
        for key, ph in (("from", a), ("to", b)):
            if sum(ph["contacts"]) < 2:
                raise UserInputError(f"{where}.{key}.contacts: fewer than two stance feet; expected at least 2")
        mu = case.get("mu", 0.7)
        if isinstance(mu, bool) or not isinstance(mu, (int, float)) or not math.isfinite(mu) or mu <= 0:
            raise UserInputError(f"{where}.mu: expected a positive finite number, got {mu!r}")
        prevs.append(a)
        nxts.append(b)
        mus.append(float(mu))

    def build(items):
        return SupportPhase.from_rpy([p["base_rpy"] for p in items], [p["base_position"] for p in items],
                                     [p["base_velocity"] for p in items], [p["feet"] for p in items],
                                     [p["contacts"] for p in items], [p["t_elapsed"] for p in items],
                                     [p["t_switch"] for p in items])

    return build(prevs), build(nxts), torch.tensor(mus, dtype=torch.float64)


def _check(args) -> int:
    from deepgait_warp.feasibility.check import check_transitions
    from deepgait_warp.transition_status import STATUS_NAMES

    prev, nxt, mu = load_cases(args.file)
    res = check_transitions(prev, nxt, mu)
    rows = []
    for i in range(len(prev)):
        point = res.com_control_point[i]
        rows.append({
            "feasible": bool(res.feasible[i]),
            "status": STATUS_NAMES[int(res.status[i])],
            "com_control_point": None if not bool(res.feasible[i]) else [float(v) for v in point],
        })
    if args.json:
        for r in rows:
            print(json.dumps(r))
    else:
        print(f"{'case':>4}  {'status':<13}  com_control_point (m, world)")
        for i, r in enumerate(rows):
            p = r["com_control_point"]
            ptxt = "-" if p is None else "(" + ", ".join(f"{v:+.3f}" for v in p) + ")"
            print(f"{i:>4}  {r['status']:<13}  {ptxt}")
        c = res.counts
        print(f"# {c['feasible']} feasible, {c['infeasible']} infeasible, {c['solver_failed']} solver failed")
    return 0


def register(subparsers) -> None:
    group = subparsers.add_parser("feasibility", help="support-phase transition feasibility (CROC-style LP)")
    sub = group.add_subparsers(dest="feasibility_cmd", required=True)  # parser class inherited: errors exit 2
    chk = sub.add_parser("check", help="check transitions listed in a JSON file")
    chk.add_argument("file", help='JSON list of {"from": PHASE, "to": PHASE, "mu": optional}')
    chk.add_argument("--json", action="store_true", help="one JSON line per case")
    chk.set_defaults(func=_check)


def _bench(args) -> int:
    from deepgait_warp.feasibility.bench import run_benchmark

    if args.num < 1:
        raise UserInputError(f"--num: {args.num} is out of range; expected a value >= 1")
    out = run_benchmark(args.num, config=FeasibilityConfig(mode=args.mode))
    if args.json:
        print(json.dumps(out))
    else:
        print(f"feasibility ({out['mode']}, {out['threads']} threads): "
              f"batched {out['batched_checks_per_s']:.0f} checks/s on {out['num_batched']} (median of "
              f"{out['batched_repeats']}, range {out['batched_checks_per_s_range'][0]:.0f}-"
              f"{out['batched_checks_per_s_range'][1]:.0f}), "
              f"one by one {out['sequential_checks_per_s']:.0f} checks/s on {out['num_sequential']}, "
              f"ratio {out['ratio']:.2f}; verdicts {out['counts']}")
        line = f"certificate fast path: {100 * out['certified_share']:.1f} % of cases certified without an LP"
        if "lp_only_batched_checks_per_s" in out:
            line += (f"; plain LP path batched {out['lp_only_batched_checks_per_s']:.0f} checks/s, "
                     f"same verdicts on {100 * out['lp_only_verdict_agreement']:.1f} % of cases")
        print(line)
        if "reference_checks_per_s" in out:
            print(f"reference {out['reference']}: {out['reference_checks_per_s']:.0f} checks/s one by one on "
                  f"{out['num_reference']}, same verdicts on {100 * out['reference_agreement']:.1f} % of them")
        else:
            print(f"reference: not run ({out['reference']})")
    return 0


def register_bench(bench_subparsers) -> None:
    b = bench_subparsers.add_parser("feasibility", help="feasibility checks/s, batched vs one by one "
                                                        "(and hpp-bezier-com-traj when installed)")
    b.add_argument("--num", type=int, default=2000, help="cases in the batched run (default 2000)")
    b.add_argument("--mode", choices=("discrete", "continuous"), default=FeasibilityConfig().mode,
                   help="LP mode (default: the FeasibilityConfig default)")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=_bench)
