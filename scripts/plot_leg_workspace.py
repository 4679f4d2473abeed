"""Draw the LF leg's sampled workspace, the reach ball fitted to it and the LP's box.

    python scripts/plot_leg_workspace.py [--out docs/images/leg_workspace.png] [--samples 20000]

Two views of the contact points of ``robot.reach.sample_leg_workspace`` in the base frame:
top-down (points within 2 cm of the nominal stance height) and side-on (points within
2 cm of the ball centre's y). Drawn over them: the ball's cross-section, the region of the
feet that the LP's CoM box admits for a CoM at the base origin (the box mirrored through the
origin: foot = CoM − offset), and the default-stance foot.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from deepgait_warp.cli_types import int_at_least  # noqa: E402
from deepgait_warp.io_utils import atomic_path  # noqa: E402
from deepgait_warp.robot.kinematics import nominal_stance_height_m  # noqa: E402
from deepgait_warp.robot.reach import (DEFAULT_REACH, WorkspaceSampling, default_stance_feet_base_m,  # noqa: E402
                                       sample_leg_workspace, workspace_centres_base_m)

LF = 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/images/leg_workspace.png")
    parser.add_argument("--samples", type=int_at_least(1000), default=200_000)
    args = parser.parse_args()

    feet = sample_leg_workspace(WorkspaceSampling(samples=args.samples))[:, LF].numpy()
    centre = workspace_centres_base_m()[LF].numpy()
    stance = default_stance_feet_base_m()[LF].numpy()
    lo, hi = (b[LF].numpy() for b in DEFAULT_REACH.com_box_rel_foot())
    radius = DEFAULT_REACH.radius_m
    height = nominal_stance_height_m()

    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5.5))
    band = abs(feet[:, 2] + height) < 0.02
    top.scatter(feet[band, 0], feet[band, 1], s=1, c="0.6", label=f"sampled contact points, z = −{height:.2f} ± 0.02 m")
    r_top = math.sqrt(radius ** 2 - height ** 2)
    top.add_patch(Circle(centre[:2], r_top, fill=False, color="tab:blue", lw=2, label="reach ball at that height"))
    top.add_patch(Rectangle((-hi[0], -hi[1]), hi[0] - lo[0], hi[1] - lo[1], fill=False, color="tab:red", lw=2,
                            label="feet the LP's CoM box admits"))
    top.plot(*stance[:2], "k*", ms=14, label="default-stance foot")
    top.plot(*centre[:2], "b+", ms=12, label="ball centre (HFE x, HAA y)")
    top.set(xlabel="x, base frame (m)", ylabel="y (m)", title="LF leg, top-down at the nominal stance height",
            aspect="equal")
    top.legend(loc="lower left", fontsize=8)

    band = abs(feet[:, 1] - centre[1]) < 0.02
    side.scatter(feet[band, 0], feet[band, 2], s=1, c="0.6", label="sampled contact points near the ball's y")
    side.add_patch(Circle((centre[0], centre[2]), radius, fill=False, color="tab:blue", lw=2,
                          label=f"reach ball, r = {radius:.3f} m"))
    side.add_patch(Rectangle((-hi[0], -hi[2]), hi[0] - lo[0], hi[2] - lo[2], fill=False, color="tab:red", lw=2,
                             label="feet the LP's CoM box admits"))
    side.plot(stance[0], stance[2], "k*", ms=14, label="default-stance foot")
    side.set(xlabel="x, base frame (m)", ylabel="z (m)", title="LF leg, side-on", aspect="equal", ylim=(-0.7, 0.1))
    side.legend(loc="upper right", fontsize=8)

    fig.tight_layout()
    out = Path(args.out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
