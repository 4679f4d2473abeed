"""``deepgait plot plan``: one planner episode drawn top-down on the terrain elevation, with a
side view below.

Top: footholds per foot (one colour per leg, numbered by the phase in which the foot touched
down), the base path (one marker per phase; its shape and colour name the contact configuration:
white circle all four feet, a triangle in a leg's colour that leg swinging), start and goal (with
the success radius). Below: the same episode seen from the side, along the line from start to
goal: the ground's profile on that line, the base height per phase and every foothold's height
(on stairs: whether the base climbs with the flight and the feet land on the treads).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from deepgait_warp.io_utils import atomic_path
from deepgait_warp.planner.actions import CONTACT_NAMES
from deepgait_warp.planner.config import PlannerEnvConfig
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, SOLVER_FAILED

LEG_COLOURS = {"LF": "tab:red", "RF": "tab:blue", "LH": "tab:orange", "RH": "tab:green"}
LEGS = tuple(LEG_COLOURS)
# Base markers per contact configuration: all four feet, or which foot (feet) swing.
CONFIG_STYLES = {"4": ("o", "white"), "-LF": ("v", "tab:red"), "-RF": ("v", "tab:blue"),
                 "-LH": ("^", "tab:orange"), "-RH": ("^", "tab:green"),
                 "-LF-RH": ("D", "tab:purple"), "-RF-LH": ("D", "tab:brown")}


@torch.no_grad()
def rollout_episode(policy, cfg: PlannerEnvConfig, env=None) -> dict:
    """Run env 0's first episode; returns phases (list of dicts), goal, outcome."""
    from deepgait_warp.planner.env import PlannerEnv

    from deepgait_warp.planner.evaluate import bind_policy

    env = env or PlannerEnv(cfg)
    bind_policy(policy, env)
    goal = env.goal[0].clone()

    def snap(phase, idx=0, config="4", landing=None):
        return {"position": phase.position[idx].clone().numpy(), "feet": phase.feet[idx].clone().numpy(),
                "contacts": phase.contacts[idx].clone().numpy(), "config": config,
                "landing": np.zeros(4, bool) if landing is None else landing}

    phases = [snap(env.phase)]
    obs = env.get_observations()
    outcome = "time-out"
    for _ in range(env.max_episode_length + 1):
        obs, _, dones, _ = env.step(policy(obs))
        info = env.last_info
        status = int(info["status"][0])
        if status == FEASIBLE:
            phases.append(snap(info["proposal"], 0, CONTACT_NAMES[int(info["config_index"][0])],
                               info["landing"][0].numpy()))
        if bool(dones[0]):
            outcome = ("success" if bool(info["reached"][0]) else
                       "infeasible" if status == INFEASIBLE else "solver failure" if status == SOLVER_FAILED else "time-out")
            break
    return {"phases": phases, "goal": goal.numpy(), "outcome": outcome, "view": env.view}


def draw_plan(run: dict, out_path: str | Path, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    phases, goal, view = run["phases"], run["goal"], run["view"]
    base = np.array([p["position"] for p in phases])
    feet = np.array([p["feet"] for p in phases])
    pts = np.concatenate([base[:, :2], feet[..., :2].reshape(-1, 2), goal[None, :2]])
    lo, hi = pts.min(0) - 1.0, pts.max(0) + 1.0
    res = 0.02
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], res), np.arange(lo[1], hi[1], res), indexing="xy")
    z = view.height_at(torch.as_tensor(np.c_[gx.ravel(), gy.ravel()], dtype=torch.float32)).numpy().reshape(gx.shape)

    top_h = 8 * (hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-6) + 0.8
    fig, (ax, side) = plt.subplots(2, 1, figsize=(8, top_h + 2.6), dpi=110,
                                   gridspec_kw={"height_ratios": [top_h, 2.6]})
    im = ax.imshow(z, origin="lower", extent=(lo[0], hi[0], lo[1], hi[1]), cmap="gray", interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.035, label="terrain height (m)")
    ax.plot(base[:, 0], base[:, 1], "-", color="purple", lw=1.0, label="base path")
    # One marker per phase at the base position, its style naming the contact configuration.
    configs = [p["config"] for p in phases]
    for name in dict.fromkeys(configs):
        idx = [i for i, c in enumerate(configs) if c == name]
        style = CONFIG_STYLES.get(name, ("x", "black"))
        label = "phase: all 4 feet" if name == "4" else f"phase: swing {name.strip('-').replace('-', '+')}"
        ax.scatter(base[idx, 0], base[idx, 1], s=22, marker=style[0], color=style[1], edgecolor="k",
                   linewidths=0.3, zorder=3, label=label)
    for k, leg in enumerate(LEGS):
        c = LEG_COLOURS[leg]
        first = feet[0, k]
        ax.scatter(first[0], first[1], s=30, marker="s", facecolor="none", edgecolor=c)
        xs = [first[:2]]
        for i, p in enumerate(phases[1:], start=1):
            if p["landing"][k]:
                xs.append(p["feet"][k, :2])
                ax.annotate(str(i), p["feet"][k, :2], fontsize=6, color=c, xytext=(2, -7), textcoords="offset points")
        xs = np.array(xs)
        ax.plot(xs[:, 0], xs[:, 1], "o-", color=c, ms=4, lw=0.8, label=f"{leg} footholds")
    ax.scatter(*base[0, :2], s=120, marker="*", color="lime", edgecolor="k", zorder=4, label="start")
    ax.scatter(*goal[:2], s=160, marker="*", color="gold", edgecolor="k", zorder=4, label="goal")
    ax.add_patch(plt.Circle(goal[:2], 0.5, fill=False, ls="--", color="gold"))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"planner episode: {len(phases) - 1} phases, {run['outcome']}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", framealpha=0.8)
    _draw_side_view(side, phases, base, feet, goal, view)
    fig.tight_layout()
    out_path = Path(out_path)
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
    return out_path


def _draw_side_view(ax, phases, base, feet, goal, view) -> None:
    """Heights along the line from the start to the goal (distance s along it, m)."""
    start = base[0, :2]
    line = goal[:2] - start
    length = max(float(np.linalg.norm(line)), 1e-6)
    u = line / length
    along = lambda xy: (xy - start) @ u  # noqa: E731
    s = np.linspace(-0.5, length + 0.5, 400)
    ground = view.height_at(torch.as_tensor(start + s[:, None] * u, dtype=torch.float32)).numpy()
    ax.fill_between(s, ground, ground.min() - 0.1, color="0.8", step="mid", label="ground on the start-goal line")
    ax.plot(along(base[:, :2]), base[:, 2], "-o", color="purple", ms=2.5, lw=1.0, label="base")
    for k, leg in enumerate(LEGS):
        landed = [p["feet"][k] for p in phases[1:] if p["landing"][k]]
        pts = np.array([feet[0, k], *landed])
        ax.scatter(along(pts[:, :2]), pts[:, 2], s=10, color=LEG_COLOURS[leg], zorder=3, label=f"{leg} footholds")
    ax.set_xlabel("distance along the start-goal line (m)")
    ax.set_ylabel("z (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=6, loc="upper left", ncol=3, framealpha=0.8)
