#!/usr/bin/env python
"""What the friction cone costs: the Sim stepping N standing robots with each contact model, and
each model's raw one-robot MuJoCo C rate, all in alternating rounds of one run.

    python scripts/bench_friction_cone.py [--terrain random_stairs] [--num-envs 64] [--steps 2000] [--json]

Rows: the default (elliptic cones, impratio 100) and MuJoCo's default (pyramidal, impratio 1);
the figure is each one's robot-steps/s and their ratio (elliptic / pyramidal), for the Sim and
for raw MuJoCo C on the same one-robot model. Bad input: one line, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time


def run(terrain: str, num_envs: int, steps: int, rounds: int = 5) -> dict:
    from deepgait_warp.robot.model import IMPRATIO_OF_CONE
    from deepgait_warp.sim import Sim, SimConfig
    from deepgait_warp.sim.commands import _RawMujoco

    sims, raws = {}, {}
    for name in IMPRATIO_OF_CONE:
        sim = Sim(terrain, num_envs, config=SimConfig().with_friction_cone(name))
        for _ in range(3):
            sim.step_control(sim.spawn_joint_pos)
        model = sim.backend.cache.get(sim.cfg.base_mass_kg, sim.cfg.shank_length_m)
        sims[name] = sim
        raws[name] = _RawMujoco(model, sim._ctrl[0].detach().cpu().double().numpy(),
                                sim.backend.qpos[0].detach().cpu().double().numpy())
    ncontrol = max(rounds, steps // sims["elliptic"].cfg.decimation)
    wall = dict.fromkeys(sims, 0.0)
    raw_wall = dict.fromkeys(sims, 0.0)
    raw_steps = max(400, steps // rounds)
    for _ in range(rounds):
        for name, sim in sims.items():
            targets = sim.spawn_joint_pos
            t0 = time.perf_counter()
            for _ in range(ncontrol // rounds):
                sim.step_control(targets)
            wall[name] += time.perf_counter() - t0
            raw_wall[name] += raws[name].run(raw_steps)
    physics_steps = (ncontrol // rounds) * rounds * sims["elliptic"].cfg.decimation
    rows = {name: {"robot_steps_per_s": num_envs * physics_steps / wall[name],
                   "raw_mujoco_c_steps_per_s": raw_steps * rounds / raw_wall[name]} for name in sims}
    for sim in sims.values():
        sim.close()
    return {"terrain": terrain, "num_envs": num_envs, "physics_steps": physics_steps, "machine": platform.processor()
            or platform.machine(), "rows": rows,
            "sim_ratio_elliptic_over_pyramidal": rows["elliptic"]["robot_steps_per_s"] / rows["pyramidal"]["robot_steps_per_s"],
            "raw_ratio_elliptic_over_pyramidal": rows["elliptic"]["raw_mujoco_c_steps_per_s"]
            / rows["pyramidal"]["raw_mujoco_c_steps_per_s"]}


def main(argv=None) -> int:
    from deepgait_warp.terrain.scenario import scenario_names

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--terrain", default="random_stairs")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=2000, help="physics steps per contact model")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.terrain not in scenario_names():
        print(f"--terrain: {args.terrain!r} is not a terrain; expected one of {', '.join(scenario_names())}", file=sys.stderr)
        return 2
    if args.num_envs < 1 or args.steps < 20:
        print("--num-envs must be >= 1 and --steps >= 20", file=sys.stderr)
        return 2
    out = run(args.terrain, args.num_envs, args.steps)
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{out['terrain']}, {out['num_envs']} standing robots, {out['physics_steps']} physics steps per model")
    for name, row in out["rows"].items():
        print(f"  {name:9s}  Sim {row['robot_steps_per_s']:9.0f} robot-steps/s   raw MuJoCo C {row['raw_mujoco_c_steps_per_s']:8.0f} steps/s")
    print(f"  elliptic / pyramidal: Sim {out['sim_ratio_elliptic_over_pyramidal']:.2f}, raw {out['raw_ratio_elliptic_over_pyramidal']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
