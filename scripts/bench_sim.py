#!/usr/bin/env python
"""Simulation throughput against raw MuJoCo C, measured in the same run.

Same code as ``deepgait bench sim`` (deepgait_warp.sim.commands.run_bench). Examples:

    python scripts/bench_sim.py --num-envs 256 --steps 4000                       # default backend, flat
    python scripts/bench_sim.py --backend mujoco_warp --num-envs 256 --steps 400
    python scripts/bench_sim.py --terrain random_stairs --num-envs 256 --steps 2000 --json

``--one-world N`` instead measures the design alternative the default backend was chosen
against: all N robots in ONE MuJoCo C world (robots attached to one MjSpec, collision
filtered so they only touch the ground), stepped by mj_step on one thread, next to the
same raw one-robot baseline.
"""

import sys
import time


def one_world(n: int, steps: int = 400) -> None:
    import mujoco
    import numpy as np

    from deepgait_warp.robot.anymal_b import ANYMAL_B
    from deepgait_warp.robot.model import make_robot_mjcf
    from deepgait_warp.sim.commands import raw_mujoco_rate

    q0 = np.array(ANYMAL_B.default_joint_positions())
    robot_xml = make_robot_mjcf()
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.0025
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    g = spec.worldbody.add_geom()
    g.type, g.size, g.contype, g.conaffinity = mujoco.mjtGeom.mjGEOM_PLANE, [0, 0, 1], 0, 1
    side = int(np.ceil(np.sqrt(n)))
    for i in range(n):
        frame = spec.worldbody.add_frame()
        frame.pos = [1.5 * (i % side), 1.5 * (i // side), 0.0]
        child = mujoco.MjSpec.from_string(robot_xml)
        frame.attach_body(child.body("base"), f"r{i}_", "")
    m = spec.compile()
    d = mujoco.MjData(m)
    for i in range(n):
        d.qpos[19 * i + 2] = 0.502
        d.qpos[19 * i + 7:19 * i + 19] = q0
    d.ctrl[:] = np.tile(q0, n)
    for _ in range(40):
        mujoco.mj_step(m, d)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    rate = n * steps / (time.perf_counter() - t0)
    single = mujoco.MjModel.from_xml_string(make_robot_mjcf(ground_plane=True))
    qpos = np.concatenate([[0, 0, 0.502, 1, 0, 0, 0], q0])
    raw = raw_mujoco_rate(single, q0, qpos, 4000)
    print(f"one MuJoCo C world, {n} robots: {rate:.0f} robot-steps/s; raw one-robot mj_step {raw:.0f} steps/s; "
          f"ratio {rate / raw:.2f} ({d.ncon} contacts)")


if __name__ == "__main__":
    args = sys.argv[1:]
    if args[:1] == ["--one-world"]:
        one_world(int(args[1]))
        sys.exit(0)
    from deepgait_warp.cli import main

    sys.exit(main(["bench", "sim", *args]))
