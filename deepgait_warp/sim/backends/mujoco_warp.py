"""MuJoCo Warp backend: one model, N worlds (one robot each) stepped by Warp kernels.

Runs on the Warp CPU device or on CUDA (``cfg.device``). The model is the same MJCF as
the C backend (robot + static terrain geoms). Per-robot base mass and shank length: the
model fields that change between variants (found by comparing a probe variant against the
nominal one: masses, inertias, body/geom/site positions, geom sizes and bounds, derived
constants) get a per-world leading dimension (``put_model(batch_sizes=...)``); a robot's
rows are copied from that variant's own device model.

State/sensors are torch views of the Warp arrays (``wp.to_torch``, zero-copy, float32).
On CUDA the ``decimation`` physics steps are captured once into a CUDA graph.

Overflow: after every control step ``d.overflow`` (per-world bitmask of contact /
constraint buffer overflows) is read; any bit set raises ``SimulationError``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch
import warp as wp

from deepgait_warp.cli_output import silence_warp_module_loads
from deepgait_warp.sim.backends.base import PhysicsBackend, SimulationError
from deepgait_warp.sim.world import ModelCache, ModelLayout, SimConfig
from deepgait_warp.warp_launch import run_captured

silence_warp_module_loads()  # Warp's per-module load lines would spoil `--json` output on stdout

try:
    import mujoco_warp as mjw
except ImportError as exc:  # pragma: no cover
    raise ImportError("backend 'mujoco_warp' needs the mujoco-warp package") from exc


def _batched_fields() -> list[str]:
    from mujoco_warp._src import types, warp_util

    out = []
    for f in dataclasses.fields(types.Model):
        if warp_util.is_array_spec(f.type):
            shape = getattr(f.type, "shape", ())
            if shape and shape[0] == "*":
                out.append(f.name)
    return out


class MujocoWarpBackend(PhysicsBackend):
    name = "mujoco_warp"
    last_core_s = 0.0

    def __init__(self, terrain, cfg: SimConfig, num_envs: int):
        wp.init()
        self.cfg, self.num_envs = cfg, int(num_envs)
        self.wp_device = wp.get_device(cfg.device)
        self.device = torch.device(wp.device_to_torch(self.wp_device))
        self.cache = ModelCache(terrain, cfg)
        self._mjm = self.cache.get(cfg.base_mass_kg, cfg.shank_length_m)
        self.layout = ModelLayout.of(self._mjm)
        self._dev_models: dict[tuple, object] = {}
        with wp.ScopedDevice(self.wp_device):
            nominal = mjw.put_model(self._mjm)
            probe_mjm = self.cache.get(cfg.base_mass_kg * 1.37, cfg.shank_length_m * 1.13)
            probe = mjw.put_model(probe_mjm)
            self.varying = []
            for name in _batched_fields():
                a, b = getattr(nominal, name, None), getattr(probe, name, None)
                if isinstance(a, wp.array) and isinstance(b, wp.array) and a.shape == b.shape and a.size:
                    if not np.array_equal(a.numpy(), b.numpy()):
                        self.varying.append(name)
            self.m = mjw.put_model(self._mjm, batch_sizes={f: self.num_envs for f in self.varying})
            self._dev_models[ModelCache.key(cfg.base_mass_kg, cfg.shank_length_m)] = nominal
            self._dev_models[ModelCache.key(cfg.base_mass_kg * 1.37, cfg.shank_length_m * 1.13)] = probe
            self.d = mjw.make_data(self._mjm, nworld=self.num_envs, nconmax=cfg.nconmax_per_world,
                                   njmax=cfg.njmax_per_world)
        d = self.d
        self.qpos = wp.to_torch(d.qpos)
        self.qvel = wp.to_torch(d.qvel)
        self.sensordata = wp.to_torch(d.sensordata)
        self._ctrl = wp.to_torch(d.ctrl)
        self._warm = wp.to_torch(d.qacc_warmstart)
        self._time = wp.to_torch(d.time)
        self._overflow = wp.to_torch(d.overflow)
        self._graphs: dict[int, object] = {}
        # Warp records the physics steps into a graph on CUDA, and on the CPU device too
        # (Warp 1.19's CPU capture replays the kernel launches without Python).
        if self.wp_device.is_cuda:
            self.use_graph = bool(wp.is_mempool_enabled(self.wp_device))  # capture needs the mempool
        else:
            self.use_graph = cfg.warp_cpu_graph

    def _steps(self, nsteps: int) -> None:
        for _ in range(nsteps):
            mjw.step(self.m, self.d)

    def step(self, ctrl: torch.Tensor, nsteps: int) -> None:
        self._ctrl.copy_(ctrl)
        t0 = time.perf_counter()
        run_captured(self._graphs, nsteps, lambda: self._steps(nsteps), self.wp_device, self.use_graph)
        self.last_core_s = time.perf_counter() - t0
        if bool(self._overflow.any()):
            bits = int(self._overflow.max())
            raise SimulationError(f"MuJoCo Warp overflow (bitmask {bits:#x}, mjw.OverflowType): contacts or constraints "
                                  "were dropped; raise SimConfig.nconmax_per_world / njmax_per_world")

    def set_state(self, ids: np.ndarray, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        it = torch.as_tensor(ids, device=self.device)
        self.qpos[it] = qpos.to(self.qpos.dtype)
        self.qvel[it] = qvel.to(self.qvel.dtype)
        self._warm[it] = 0.0

    def _device_model(self, key):
        if key not in self._dev_models:
            with wp.ScopedDevice(self.wp_device):
                self._dev_models[key] = mjw.put_model(self.cache.get(*key))
        return self._dev_models[key]

    def set_params(self, ids, base_mass_kg, shank_length_m) -> None:
        groups: dict[tuple, list[int]] = {}
        for i, mass, shank in zip(ids, base_mass_kg, shank_length_m):
            groups.setdefault(ModelCache.key(float(mass), float(shank)), []).append(int(i))
        for key, rows in groups.items():
            src = self._device_model(key)
            it = torch.as_tensor(rows, device=self.device)
            for name in self.varying:
                dst_t = wp.to_torch(getattr(self.m, name))
                dst_t[it] = wp.to_torch(getattr(src, name))[0].to(dst_t.dtype)

    def refresh(self, ids, ctrl: torch.Tensor) -> None:
        keep = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        keep[torch.as_tensor(ids, device=self.device)] = False
        saved = self.sensordata[keep].clone()
        self._ctrl.copy_(ctrl)
        with wp.ScopedDevice(self.wp_device):
            mjw.forward(self.m, self.d)
        self.sensordata[keep] = saved
