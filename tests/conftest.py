import os
import sys

# Tests import small helpers (toy environments) from this folder.
sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("MPLBACKEND", "Agg")
if sys.platform.startswith("linux"):
    # Offscreen rendering (deepgait run --record) as the CLI sets it, before anything imports MuJoCo.
    os.environ.setdefault("MUJOCO_GL", "egl")
