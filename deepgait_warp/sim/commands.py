"""``deepgait sim stand`` and ``deepgait bench sim``.

    deepgait sim stand --terrain random_stairs --num-envs 64 --seconds 5 [--backend B] [--device D] [--json]
    deepgait bench sim --terrain flat_world --num-envs 256 --steps 2000 [--backend B | --backend all] [--json]

Without ``--backend`` the device's default engine runs (``sim.backends.default_backend``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import time

import numpy as np
import torch

from deepgait_warp.cli_output import quiet_stdout
from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.sim.backends import CPU_ONLY_BACKENDS, default_backend
from deepgait_warp.sim.world import BACKENDS, DEFAULT_BACKEND

FALL_DROP_M = 0.15  # a base more than this below its stance height counts as fallen
FALL_TILT_COS = math.cos(math.radians(45.0))


@contextlib.contextmanager
def _cpu_threads_for(backend: str, device: str | None):
    """MuJoCo C's rollout threads use every core; torch's OpenMP pool then makes each small
    tensor op slow (it waits for busy cores): one torch thread while the command runs (restored
    after, for callers of cli.main in the same process)."""
    prev = torch.get_num_threads()
    if backend in ("mujoco_c", "all") and device in (None, "cpu"):
        torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(prev)


def _check_common(args, allow_all: bool = False) -> None:
    if args.backend is None:
        args.backend = default_backend(args.device)
    allowed = BACKENDS + (("all",) if allow_all else ())
    if args.backend not in allowed:
        raise UserInputError(f"--backend: {args.backend!r} is unknown; expected one of {', '.join(allowed)}")
    from deepgait_warp.terrain import list_scenarios

    names = list_scenarios()
    if args.terrain not in names and not str(args.terrain).endswith(".toml"):
        raise UserInputError(f"--terrain: {args.terrain!r} is unknown; expected one of {', '.join(sorted(names))}")
    if args.device is not None and args.device != "cpu" and not args.device.startswith("cuda"):
        raise UserInputError(f"--device: {args.device!r}; expected 'cpu' or 'cuda[:i]'")
    if args.backend in CPU_ONLY_BACKENDS and args.device not in (None, "cpu"):
        raise UserInputError(f"--device: backend {args.backend!r} runs on cpu only; use --backend "
                             f"{default_backend(args.device)} (or mujoco_warp) for {args.device!r}")
    if args.device and args.device.startswith("cuda") and not torch.cuda.is_available():
        raise UserInputError(f"--device: {args.device!r} requested but no CUDA device is available")


def run_stand(terrain: str, num_envs: int, seconds: float, backend: str = DEFAULT_BACKEND, device: str | None = None,
              seed: int = 0) -> dict:
    """Hold the (terrain-adapted) default stance for ``seconds``; statistics of the run."""
    from deepgait_warp.sim import Sim
    from deepgait_warp.sim.sim import SPAWN_CLEARANCE_M

    sim = Sim(terrain, num_envs, backend=backend, device=device, seed=seed)
    nominal = sim.stance_height_m()
    ground = sim.spawn_ground_z_m  # mean ground height under the four feet at the sampled pose
    nsteps = max(1, int(round(seconds / sim.control_dt_s)))
    hmin = torch.full((num_envs,), float("inf"), dtype=sim.dtype, device=sim.device)
    hmax = torch.full((num_envs,), -float("inf"), dtype=sim.dtype, device=sim.device)
    fallen = torch.zeros(num_envs, dtype=torch.bool, device=sim.device)
    pen = torch.zeros(num_envs, dtype=sim.dtype, device=sim.device)
    t0 = time.perf_counter()
    for _ in range(nsteps):
        sim.step_control(sim.spawn_joint_pos)
        h = sim.base_pos_w[:, 2] - ground
        hmin, hmax = torch.minimum(hmin, h), torch.maximum(hmax, h)
        up_z = sim.base_rotmat_w[:, 2, 2]
        fallen |= sim.base_collision | (h < nominal - FALL_DROP_M) | (up_z < FALL_TILT_COS)
        pen = torch.maximum(pen, sim.foot_penetration_m.max(dim=1).values)
    wall = time.perf_counter() - t0
    out = {
        "terrain": terrain, "backend": sim.cfg.backend, "device": str(sim.device), "num_envs": num_envs,
        "seconds": nsteps * sim.control_dt_s, "control_steps": nsteps,
        "nominal_base_height_m": float(nominal.mean()),
        # The stance each robot holds (terrain_stance lowers the base where its feet stand on
        # very different heights, so that no leg is over-stretched).
        "stance_height_min_m": float((sim.spawn_pos_w[:, 2] - SPAWN_CLEARANCE_M - ground).min()),
        "stance_height_max_m": float((sim.spawn_pos_w[:, 2] - SPAWN_CLEARANCE_M - ground).max()),
        "base_height_min_m": float(hmin.min()), "base_height_max_m": float(hmax.max()),
        "num_fallen": int(fallen.sum()), "max_foot_penetration_m": float(pen.max()),
        "wall_s": wall, "robot_steps_per_s": num_envs * nsteps * sim.cfg.decimation / wall,
    }
    sim.close()
    return out


def _run_for_cli(args, run, *run_args) -> dict:
    """Run a sim job with the CLI's thread and stdout settings; with --json, print its result."""
    with _cpu_threads_for(args.backend, args.device), quiet_stdout(args.json):
        out = run(*run_args)
    if args.json:
        print(json.dumps(out, indent=2))
    return out


