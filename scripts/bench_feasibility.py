#!/usr/bin/env python
"""Feasibility-check benchmark: batched vs one by one (the code is deepgait_warp.feasibility.bench).

Same as ``deepgait bench feasibility [--num N] [--json]``, without building the whole CLI.
"""

import argparse
import sys

from deepgait_warp.feasibility import commands

if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="bench_feasibility.py")
    commands.register_bench(parser.add_subparsers(dest="target", required=True))
    args = parser.parse_args(["feasibility", *sys.argv[1:]])
    sys.exit(args.func(args))
