"""Phase plans from planner rollouts: a file of phase sequences, read with numpy and torch only.

The controller sees phase plans, never the planner: ``deepgait plans export`` (in
``deepgait_warp.planner.rollouts``; the file format is ``deepgait_warp.plan_file``) writes E episodes of
accepted support phases; this module validates such a file against the controller's terrain and
turns episodes into ``PhasePlan``s. No planner module is imported here.

Sampling rule (``PlanLibrary.sample``), for M robots being reset:

- each robot draws an episode uniformly (with replacement) from the file, with the env's generator;
- it spawns at the episode's initial base xy and yaw, so the plan's footholds (world positions on
  that terrain) lie around it; the spawn height and roll/pitch/joint noise are the env's own;
- phase s of the plan has the episode's footholds + ``foot_height_m`` in z (targets refer to the
  foot point the backend reports), its contacts, and lasts t_elapsed + t_switch; the clock starts
  at the first phase's reference instant (t0 = its t_elapsed), as in ``plan_from_support_phases``;
- the first phase (every episode starts on four feet) lasts ``settle_s`` longer: the robot, dropped
  onto its first footholds, settles before its first foot lifts, as in deployment;
- after the episode's last valid phase the plan holds that phase's footholds as an all-feet
  stance for ``hold_s`` (the env passes episode_length_s + margin_s, so a short episode never
  runs out of plan);
- no foothold bias: unlike the cyclic generator's targets, the planner chose these footholds on
  the terrain (away from edges and gaps); a random shift would undo that and leave z wrong.

Files with the planner's base poses (``base_position``, ``base_euler``) also give, per sampled
plan, each phase's planned base pose at its reference instant (``base_poses``): what the
planned-base controller follows (``planned_base.py``).
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch

from deepgait_warp.controller.phase_plan import PhasePlan
from deepgait_warp.errors import UserInputError
from deepgait_warp.plan_file import ARRAY_KEYS, META_KEYS, OPTIONAL_ARRAY_KEYS
from deepgait_warp.plan_file import VERSION as PLAN_FILE_VERSION



@dataclass
class PlanLibrary:
    """E episodes of up to P phases (shapes as in the file; tensors on one device)."""

    footholds: torch.Tensor    # (E, P, 4, 3) m, contact points on the terrain
    contacts: torch.Tensor     # (E, P, 4) bool
    t_elapsed: torch.Tensor    # (E, P) s
    t_switch: torch.Tensor     # (E, P) s
    num_phases: torch.Tensor   # (E,) long, valid phases
    start_pose: torch.Tensor   # (E, 3) x, y (m), yaw (rad)
    reached: torch.Tensor      # (E,) bool
    terrain: str
    terrain_seed: int
    path: str = ""
    policy: str = ""
    base_position: torch.Tensor | None = None   # (E, P, 3) m, the planner's base at each phase's reference instant
    base_euler: torch.Tensor | None = None      # (E, P, 3) rad, roll, pitch, yaw

    @property
    def has_base_poses(self) -> bool:
        return self.base_position is not None

    @property
    def num_episodes(self) -> int:
        return int(self.num_phases.shape[0])

    @property
    def max_phases(self) -> int:
        return int(self.footholds.shape[1])

    def to(self, device) -> "PlanLibrary":
        moved = {f.name: getattr(self, f.name) for f in fields(self)}
        for k in ARRAY_KEYS + OPTIONAL_ARRAY_KEYS:
            if moved[k] is not None:
                moved[k] = moved[k].to(device)
        return PlanLibrary(**moved)

    def sample(self, m: int, generator: torch.Generator, foot_height_m: float = 0.0, hold_s: float = 10.0,
               settle_s: float = 0.0) -> tuple[PhasePlan, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Plans for ``m`` robots (rule in the module doc): (plan with P + 1 phases, spawn xy (m,2),
        spawn yaw (m,), episode index (m,))."""
        dev = self.footholds.device
        ep = torch.randint(0, self.num_episodes, (m,), device=dev, generator=generator)
        held, take = self._slots(ep, self.max_phases + 1)   # room for the held stance after the last phase
        feet = take(self.footholds) + torch.tensor([0.0, 0.0, float(foot_height_m)], device=dev)
        contacts = take(self.contacts) | held.unsqueeze(-1)
        t_e = take(self.t_elapsed)
        durations = torch.where(held, torch.full_like(t_e, float(hold_s)), t_e + take(self.t_switch))
        durations[:, 0] += float(settle_s)     # the initial four-foot stance, longer by the settling time
        plan = PhasePlan.build(feet, contacts, durations.clamp(min=1e-3), t0=t_e[:, 0].clone())
        pose = self.start_pose[ep]
        return plan, pose[:, :2].clone(), pose[:, 2].clone(), ep

    def base_poses(self, ep: torch.Tensor, plan: PhasePlan) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """For episodes ``ep`` (m,) and their plans from ``sample``: the planned base position (m, P+1, 3),
        roll/pitch/yaw (m, P+1, 3) and the plan time of each phase's reference instant (m, P+1); the
        held stance after the last phase has none (+inf: the controller holds the last pose)."""
        if not self.has_base_poses:
            raise ValueError(f"plan library {self.path!r} has no base poses")
        held, take = self._slots(ep, plan.num_phases)
        start = plan.phase_end - plan.durations
        ref_time = torch.where(held, torch.full_like(start, float("inf")), start + take(self.t_elapsed))
        return take(self.base_position), take(self.base_euler), ref_time

    def _slots(self, ep: torch.Tensor, p: int):
        """For episodes ``ep`` (m,) laid out on ``p`` slots: which slots lie past the episode's last
        valid phase (m, p) and a function gathering an (E, P, ...) array onto the slots (the held
        slots repeat the last valid phase)."""
        m = int(ep.numel())
        n_valid = self.num_phases[ep]
        phase = torch.arange(p, device=ep.device).unsqueeze(0)
        held = phase >= n_valid.unsqueeze(1)
        src = torch.minimum(phase, (n_valid - 1).unsqueeze(1))

        def take(x: torch.Tensor) -> torch.Tensor:
            rows = x[ep]
            idx = src.view(m, p, *([1] * (rows.dim() - 2))).expand(m, p, *rows.shape[2:])
            return torch.gather(rows, 1, idx)

        return held, take


