"""``deepgait record``: a gait controller's rollout on a terrain, written as a USD stage or a video.

    deepgait record --terrain temple_ascent --seconds 4 --out runs/rec/temple.usd
    deepgait record --terrain temple_ascent --seconds 4 --out runs/rec/temple.mp4 [--robots 2]
                    [--controller policy|zero|model_based] [--policy FILE] [--num-envs 4] [--fps 30]
                    [--region stairs] [--seed 0] [--device cpu|cuda]

The physics is the Newton backend, whatever the file: a ``.usd`` stage is written by Newton's
``ViewerUSD`` from the simulated ``newton.State`` (every robot, the terrain, the plan's target
footholds as points: green where the foot should be in contact, orange where it swings to), so it
opens in any USD viewer with its timeline; ``.mp4`` and ``.gif`` are MuJoCo's offscreen renders
(EGL, no display) of the first ``--robots`` robots side by side, camera following each
(``controller/video.py: FrameRecorder``). ``.usd`` needs usd-core and ``.mp4`` needs PyAV: the
``record`` extra (``pip install -e ".[record]"``); ``.gif`` needs nothing.

The plans are the controller env's own (cyclic plans of its default preset); the controller is
the shipped policy unless ``--controller`` or ``--policy`` say otherwise.
"""

from __future__ import annotations

import contextlib
import io
import os
import time
from pathlib import Path

import numpy as np
import torch

from deepgait_warp.cli_types import int_at_least
from deepgait_warp.errors import UserInputError
from deepgait_warp.controller.video import FOOTHOLD_MARK_DROP_M

USD_FORMATS = (".usd", ".usda", ".usdc")
_IN_CONTACT_RGB, _SWING_TARGET_RGB = (0.1, 0.8, 0.2), (1.0, 0.5, 0.0)


class UsdRecorder:
    """Every robot of a Newton-backed env, one USD time sample per ``1 / fps`` s of simulated time.

    The stage is written to a temporary file beside ``path`` and renamed onto it by ``save``;
    ``abort`` removes it, so a failed or interrupted rollout leaves nothing behind."""

    def __init__(self, rollout, path: Path, fps: float):
        from newton.viewer import ViewerUSD

        backend = rollout.env.physics.sim.backend
        if not hasattr(backend, "state") or not hasattr(backend, "model"):
            raise UserInputError(f"--out: a USD stage is written from Newton's state; backend {backend.name!r} has none")
        self.rollout, self.backend, self.path = rollout, backend, Path(path)
        self.dt_s, self._next_s = 1.0 / fps, 0.0
        self.frames: list[float] = []  # the simulated time of each written frame, s
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # USD creates the layer file itself (its format from the suffix): only a free name is needed.
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp{self.path.suffix}")
        try:
            self.viewer = ViewerUSD(str(self._tmp), fps=int(round(fps)), up_axis="Z", num_frames=None)
        except ImportError:
            raise UserInputError("--out: writing .usd needs usd-core, the 'record' extra (pip install -e "
                                 "'.[record]'); .gif needs nothing") from None
        self.viewer.set_model(backend.model)

    def capture(self) -> None:
        import warp as wp

        if self.rollout.clock_s + 1e-9 < self._next_s:
            return
        self._next_s += self.dt_s
        env = self.rollout.env
        _, targets, contacts, _ = env.plan.query(env.time_s)
        points = targets.reshape(-1, 3).detach().cpu().numpy().astype(np.float32)
        points[:, 2] -= FOOTHOLD_MARK_DROP_M
        colors = np.where(contacts.reshape(-1, 1).cpu().numpy(), _IN_CONTACT_RGB, _SWING_TARGET_RGB).astype(np.float32)
        self.viewer.begin_frame(self.rollout.clock_s)
        self.viewer.log_state(self.backend.state)
        self.viewer.log_points("plan_footholds", wp.array(points, dtype=wp.vec3), 0.03,
                               wp.array(colors, dtype=wp.vec3))
        self.viewer.end_frame()
        self.frames.append(self.rollout.clock_s)

    def save(self, path=None) -> Path:
        if not self.frames:
            raise UserInputError("--out: no frame was recorded")
        with contextlib.redirect_stdout(io.StringIO()):  # ViewerUSD prints the temporary file's name
            self.viewer.close()
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        self._tmp.unlink(missing_ok=True)


class _Rollout:
    """What the recorders read: the env and the seconds simulated since the start."""

    def __init__(self, env):
        self.env, self.num_envs, self.clock_s = env, env.num_envs, 0.0


