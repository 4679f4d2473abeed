"""What a deployed run leaves to look at: a trajectory file and an animated picture.

- ``TrajectoryRecorder``: every ``every`` control steps, for all robots: time, base position and
  rotation, joint positions, foot points, measured contacts, the plan's target footholds and
  contacts, and whether the episode still runs. ``save`` writes one ``.npz`` (format below),
  with the episodes' starts, goals, outcomes and the written plan phases.
- ``FrameRecorder``: offscreen MuJoCo renders (EGL, no display needed) of a few robots, the
  camera following each robot's base, the plan's target footholds drawn as small discs
  (green: in contact, orange: the swing's target); tiles side by side, written as an animated
  GIF (no video encoder is needed).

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

import math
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


class FrameRecorder:
    """Tiles of ``robots`` rendered every ``1 / fps`` s of simulated time (CPU backend only)."""

    def __init__(self, hierarchy, robots=(0, 1), fps: float = 10.0, width: int = 320, height: int = 240,
                 max_seconds: float = 30.0):
        import mujoco

        sim = hierarchy.env.physics.sim
        if not hasattr(sim.backend, "model_of"):
            raise UserInputError("--record: frames are rendered from the MuJoCo C backend; run on --device cpu")
        self.h, self.sim, self.mujoco = hierarchy, sim, mujoco
        self.robots = [r for r in robots if r < hierarchy.num_envs]
        self.dt_s, self.max_frames = 1.0 / fps, int(math.ceil(max_seconds * fps))
        self.width, self.height = width, height
        self.frames: list[np.ndarray] = []
        self._next_s = 0.0
        model = sim.backend.model_of(self.robots[0])
        model.vis.headlight.ambient[:] = 0.45        # the scene's own lights leave the robot dark
        model.vis.headlight.diffuse[:] = 0.75
        try:
            self.renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # no GL context: the one thing this machine cannot do here
            raise UserInputError(f"--record: no offscreen OpenGL context ({type(exc).__name__}: {exc}); "
                                 "set MUJOCO_GL=egl (or osmesa) where a GPU or Mesa driver is present") from exc
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance, self.camera.elevation = 2.2, -25.0

    def capture(self) -> None:
        if len(self.frames) >= self.max_frames or self.h.clock_s + 1e-9 < self._next_s:
            return
        self._next_s += self.dt_s
        tiles = [self._render(i) for i in self.robots]
        self.frames.append(np.concatenate(tiles, axis=1))

    def _render(self, i: int) -> np.ndarray:
        mj, env = self.mujoco, self.h.env
        model = self.sim.backend.model_of(i)
        data = mj.MjData(model)
        data.qpos[:] = self.sim.backend.qpos[i].cpu().numpy()
        mj.mj_forward(model, data)
        base = env.state.base_pos_w[i].cpu().numpy()
        rot = env.state.base_rot_w[i].cpu().numpy()
        self.camera.lookat[:] = base
        self.camera.azimuth = math.degrees(math.atan2(rot[1, 0], rot[0, 0])) + 135.0
        self.renderer.update_scene(data, self.camera)
        _, targets, contacts, _ = env.plan.query(env.time_s)
        scene = self.renderer.scene
        for k in range(4):
            if scene.ngeom >= scene.maxgeom:
                break
            pos = targets[i, k].cpu().numpy().astype(np.float64)
            pos[2] -= 0.029                                   # on the ground under the foot-sphere centre
            rgba = np.array([0.1, 0.8, 0.2, 0.9] if bool(contacts[i, k]) else [1.0, 0.5, 0.0, 0.9], dtype=np.float32)
            mj.mjv_initGeom(scene.geoms[scene.ngeom], mj.mjtGeom.mjGEOM_CYLINDER, np.array([0.035, 0.035, 0.002]),
                            pos, np.eye(3).flatten(), rgba)
            scene.ngeom += 1
        return self.renderer.render().copy()

    def save(self, path: str | Path) -> Path:
        from PIL import Image

        path = Path(path)
        if not self.frames:
            raise UserInputError("--record: no frame was rendered (the run ended before the first one)")
        images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=128) for f in self.frames]
        with atomic_path(path) as tmp:
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=int(round(1000 * self.dt_s)), loop=0)
        return path

    def contact_sheet(self, path: str | Path, count: int = 4) -> Path:
        """``count`` frames spread over the recording, stacked top to bottom, as one PNG."""
        from PIL import Image

        picks = np.linspace(0, len(self.frames) - 1, min(count, len(self.frames))).round().astype(int)
        sheet = np.concatenate([self.frames[i] for i in picks], axis=0)
        with atomic_path(path) as tmp:
            Image.fromarray(sheet).save(tmp, format="PNG")
        return Path(path)
