"""What a deployed run leaves to look at: a trajectory file (and a video, ``controller/video.py``).

- ``TrajectoryRecorder``: every ``every`` control steps, for all robots: time, base position and
  rotation, joint positions, foot points, measured contacts, the plan's target footholds and
  contacts, and whether the episode still runs. ``save`` writes one ``.npz`` (format below),
  with the episodes' starts, goals, outcomes and the written plan phases.
- ``FrameRecorder`` (``controller/video.py``): offscreen renders of a few robots, camera following
  each, the plan's footholds drawn; an H.264 mp4 or an animated GIF by the file's suffix.

Trajectory file (version ``TRAJECTORY_VERSION``; T recorded steps, N robots):

    time_s        (T,)        s since the episodes started
    base_pos_w    (T, N, 3)   m, world
    base_rot_w    (T, N, 3, 3) base -> world
    joint_pos     (T, N, 12)  rad, legs LF RF LH RH, joints HAA HFE KFE
    feet_w        (T, N, 4, 3) foot-sphere centres, m
    contacts      (T, N, 4)   measured foot contacts
    target_feet_w (T, N, 4, 3) the plan's target footholds (look-ahead)
    target_contacts (T, N, 4) the plan's target contacts
    running       (T, N)      the episode had not ended
    goal_w (N, 3), outcome (N,), plan_footholds (N, P, 4, 3), plan_contacts (N, P, 4),
    plan_durations (N, P), plan_phases_written (N,), terrain (), terrain_seed (), version ()

``measured_episode`` turns one robot's trajectory into the episode format ``planner/plot.py``
draws (``deepgait plot trajectory``): one entry per measured touchdown, with the base and feet
where the simulator had them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.io_utils import atomic_path

TRAJECTORY_VERSION = 1


class TrajectoryRecorder:
    def __init__(self, hierarchy, every: int = 2):
        self.h, self.every = hierarchy, max(1, int(every))
        self.rows: dict[str, list] = {k: [] for k in ("time_s", "base_pos_w", "base_rot_w", "joint_pos", "feet_w",
                                                         "contacts", "target_feet_w", "target_contacts", "running")}
        self.steps = 0

    def capture(self) -> None:
        self.steps += 1
        if (self.steps - 1) % self.every:
            return
        env, st = self.h.env, self.h.env.state
        _, targets, target_contacts, _ = env.plan.query(env.time_s)
        for name, value in (("base_pos_w", st.base_pos_w), ("base_rot_w", st.base_rot_w), ("joint_pos", st.joint_pos),
                            ("feet_w", st.feet_w), ("contacts", st.contacts.bool()), ("target_feet_w", targets),
                            ("target_contacts", target_contacts), ("running", self.h.active)):
            self.rows[name].append(value.detach().cpu().clone())
        self.rows["time_s"].append(torch.tensor(self.h.clock_s))

    def save(self, path: str | Path, terrain: str) -> Path:
        path = Path(path)
        if path.suffix != ".npz":
            raise UserInputError(f"--trajectory: {str(path)!r} must end in .npz")
        h = self.h
        data = {k: torch.stack(v).numpy() for k, v in self.rows.items() if v}
        plan = h.env.plan
        data.update(goal_w=h.goal.cpu().numpy(), outcome=h.outcome.cpu().numpy(),
                    plan_footholds=plan.footholds.cpu().numpy(), plan_contacts=plan.contacts.cpu().numpy(),
                    plan_durations=plan.durations.cpu().numpy(), plan_phases_written=h.written.cpu().numpy(),
                    terrain=np.array(terrain), terrain_seed=np.array(int(h.planner_cfg.terrain_seed)),
                    version=np.array(TRAJECTORY_VERSION))
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **data)
        return path


# A foot counts as touched down once its measured contact has held this long (s): a foot that
# brushes the ground in its swing is not a foothold.
TOUCHDOWN_HOLD_S = 0.1


def load_trajectory(path: str | Path) -> dict:
    """The arrays of a trajectory file (module doc), checked to be one."""
    path = Path(path)
    if path.suffix != ".npz" or not path.is_file():
        raise UserInputError(f"--file: {str(path)!r} is not a trajectory file (.npz, written by deepgait run --trajectory)")
    with np.load(path) as f:
        data = {k: f[k] for k in f.files}
    if int(data.get("version", -1)) != TRAJECTORY_VERSION or "base_pos_w" not in data:
        raise UserInputError(f"--file: {str(path)!r} is not a trajectory file of version {TRAJECTORY_VERSION}")
    return data


def measured_episode(data: dict, robot: int, foot_radius_m: float) -> dict:
    """Robot ``robot``'s episode of a loaded trajectory file as ``planner/plot.py``'s episode dict
    (without its terrain ``view``): the first recorded instant, then one phase per measured
    touchdown (``TOUCHDOWN_HOLD_S``) while the episode ran; feet as contact points (sphere centres
    less ``foot_radius_m``); the outcome's name."""
    from deepgait_warp.deployment.outcomes import OUTCOME_NAMES
    from deepgait_warp.planner.plot import LEGS

    n = data["base_pos_w"].shape[1]
    if not 0 <= robot < n:
        raise UserInputError(f"--robot: {robot} is not a robot of the file; expected 0 to {n - 1}")
    running = data["running"][:, robot].astype(bool)
    steps = int(running.sum()) if not running.all() else running.shape[0]
    base = data["base_pos_w"][:steps, robot]
    feet = data["feet_w"][:steps, robot].copy()
    feet[..., 2] -= foot_radius_m
    contacts = data["contacts"][:steps, robot].astype(bool)
    dt = float(np.median(np.diff(data["time_s"]))) if data["time_s"].shape[0] > 1 else 0.02
    hold = max(1, int(round(TOUCHDOWN_HOLD_S / dt)))

    def phase(i: int, landing: np.ndarray) -> dict:
        swinging = [leg for leg, c in zip(LEGS, contacts[i]) if not c]
        config = "4" if not swinging else "".join(f"-{leg}" for leg in swinging)
        return {"position": base[i], "feet": feet[i], "contacts": contacts[i], "config": config, "landing": landing}

    phases = [phase(0, np.zeros(4, bool))]
    for i in range(1, steps - hold + 1):
        # a touchdown: no contact at i-1, contact held from i for ``hold`` samples
        landing = ~contacts[i - 1] & contacts[i:i + hold].all(0)
        if landing.any():
            at = min(i + hold - 1, steps - 1)               # where the foot stands once it holds
            phases.append(phase(at, landing))
    outcome = OUTCOME_NAMES.get(int(data["outcome"][robot]), "unknown")
    return {"phases": phases, "goal": data["goal_w"][robot], "outcome": outcome}