def record(terrain: str, out: Path, seconds: float, controller: str = "policy", policy: str | None = None,
           num_envs: int = 4, robots: int = 2, fps: float = 30.0, region: str | None = None, seed: int = 0,
           device: str = "cpu") -> dict:
    """Run the rollout and write ``out``; a summary of what was written."""
    import dataclasses

    from deepgait_warp.controller.commands import _controller
    from deepgait_warp.controller.config import default_config
    from deepgait_warp.controller.env import ControllerEnv
    from deepgait_warp.controller.video import FrameRecorder

    cfg = default_config(terrain, num_envs=num_envs, sim={"backend": "newton", "device": device})
    if region is not None:
        cfg = dataclasses.replace(cfg, spawn_region=region)
    act, label = _controller(controller, policy)
    env = ControllerEnv(cfg, seed=seed)
    act = act.for_env(env) if hasattr(act, "for_env") else act
    rollout = _Rollout(env)
    if out.suffix in USD_FORMATS:
        recorder = UsdRecorder(rollout, out, fps)
    else:
        recorder = FrameRecorder(rollout, robots=tuple(range(min(robots, num_envs))), fps=fps,
                                 max_seconds=seconds + 1.0)
    steps = int(round(seconds / env.dt))
    t0 = time.perf_counter()
    try:
        with torch.inference_mode():
            obs = env.get_observations()
            recorder.capture()
            for _ in range(steps):
                actions = torch.zeros(env.num_envs, env.num_actions, device=env.device) if act is None else act(obs)
                obs, _, _, _ = env.step(actions)
                rollout.clock_s += env.dt
                recorder.capture()
        wall = time.perf_counter() - t0
        recorder.save(out)
    except BaseException:
        getattr(recorder, "abort", lambda: None)()
        raise
    frames = len(recorder.frames)
    return {"out": str(out), "terrain": terrain, "controller": label, "robots": num_envs, "seconds": steps * env.dt,
            "frames": frames, "backend": env.physics.sim.backend.name, "wall_s": wall,
            "bytes": out.stat().st_size}


def _cmd_record(args) -> int:
    from deepgait_warp.controller.commands import _check_region, _check_terrain
    from deepgait_warp.controller.video import FRAME_FORMATS, check_frame_path

    _check_terrain(args.terrain)
    out = Path(args.out)
    if out.suffix not in USD_FORMATS + FRAME_FORMATS:
        raise UserInputError(f"--out: {args.out!r} must end in one of {', '.join(USD_FORMATS + FRAME_FORMATS)}")
    if out.suffix in FRAME_FORMATS:
        check_frame_path(out, "--out")
    elif not _has_usd():
        raise UserInputError("--out: writing .usd needs usd-core, the 'record' extra (pip install -e '.[record]')")
    if out.is_dir():
        raise UserInputError(f"--out: {args.out!r} is a folder; expected a file")
    if not (args.seconds > 0 and args.seconds <= 120):
        raise UserInputError(f"--seconds: {args.seconds!r} is out of range; expected 0 < seconds <= 120")
    if not 1 <= args.fps <= 120:
        raise UserInputError(f"--fps: {args.fps!r} is out of range; expected 1 to 120")
    if args.policy is not None and args.controller != "policy":
        raise UserInputError(f"--policy: not allowed with --controller {args.controller}; expected --controller policy")
    region = _check_region(args.terrain, args.region) if args.region else None
    if args.device == "cuda" and not torch.cuda.is_available():
        raise UserInputError("--device: 'cuda' is not available on this machine; expected 'cpu'")
    out_info = record(args.terrain, out, args.seconds, args.controller, args.policy, args.num_envs, args.robots,
                      args.fps, region, args.seed, args.device)
    print(f"record: {out_info['frames']} frames of {out_info['robots']} robots on {out_info['terrain']} "
          f"({out_info['controller']}, backend {out_info['backend']}, {out_info['seconds']:.2f} s simulated, "
          f"{out_info['wall_s']:.1f} s wall) -> {out_info['out']} ({out_info['bytes'] / 1e6:.1f} MB)")
    return 0


def _has_usd() -> bool:
    try:
        import pxr  # noqa: F401
    except ImportError:
        return False
    return True


def register(subparsers) -> None:
    from deepgait_warp.controller.evaluate import CONTROLLERS

    p = subparsers.add_parser("record", help="a controller rollout on the Newton backend, as a USD stage or a video")
    p.add_argument("--terrain", required=True, help="terrain scenario name")
    p.add_argument("--out", required=True, metavar="FILE.usd|FILE.mp4|FILE.gif", help="what to write")
    p.add_argument("--seconds", type=float, required=True, help="simulated seconds")
    p.add_argument("--controller", default="policy", choices=CONTROLLERS, help="what tracks the plans (default policy)")
    p.add_argument("--policy", default=None, help="controller .pt/.onnx (default: the shipped one)")
    p.add_argument("--num-envs", type=int_at_least(1), default=4, help="simulated robots (default 4)")
    p.add_argument("--robots", type=int_at_least(1), default=2, help="robots shown in a video (default 2)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per simulated second (default 30)")
    p.add_argument("--region", default=None, help="robots spawn in this named region of the terrain")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (default 0)")
    p.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="simulation device (default cpu)")
    p.set_defaults(func=_cmd_record)
