"""The model-based controller under different settings, on the same plans (tuning; honest metric).

    python scripts/sweep_model_based.py --preset slow_crawl --seed 11 --episodes 64 \\
        - attitude_correction=1.0 support_shift=0.5,attitude_correction=0.5

Each positional argument is one setting: comma-separated ``ModelBasedConfig`` fields (``-`` for the
defaults). All settings run in one environment on the same plans and starts (``evaluate``'s
protocol). Use a seed the evaluation does not use.
"""

from __future__ import annotations

import argparse
import dataclasses

import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.controller.config import ControllerEnvConfig, plan_presets, with_torque_limit
from deepgait_warp.controller.env import ControllerEnv
from deepgait_warp.controller.evaluate import evaluate
from deepgait_warp.controller.model_based import ModelBasedConfig, ModelBasedController

SHOWN = ("footholds_within_5cm", "planned_touchdowns", "touchdown_misses", "lost_to_falls", "unplanned_touchdowns",
         "touchdown_error_median_m", "falls", "joint_torque_rms_nm")


def _setting(text: str) -> ModelBasedConfig:
    if text == "-":
        return ModelBasedConfig()
    names = {f.name for f in dataclasses.fields(ModelBasedConfig)}
    values = {}
    for item in text.split(","):
        key, _, value = item.partition("=")
        if key not in names:
            raise SystemExit(f"{key!r} is not a ModelBasedConfig field; expected one of {', '.join(sorted(names))}")
        values[key] = float(value)
    return ModelBasedConfig(**values)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("settings", nargs="+", help="comma-separated field=value lists, '-' for the defaults")
    ap.add_argument("--preset", default="slow_crawl", choices=tuple(plan_presets()))
    ap.add_argument("--terrain", default="flat_world")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--episodes", type=int, default=64)
    ap.add_argument("--torque-limit-nm", type=float, default=40.0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = with_torque_limit(ControllerEnvConfig(num_envs=args.episodes, terrain=args.terrain,
                                                plan=plan_presets()[args.preset]), args.torque_limit_nm)
    with quiet_stdout(True):
        env = ControllerEnv(cfg, seed=args.seed)
    for text in args.settings:
        with quiet_stdout(True):
            out = evaluate(ModelBasedController(_setting(text)), cfg, args.episodes, seed=args.seed, env=env)
        shown = ", ".join(f"{k} {round(out[k], 3) if isinstance(out[k], float) else out[k]}" for k in SHOWN)
        print(f"{args.preset} {text}: {shown}", flush=True)


if __name__ == "__main__":
    main()
