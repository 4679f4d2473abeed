"""Offscreen videos of robots in a controller env: ``FrameRecorder`` (mp4 or GIF by suffix).

Offscreen MuJoCo renders (EGL, no display needed) of a few robots, the camera following each
robot's base, the plan's target footholds drawn as small discs (green: in contact, orange: the
swing's target), the terrain's boxes coloured by the height of their tops (``shade_terrain``: a
stair's treads, a gap's pit and a stone's top each get their own colour, where one grey hides
them); tiles side by side, written as an H.264 mp4 (PyAV, the ``record`` extra) or an
animated GIF (no encoder needed). Every backend renders: its robots' state is drawn on the MJCF
model of their (mass, shank) variant. Used by ``deepgait record`` (controller/record.py) and
``deepgait run --record`` (deployment).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from deepgait_warp.errors import UserInputError
from deepgait_warp.io_utils import atomic_path
from deepgait_warp.robot.model import TERRAIN_CONTYPE
from deepgait_warp.sim.world import ModelLayout

FRAME_FORMATS = (".mp4", ".gif")
# A foothold mark sits this far below the target foot-sphere centre: on the ground under it (m).
FOOTHOLD_MARK_DROP_M = 0.029


def check_frame_path(path: str | Path, option: str = "--record") -> Path:
    """``path`` if its suffix names a frame format this machine can write; else one clear line."""
    path = Path(path)
    if path.suffix not in FRAME_FORMATS:
        raise UserInputError(f"{option}: {str(path)!r} must end in {' or '.join(FRAME_FORMATS)}")
    if path.suffix == ".mp4":
        try:
            import av  # noqa: F401
        except ImportError:
            raise UserInputError(f"{option}: writing .mp4 needs PyAV, the 'record' extra (pip install -e "
                                 "'.[record]'); a .gif needs nothing") from None
    return path


# Terrain colours from the lowest top to the highest: pit blue-grey, mid green, high sand.
TERRAIN_COLOUR_STOPS = np.array([[0.30, 0.36, 0.48], [0.42, 0.60, 0.42], [0.86, 0.76, 0.52]])
# The colour stops span at least this height, so that a terrain a few centimetres high is not
# painted pit-blue to sand (m).
TERRAIN_COLOUR_SPAN_MIN_M = 0.3
# Tops within this of each other are one level (m); every other level is drawn darker.
TERRAIN_LEVEL_RESOLUTION_M = 0.01
TERRAIN_ALTERNATE_LEVEL_BRIGHTNESS = 0.75


def terrain_colour(top_z_m: np.ndarray, low_m: float, high_m: float) -> np.ndarray:
    """(K,4) RGBA for terrain tops ``top_z_m`` (K,): the colour stops spread from low_m to high_m."""
    span = max(high_m - low_m, TERRAIN_COLOUR_SPAN_MIN_M)
    u = np.clip((np.asarray(top_z_m, dtype=np.float64) - low_m) / span, 0.0, 1.0) * (len(TERRAIN_COLOUR_STOPS) - 1)
    lower = np.minimum(np.floor(u).astype(int), len(TERRAIN_COLOUR_STOPS) - 2)
    frac = (u - lower)[:, None]
    rgb = TERRAIN_COLOUR_STOPS[lower] * (1.0 - frac) + TERRAIN_COLOUR_STOPS[lower + 1] * frac
    return np.concatenate([rgb, np.ones((len(rgb), 1))], 1)


def shade_terrain(model) -> None:
    """Colour ``model``'s terrain boxes (its contype) by the height of their tops, in place (a
    rendering attribute only: contacts and dynamics do not read ``geom_rgba``). The distinct levels,
    ranked by height, alternate in brightness, so that two treads one riser apart never look alike
    even where the colour ramp changes little between them."""
    import mujoco

    terrain = np.flatnonzero(model.geom_contype == TERRAIN_CONTYPE)
    boxes = terrain[model.geom_type[terrain] == mujoco.mjtGeom.mjGEOM_BOX]
    if len(boxes) == 0:
        return
    tops = model.geom_pos[boxes, 2] + model.geom_size[boxes, 2]
    rgba = terrain_colour(tops, float(tops.min()), float(tops.max()))
    _, level = np.unique(np.round(tops / TERRAIN_LEVEL_RESOLUTION_M), return_inverse=True)
    rgba[level % 2 == 1, :3] *= TERRAIN_ALTERNATE_LEVEL_BRIGHTNESS
    model.geom_rgba[boxes] = rgba.astype(model.geom_rgba.dtype)


def _model_of(sim, i: int):
    """The MJCF model robot ``i`` of ``sim`` simulates (its mass and shank), for rendering."""
    backend = sim.backend
    if hasattr(backend, "model_of"):
        return backend.model_of(i)
    return backend.cache.get(float(sim.base_mass_kg[i]), float(sim.shank_length_m[i]))


class FrameRecorder:
    """Tiles of ``robots`` rendered every ``1 / fps`` s of simulated time.

    ``hierarchy``: what is recorded, anything with ``env`` (a ControllerEnv), ``num_envs`` and
    ``clock_s`` (seconds since the start); the deployment's ``Hierarchy`` is one."""

    def __init__(self, hierarchy, robots=(0, 1), fps: float = 10.0, width: int = 320, height: int = 240,
                 max_seconds: float = 30.0):
        import mujoco

        sim = hierarchy.env.physics.sim
        reference = ModelLayout.of(_model_of(sim, 0))
        layout = sim.backend.layout
        if layout.nq != reference.nq or not np.array_equal(layout.joint_qpos, reference.joint_qpos):
            raise UserInputError(f"--record: backend {sim.backend.name!r} orders qpos unlike the MJCF; "
                                 "its robots cannot be drawn on the MJCF model")
        self.h, self.sim, self.mujoco = hierarchy, sim, mujoco
        self.robots = [r for r in robots if r < hierarchy.num_envs]
        self.dt_s, self.max_frames = 1.0 / fps, int(math.ceil(max_seconds * fps))
        self.width, self.height = width, height
        self.frames: list[np.ndarray] = []
        self._next_s = 0.0
        model = _model_of(sim, self.robots[0])
        model.vis.headlight.ambient[:] = 0.45        # the scene's own lights leave the robot dark
        model.vis.headlight.diffuse[:] = 0.75
        for robot in self.robots:  # every variant model drawn (mass, shank) shows the terrain's heights
            shade_terrain(_model_of(sim, robot))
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
        model = _model_of(self.sim, i)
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
            pos[2] -= FOOTHOLD_MARK_DROP_M
            rgba = np.array([0.1, 0.8, 0.2, 0.9] if bool(contacts[i, k]) else [1.0, 0.5, 0.0, 0.9], dtype=np.float32)
            mj.mjv_initGeom(scene.geoms[scene.ngeom], mj.mjtGeom.mjGEOM_CYLINDER, np.array([0.035, 0.035, 0.002]),
                            pos, np.eye(3).flatten(), rgba)
            scene.ngeom += 1
        return self.renderer.render().copy()

    def save(self, path: str | Path) -> Path:
        path = check_frame_path(path)
        if not self.frames:
            raise UserInputError("--record: no frame was rendered (the run ended before the first one)")
        return self._save_mp4(path) if path.suffix == ".mp4" else self._save_gif(path)

    def _save_mp4(self, path: Path) -> Path:
        import av

        fps = max(1, int(round(1.0 / self.dt_s)))
        height, width = self.frames[0].shape[:2]
        with atomic_path(path) as tmp:
            with av.open(str(tmp), mode="w", format="mp4") as container:
                stream = container.add_stream("libx264", rate=fps)
                stream.width, stream.height = width - width % 2, height - height % 2  # yuv420p: even sizes
                stream.pix_fmt = "yuv420p"
                for frame in self.frames:
                    image = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame[:stream.height, :stream.width, :3]),
                                                       format="rgb24")
                    container.mux(stream.encode(image))
                container.mux(stream.encode(None))
        return path

    def _save_gif(self, path: Path) -> Path:
        from PIL import Image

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
