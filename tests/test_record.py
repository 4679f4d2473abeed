"""``deepgait record``: a controller rollout on the Newton backend as a GIF, an mp4 and a USD stage.

The mp4 and USD writers need the ``record`` extra (PyAV, usd-core). Without it their tests skip;
CI installs the extra and runs them with ``DEEPGAIT_REQUIRE_RECORD=1``, which turns a skip into a
failure.
"""

import os

import numpy as np
import pytest

from deepgait_warp.cli import main


def _require(module: str):
    try:
        return __import__(module)
    except ImportError:
        if os.environ.get("DEEPGAIT_REQUIRE_RECORD") == "1":
            raise
        pytest.skip(f"{module} (the record extra) is not installed")


def _record(tmp_path, name, *extra):
    out = tmp_path / name
    code = main(["record", "--terrain", "temple_ascent", "--region", "stairs", "--seconds", "0.4", "--fps", "10",
                 "--num-envs", "2", "--controller", "model_based", "--out", str(out), *extra])
    return code, out


def test_record_gif_shows_the_robots_moving(tmp_path, capsys):
    from PIL import Image

    code, out = _record(tmp_path, "rollout.gif")
    assert code == 0 and "backend newton" in capsys.readouterr().out
    frames = []
    with Image.open(out) as gif:
        for k in range(gif.n_frames):
            gif.seek(k)
            frames.append(np.asarray(gif.convert("RGB"), dtype=np.float32))
    assert len(frames) == 5  # t = 0, 0.1, ..., 0.4 s
    assert frames[0].shape == (240, 640, 3)  # two robots side by side
    assert np.abs(frames[-1] - frames[0]).mean() > 0.5  # something moved
    assert not list(tmp_path.glob(".*tmp*"))


def test_record_mp4(tmp_path):
    av = _require("av")
    code, out = _record(tmp_path, "rollout.mp4", "--robots", "1")
    assert code == 0
    with av.open(str(out)) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 5 and frames[0].shape == (240, 320, 3)
    assert frames[0].std() > 5.0  # a picture, not a blank frame


def test_record_usd_stage(tmp_path):
    _require("pxr.Usd")
    pxr = _require("pxr.UsdGeom")
    code, out = _record(tmp_path, "rollout.usd")
    assert code == 0
    stage = pxr.Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == 10 and stage.GetEndTimeCode() >= 4
    prims = [p for p in stage.Traverse()]
    moving = [p for p in prims if p.IsA(pxr.UsdGeom.Xformable)
              and any(a.GetNumTimeSamples() > 1 for a in p.GetAttributes())]
    assert len(prims) > 20 and moving, "the robots' bodies carry a pose per frame"
    assert any("plan_footholds" in str(p.GetPath()) for p in prims)
    assert not list(tmp_path.glob(".*tmp*"))


@pytest.mark.parametrize("args, message", [
    (["--out", "x.avi"], "must end in one of"),
    (["--out", "x.gif", "--seconds", "0"], "--seconds"),
    (["--out", "x.gif", "--terrain", "moon"], "--terrain"),
    (["--out", "x.gif", "--controller", "zero", "--policy", "p.onnx"], "--policy"),
])
def test_record_bad_input(tmp_path, capsys, args, message):
    base = {"--terrain": "flat_world", "--seconds": "1"}
    argv = ["record"]
    for i in range(0, len(args), 2):
        base[args[i]] = args[i + 1]
    for key, value in base.items():
        argv += [key, str(tmp_path / value) if key == "--out" else value]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name", ["rollout.usd", "rollout.gif"])
def test_an_interrupted_recording_leaves_no_file(tmp_path, monkeypatch, name):
    if name.endswith(".usd"):
        _require("pxr.Usd")
    from deepgait_warp.controller.env import ControllerEnv

    step, calls = ControllerEnv.step, []

    def interrupted_step(self, actions):
        calls.append(1)
        if len(calls) == 5:
            raise KeyboardInterrupt
        return step(self, actions)

    monkeypatch.setattr(ControllerEnv, "step", interrupted_step)
    code, out = _record(tmp_path, name)
    assert code == 130 and len(calls) == 5
    assert not list(tmp_path.iterdir())


def test_terrain_boxes_are_coloured_by_the_height_of_their_tops():
    import mujoco

    from deepgait_warp.controller.video import shade_terrain
    from deepgait_warp.robot.model import make_robot_mjcf

    # three treads one 12 cm riser apart and a second box at the first tread's height
    boxes = np.array([[0.0, 0.0, 0.06, 0.15, 1.0, 0.06], [0.3, 0.0, 0.12, 0.15, 1.0, 0.12],
                      [0.6, 0.0, 0.18, 0.15, 1.0, 0.18], [0.0, 2.0, 0.06, 0.15, 1.0, 0.06]])
    model = mujoco.MjModel.from_xml_string(make_robot_mjcf(terrain_boxes=boxes, ground_plane=True))
    before = model.geom_rgba.copy()
    shade_terrain(model)
    tread = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"tbox{i}") for i in range(4)]
    rgba = model.geom_rgba[tread]
    assert np.allclose(rgba[0], rgba[3]), "one level, one colour"
    step_contrast = np.linalg.norm(np.diff(rgba[:3, :3], axis=0), axis=1)
    assert (step_contrast > 0.1).all(), f"treads one riser apart look alike: {step_contrast}"
    others = np.setdiff1d(np.arange(model.ngeom), tread)
    assert np.array_equal(model.geom_rgba[others], before[others]), "robot and ground plane keep their colours"