def _cmd_stand(args) -> int:
    _check_common(args)
    if not (isinstance(args.seconds, float) and math.isfinite(args.seconds) and args.seconds > 0):
        raise UserInputError(f"--seconds: {args.seconds!r}; expected a positive number of seconds")
    out = _run_for_cli(args, run_stand, args.terrain, args.num_envs, args.seconds, args.backend, args.device,
                       args.seed)
    if not args.json:
        print(f"sim stand: {out['terrain']}, {out['num_envs']} robots, {out['seconds']:.2f} s, backend "
              f"{out['backend']} on {out['device']}")
        print(f"  base height above ground: min {out['base_height_min_m']:.4f} m, max {out['base_height_max_m']:.4f} m "
              f"(nominal stance {out['nominal_base_height_m']:.4f} m; held stances "
              f"{out['stance_height_min_m']:.4f}-{out['stance_height_max_m']:.4f} m)")
        print(f"  fallen: {out['num_fallen']} of {out['num_envs']}")
        print(f"  deepest foot penetration: {out['max_foot_penetration_m'] * 1000:.2f} mm")
        print(f"  {out['robot_steps_per_s']:.0f} robot-steps/s ({out['wall_s']:.2f} s wall)")
    return 0


class _RawMujoco:
    """Plain mujoco.mj_step on one robot, one thread: the baseline."""

    def __init__(self, model, ctrl: np.ndarray, qpos: np.ndarray):
        import mujoco

        self.mujoco, self.m = mujoco, model
        self.d = mujoco.MjData(model)
        self.d.qpos[:] = qpos
        self.d.ctrl[:] = ctrl
        mujoco.mj_forward(model, self.d)
        self.run(50)

    def run(self, nsteps: int) -> float:
        step, m, d = self.mujoco.mj_step, self.m, self.d
        t0 = time.perf_counter()
        for _ in range(nsteps):
            step(m, d)
        return time.perf_counter() - t0


def raw_mujoco_rate(model, ctrl: np.ndarray, qpos: np.ndarray, nsteps: int) -> float:
    """Steps/s of plain mujoco.mj_step on one robot, one thread."""
    raw = _RawMujoco(model, ctrl, qpos)
    return nsteps / raw.run(nsteps)


