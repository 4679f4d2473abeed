"""MuJoCo C backend: one single-robot MjModel per robot, stepped by ``mujoco.rollout``.

Every robot is its own small world (robot + the shared static terrain geoms); the C
rollout module steps all of them in native threads (no Python loop over robots), with
per-robot models, so base mass and shank length can differ per robot. State is the
MuJoCo "full physics" state vector, kept in one (N, nstate) float64 array that the torch
views ``qpos``/``qvel`` share. Each control step starts the constraint solver cold
(``initial_warmstart`` = 0), which keeps every robot's trajectory independent of the
others and of the thread that stepped it (bitwise reproducible).

Overflow: MuJoCo C reports a full contact / constraint arena (and invalid states) as
``mjData.warning``; the rollout module then freezes that robot for the rest of the call.
A frozen robot (its clock did not advance) or a warning left in a thread's MjData raises
``SimulationError`` (the state is left as before the call). With the default 8 MB arena
per thread a robot on boxes is far from full (a few dozen contacts at most).
"""

from __future__ import annotations

import os
import time

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout

from deepgait_warp.sim.backends.base import PhysicsBackend, SimulationError
from deepgait_warp.sim.world import ModelCache, ModelLayout, SimConfig

_FATAL_WARNINGS = (mujoco.mjtWarning.mjWARN_CONTACTFULL, mujoco.mjtWarning.mjWARN_CNSTRFULL,
                   mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                   mujoco.mjtWarning.mjWARN_BADQVEL)
_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


class MujocoCBackend(PhysicsBackend):
    name = "mujoco_c"
    last_core_s = 0.0

    def __init__(self, terrain, cfg: SimConfig, num_envs: int):
        self.cfg, self.num_envs = cfg, int(num_envs)
        self.device = torch.device("cpu")
        self.cache = ModelCache(terrain, cfg)
        m0 = self.cache.get(cfg.base_mass_kg, cfg.shank_length_m)
        self.layout = ModelLayout.of(m0)
        self.models = [m0] * self.num_envs
        self.nthread = cfg.num_threads or default_threads()
        self.nthread = max(1, min(self.nthread, self.num_envs))
        self.datas = [mujoco.MjData(m0) for _ in range(self.nthread)]
        self._scratch = mujoco.MjData(m0)
        self._pool = mj_rollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)
        self.nstate = mujoco.mj_stateSize(m0, _SPEC)
        self._off_qpos = mujoco.mj_stateSize(m0, mujoco.mjtState.mjSTATE_TIME)
        self._off_qvel = self._off_qpos + m0.nq
        d = self._scratch
        mujoco.mj_resetData(m0, d)
        s0 = np.empty(self.nstate)
        mujoco.mj_getState(m0, d, s0, _SPEC)
        self.state = np.ascontiguousarray(np.tile(s0, (self.num_envs, 1)))
        self._sd = np.zeros((self.num_envs, m0.nsensordata))
        self._bufs: dict[int, tuple] = {}
        self._warm = np.zeros((self.num_envs, m0.nv))
        st = torch.from_numpy(self.state)
        self.qpos = st[:, self._off_qpos:self._off_qvel]
        self.qvel = st[:, self._off_qvel:self._off_qvel + m0.nv]
        self.sensordata = torch.from_numpy(self._sd)

    def _buffers(self, nsteps: int):
        if nsteps not in self._bufs:
            n, m = self.num_envs, self.models[0]
            self._bufs[nsteps] = (np.zeros((n, nsteps, m.nu)), np.zeros((n, nsteps, self.nstate)),
                                  np.zeros((n, nsteps, m.nsensordata)))
        return self._bufs[nsteps]

    def _check_warnings(self) -> None:
        for d in self.datas:
            for w in _FATAL_WARNINGS:
                if d.warning[w].number:
                    n = d.warning[w].number
                    for dd in self.datas:
                        dd.warning[w].number = 0
                    raise SimulationError(
                        f"MuJoCo C warning {mujoco.mjtWarning(w).name} ({n} times): contacts/constraints "
                        "would be dropped or the state is invalid; enlarge <size memory> or check the terrain")

    def step(self, ctrl: torch.Tensor, nsteps: int) -> None:
        c, st, sd = self._buffers(nsteps)
        c[:] = ctrl.detach().to("cpu", torch.float64).numpy()[:, None, :]
        t0 = time.perf_counter()
        self._pool.rollout(self.models, self.datas, self.state, c, nstep=nsteps, initial_warmstart=self._warm,
                           state=st, sensordata=sd, skip_checks=True)
        self.last_core_s = time.perf_counter() - t0
        # The rollout module stops stepping a robot at its first MuJoCo warning (contact or
        # constraint buffer full, bad qacc/qpos/qvel) and repeats its state: such a robot's
        # clock did not advance over the last step. Warnings of the last robot of each
        # thread are also still in its MjData.
        t_prev = st[:, -2, 0] if nsteps > 1 else self.state[:, 0]
        frozen = np.flatnonzero(~(st[:, -1, 0] > t_prev))
        if len(frozen):
            raise SimulationError(
                f"MuJoCo C stopped robots {frozen[:10].tolist()} on a warning (contact/constraint buffer full or "
                "invalid state); their contacts cannot be trusted")
        self._check_warnings()
        self.state[:] = st[:, -1]
        self._sd[:] = sd[:, -1]

    def set_state(self, ids: np.ndarray, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        self.qpos[ids] = qpos.to(torch.float64)
        self.qvel[ids] = qvel.to(torch.float64)

    def set_params(self, ids, base_mass_kg, shank_length_m) -> None:
        for i, mass, shank in zip(ids, base_mass_kg, shank_length_m):
            self.models[int(i)] = self.cache.get(float(mass), float(shank))

    def model_of(self, i: int) -> mujoco.MjModel:
        return self.models[int(i)]

    def refresh(self, ids, ctrl: torch.Tensor) -> None:
        d = self._scratch
        c = ctrl.detach().to("cpu", torch.float64).numpy()
        for i in ids:
            i = int(i)
            m = self.models[i]
            mujoco.mj_setState(m, d, self.state[i], _SPEC)
            d.ctrl[:] = c[i]
            mujoco.mj_forward(m, d)
            self._sd[i] = d.sensordata

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None
