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
    plan_durations (N, P), plan_phases_written (N,), terrain (), version ()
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
                    terrain=np.array(terrain), version=np.array(TRAJECTORY_VERSION))
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **data)
        return path