def run_bench(terrain: str, num_envs: int, steps: int, backend: str = DEFAULT_BACKEND, device: str | None = None,
              threads: int = 0, rounds: int = 5) -> dict:
    """Robot-steps/s of the Sim against raw single-thread MuJoCo C on the same one-robot model.

    The two are measured in alternating rounds (sim, raw, sim, raw, ...) so that a load
    change on a shared machine hits both; times are summed over the rounds.
    """
    from deepgait_warp.sim import Sim, SimConfig

    cfg = SimConfig(backend=backend, device=device or "cpu", num_threads=threads)
    t_build = time.perf_counter()
    sim = Sim(terrain, num_envs, config=cfg)
    build_s = time.perf_counter() - t_build
    targets = sim.spawn_joint_pos.clone()
    t0 = time.perf_counter()
    for _ in range(3):  # warm-up (kernel compilation / graph capture on the first)
        sim.step_control(targets)
    first_s = time.perf_counter() - t0
    # Baseline: the same one-robot model (robot + this terrain), stepped by mj_step.
    model = sim.backend.cache.get(sim.cfg.base_mass_kg, sim.cfg.shank_length_m)
    raw = _RawMujoco(model, sim._ctrl[0].detach().cpu().double().numpy(),
                     sim.backend.qpos[0].detach().cpu().double().numpy())
    ncontrol = max(1, math.ceil(steps / sim.cfg.decimation))
    rounds = max(1, min(rounds, ncontrol))
    per_round = [ncontrol // rounds + (1 if r < ncontrol % rounds else 0) for r in range(rounds)]
    raw_per_round = max(400, min(steps, 20000) // rounds)
    wall = core = raw_wall = 0.0
    for k in per_round:
        t0 = time.perf_counter()
        for _ in range(k):
            sim.step_control(targets)
            core += sim.backend.last_core_s
        if sim.device.type == "cuda":
            torch.cuda.synchronize(sim.device)
        wall += time.perf_counter() - t0
        raw_wall += raw.run(raw_per_round)
    physics_steps = ncontrol * sim.cfg.decimation
    rate = num_envs * physics_steps / wall
    raw_rate = raw_per_round * rounds / raw_wall
    out = {
        "terrain": terrain, "backend": sim.cfg.backend, "device": str(sim.device), "num_envs": num_envs,
        "threads": getattr(sim.backend, "nthread", None), "physics_steps": physics_steps,
        "control_steps": ncontrol, "rounds": rounds, "build_s": build_s, "warmup_s": first_s, "wall_s": wall,
        "robot_steps_per_s": rate, "raw_mujoco_c_steps_per_s": raw_rate, "ratio_vs_raw": rate / raw_rate,
        "python_overhead_per_control_step_ms": 1000.0 * (wall - core) / ncontrol,
        "python_overhead_fraction": (wall - core) / wall,
        "terrain_geoms": int((model.geom_bodyid == 0).sum()),
    }
    sim.close()
    return out


def run_bench_all(terrain: str, num_envs: int, steps: int, device: str | None = None, threads: int = 0) -> dict:
    """``run_bench`` for every engine that runs on ``device``, one after the other in one process;
    each rate is a ratio to raw MuJoCo C measured in its own alternating rounds."""
    on_cpu = device in (None, "cpu")
    names = [b for b in BACKENDS if on_cpu or b not in CPU_ONLY_BACKENDS]
    rows = [run_bench(terrain, num_envs, steps, name, device, threads) for name in names]
    return {"terrain": terrain, "num_envs": num_envs, "device": rows[0]["device"], "backends": rows}


def _print_bench(out: dict) -> None:
    print(f"bench sim: {out['terrain']} ({out['terrain_geoms']} terrain geoms), {out['num_envs']} robots, backend "
          f"{out['backend']} on {out['device']}" + (f", {out['threads']} threads" if out["threads"] else ""))
    print(f"  {out['robot_steps_per_s']:.0f} robot-steps/s over {out['physics_steps']} physics steps "
          f"({out['wall_s']:.2f} s; build {out['build_s']:.2f} s, warm-up {out['warmup_s']:.2f} s)")
    print(f"  raw MuJoCo C (mj_step, one robot, one thread): {out['raw_mujoco_c_steps_per_s']:.0f} steps/s; "
          f"ratio {out['ratio_vs_raw']:.2f}")
    print(f"  Python overhead: {out['python_overhead_per_control_step_ms']:.3f} ms per control step "
          f"({100 * out['python_overhead_fraction']:.1f} % of the wall time)")


def _cmd_bench(args) -> int:
    _check_common(args, allow_all=True)
    if args.backend == "all":
        out = _run_for_cli(args, run_bench_all, args.terrain, args.num_envs, args.steps, args.device, args.threads)
        if not args.json:
            for row in out["backends"]:
                _print_bench(row)
            print("| backend | robot-steps/s | raw MuJoCo C steps/s (same rounds) | ratio |")
            print("|---|---:|---:|---:|")
            for row in out["backends"]:
                print(f"| {row['backend']} | {row['robot_steps_per_s']:.0f} | {row['raw_mujoco_c_steps_per_s']:.0f} | "
                      f"{row['ratio_vs_raw']:.2f} |")
        return 0
    out = _run_for_cli(args, run_bench, args.terrain, args.num_envs, args.steps, args.backend, args.device,
                       args.threads)
    if not args.json:
        _print_bench(out)
    return 0


def _add_common(p: argparse.ArgumentParser, terrain_required: bool) -> None:
    p.add_argument("--terrain", default=None if terrain_required else "flat_world", required=terrain_required,
                   help="scenario name (terrains/NAME.toml)")
    p.add_argument("--num-envs", type=int_at_least(1), required=True, help="number of robots")
    p.add_argument("--backend", default=None,
                   help=f"one of {', '.join(BACKENDS)} (default: {default_backend('cpu')} on cpu, "
                        f"{default_backend('cuda')} on cuda)" + ("; 'all': every engine, one after the other"
                                                               if not terrain_required else ""))
    p.add_argument("--device", default=None, help="cpu (default) or cuda[:i] (mujoco_warp and newton)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def register(subparsers) -> None:
    sim = subparsers.add_parser("sim", help="batched robot simulation")
    sub = sim.add_subparsers(dest="sim_cmd", required=True, parser_class=type(sim))
    stand = sub.add_parser("stand", help="hold the default stance on a terrain; height, falls, penetration")
    _add_common(stand, terrain_required=True)
    stand.add_argument("--seconds", type=float, required=True, help="simulated seconds")
    stand.add_argument("--seed", type=int_at_least(0), default=0, help="standing-pose sampling seed")
    stand.set_defaults(func=_cmd_stand)


def register_bench(bench_subparsers) -> None:
    b = bench_subparsers.add_parser("sim", help="robot-steps/s against raw MuJoCo C")
    _add_common(b, terrain_required=False)
    b.add_argument("--steps", type=int_at_least(1), required=True, help="physics steps per robot")
    b.add_argument("--threads", type=int_at_least(0), default=0, help="mujoco_c threads (0: all cores)")
    b.set_defaults(func=_cmd_bench)
