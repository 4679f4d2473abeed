"""Heightmaps/s: the Warp kernel vs plain numpy doing the same sampling, same run.

    python scripts/bench_heightmap.py [--robots 4096] [--reps 10] [--device cpu] [--terrain temple_ascent]

Both sides get the same raster and the same (N, 3) positions / (N,) yaws; the numpy side
is ``sample_heightmaps_numpy`` (vectorised, float32). Warm-up first (kernel compile or
cache load, numpy first-touch), then ``--reps`` timed repetitions, alternating the two; medians are reported.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
import warp as wp

from deepgait_warp.terrain import load_terrain
from deepgait_warp.terrain.heightmap import HeightmapSampler, sample_heightmaps_numpy


def _time_interleaved(fns, reps: int) -> list[float]:
    """Median seconds per call of each fn; calls alternate so machine noise hits both alike."""
    times = [[] for _ in fns]
    for _ in range(reps):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return [statistics.median(t) for t in times]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=4096)
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--device", default="cpu", help="Warp device: cpu or cuda:0")
    ap.add_argument("--terrain", default="temple_ascent")
    args = ap.parse_args()

    terrain = load_terrain(args.terrain)
    rng = np.random.default_rng(0)
    pos, yaw = terrain.sample_standing_poses(rng, args.robots)
    pos[:, 2] += 0.5
    sampler = HeightmapSampler(terrain, device=args.device)
    tdev = sampler.torch_device
    pos_t = torch.tensor(pos, dtype=torch.float32, device=tdev)
    yaw_t = torch.tensor(yaw, dtype=torch.float32, device=tdev)

    def warp_once():
        sampler.sample(pos_t, yaw_t)
        wp.synchronize_device(sampler.device)

    def numpy_once():
        sample_heightmaps_numpy(sampler.raster, pos, yaw)

    for _ in range(3):  # warm-up
        warp_once()
        numpy_once()
    diff = np.abs(sampler.sample(pos_t, yaw_t).cpu().numpy() - sample_heightmaps_numpy(sampler.raster, pos, yaw))
    t_warp, t_np = _time_interleaved([warp_once, numpy_once], args.reps)
    n = args.robots
    print(f"terrain {args.terrain}, {n} robots x 32 x 32 cells, {args.reps} reps (median), warp device {args.device}")
    print(f"  warp : {t_warp * 1e3:8.2f} ms/batch  {n / t_warp:12,.0f} heightmaps/s")
    print(f"  numpy: {t_np * 1e3:8.2f} ms/batch  {n / t_np:12,.0f} heightmaps/s")
    print(f"  ratio warp/numpy: {t_np / t_warp:.2f}x   (cells differing > 1e-5: {(diff > 1e-5).mean():.2e})")


if __name__ == "__main__":
    main()