def _fail(path, what: str):
    raise UserInputError(f"plan library {str(path)!r}: {what}")


def load_plan_library(path: str | Path, terrain: str | None = None, terrain_seed: int | None = None,
                      device: torch.device | str = "cpu") -> PlanLibrary:
    """Read and validate a file from ``deepgait plans export``; with ``terrain`` (and
    ``terrain_seed``), also check that its plans were made on that terrain."""
    path = Path(path)
    if not path.is_file():
        _fail(path, "does not exist; expected a .npz file from 'deepgait plans export'")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        _fail(path, f"is not a readable .npz file ({type(exc).__name__}: {exc}); "
                    "expected a file from 'deepgait plans export'")
    for key in ARRAY_KEYS + META_KEYS:
        if key not in data:
            _fail(path, f"missing key {key!r}; expected keys {', '.join(ARRAY_KEYS + META_KEYS)}")
    try:
        version, lib_terrain, lib_seed = int(data["version"]), str(data["terrain"]), int(data["terrain_seed"])
    except (TypeError, ValueError):
        _fail(path, "version, terrain and terrain_seed must be single values")
    if version != PLAN_FILE_VERSION:
        _fail(path, f"format version {version}; expected {PLAN_FILE_VERSION}")
    f = data["footholds"]
    if f.ndim != 4 or f.shape[2:] != (4, 3) or f.shape[0] < 1 or f.shape[1] < 1:
        _fail(path, f"footholds have shape {f.shape}; expected (E, P, 4, 3) with E, P >= 1")
    e, p = f.shape[:2]
    expected = {"contacts": (e, p, 4), "t_elapsed": (e, p), "t_switch": (e, p), "num_phases": (e,),
                "start_pose": (e, 3), "reached": (e,)}
    for key, shape in expected.items():
        if data[key].shape != shape:
            _fail(path, f"{key} has shape {data[key].shape}; expected {shape} (footholds are {f.shape})")
    n = data["num_phases"]
    if not np.issubdtype(n.dtype, np.integer) or (n < 1).any() or (n > p).any():
        _fail(path, f"num_phases must be integers in [1, {p}]; got {n.min()} .. {n.max()}")
    present = [k for k in OPTIONAL_ARRAY_KEYS if k in data]
    if present and len(present) != len(OPTIONAL_ARRAY_KEYS):
        _fail(path, f"has {present[0]} without {', '.join(k for k in OPTIONAL_ARRAY_KEYS if k not in data)}; "
                    f"expected all of {', '.join(OPTIONAL_ARRAY_KEYS)} or none")
    for key in present:
        if data[key].shape != (e, p, 3):
            _fail(path, f"{key} has shape {data[key].shape}; expected {(e, p, 3)} (footholds are {f.shape})")
    for key in ("footholds", "t_elapsed", "t_switch", "start_pose", *present):
        if not np.isfinite(data[key]).all():
            _fail(path, f"{key} holds non-finite values")
    if (data["t_elapsed"] < 0).any() or (data["t_switch"] < 0).any():
        _fail(path, "t_elapsed and t_switch must be >= 0 s")
    if terrain is not None and (lib_terrain != terrain or (terrain_seed is not None and lib_seed != terrain_seed)):
        want = terrain if terrain_seed is None else f"{terrain} (terrain seed {terrain_seed})"
        _fail(path, f"plans are for terrain {lib_terrain} (terrain seed {lib_seed}); the controller runs on {want}")
    as_t = lambda x, dtype: torch.as_tensor(np.asarray(x), dtype=dtype, device=device)  # noqa: E731
    return PlanLibrary(
        footholds=as_t(f, torch.float32), contacts=as_t(data["contacts"].astype(bool), torch.bool),
        t_elapsed=as_t(data["t_elapsed"], torch.float32), t_switch=as_t(data["t_switch"], torch.float32),
        num_phases=as_t(n, torch.long), start_pose=as_t(data["start_pose"], torch.float32),
        reached=as_t(data["reached"].astype(bool), torch.bool), terrain=lib_terrain, terrain_seed=lib_seed,
        path=str(path), policy=str(data["policy"]) if "policy" in data else "",
        **{k: as_t(data[k], torch.float32) for k in present})
