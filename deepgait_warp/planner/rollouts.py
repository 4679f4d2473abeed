"""Planner rollouts written to a file of phase sequences: a plan source for the gait controller.

The controller sees phase plans, never the planner (paper Sec. III; no simulator on this side),
so the two meet through a file. ``rollout_phases`` runs E planner episodes side by side (one
first episode per environment, deterministic actions) and records, per episode, the accepted
support phases starting with the initial one; ``export_plan_library`` writes them as a ``.npz``
file that ``deepgait_warp.controller.plan_library`` reads with numpy/torch only.

File format: ``deepgait_warp.plan_file`` (the schema both sides import); P = max_phases + 1
phase slots here.

Kept episodes: those with at least ``min_phases`` valid phases (default 5: the initial stance
plus four accepted transitions, about one crawl cycle). Episodes that ended in an infeasible
proposal are kept too when long enough: every phase recorded before the rejected proposal was
accepted by the transition check; the controller holds the last one as a stance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.io_utils import atomic_path
from deepgait_warp.plan_file import VERSION as PLAN_FILE_VERSION
from deepgait_warp.planner.config import PlannerEnvConfig
from deepgait_warp.frames import wrap_angle
from deepgait_warp.transition_status import FEASIBLE

DEFAULT_MIN_PHASES = 5
# The PhaseBatch fields recorded per phase slot (axis 1 of each array ``rollout_phases`` returns).
PHASE_FIELDS = ("feet", "contacts", "t_elapsed", "t_switch", "position", "euler")


@torch.no_grad()
def rollout_phases(policy, cfg: PlannerEnvConfig, env=None) -> dict[str, torch.Tensor]:
    """Run each of the env's ``cfg.num_envs`` environments for its first episode, batched.

    Returns feet (E,P,4,3), contacts (E,P,4), t_elapsed/t_switch (E,P), the base's position and
    euler (E,P,3), num_phases (E,), start_pose (E,3) and reached (E,), P = max_phases + 1, slots
    past ``num_phases`` padded with the last valid phase."""
    from deepgait_warp.planner.env import PlannerEnv

    env = env or PlannerEnv(cfg)
    e, p = env.num_envs, env.max_episode_length + 1
    first = env.phase.clone()
    # One slot per phase; slot 0 is the initial phase, later slots are filled as proposals are accepted.
    buf = {name: getattr(first, name).unsqueeze(1).repeat(1, p, *([1] * (getattr(first, name).dim() - 1)))
           for name in PHASE_FIELDS}
    count = torch.ones(e, dtype=torch.long, device=env.device)
    active = torch.ones(e, dtype=torch.bool, device=env.device)
    reached = torch.zeros(e, dtype=torch.bool, device=env.device)
    obs = env.get_observations()
    for _ in range(env.max_episode_length + 1):
        obs, _, dones, _ = env.step(policy(obs))
        info = env.last_info
        rows = (active & (info["status"] == FEASIBLE)).nonzero().flatten()
        if rows.numel():
            slot = count[rows]
            for name, dst in buf.items():
                dst[rows, slot] = getattr(info["proposal"], name)[rows]
            count[rows] += 1
        reached |= active & info["reached"]
        # The env resets finished rows at once; what they do afterwards belongs to a second episode.
        active &= ~dones.bool()
        if not active.any():
            break
    # Pad every episode with its last valid phase (the slots were filled in order).
    src = torch.minimum(torch.arange(p, device=env.device).unsqueeze(0), (count - 1).unsqueeze(1))  # (E, P)
    out = {}
    for name, x in buf.items():
        idx = src.view(e, p, *([1] * (x.dim() - 2))).expand_as(x)
        out[name] = torch.gather(x, 1, idx)
    out["num_phases"] = count
    out["start_pose"] = torch.cat([first.position[:, :2], wrap_angle(first.yaw).unsqueeze(1)], 1)
    out["reached"] = reached
    return out


def rollout_sections(policy, cfg: PlannerEnvConfig, section_choice: str) -> dict[str, torch.Tensor]:
    """``rollout_phases`` over crossings of the terrain's sections (``section_choice``: a section
    name or "all"): ``cfg.num_envs`` episodes shared out among them, each section with its phase
    budget (``planner.sections``); one set of arrays, P the longest budget + 1."""
    import dataclasses

    from deepgait_warp.planner.config import load_env_terrain
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.sections import phase_budget, select_sections
    from deepgait_warp.planner.terrain_view import TerrainView

    terrain = load_env_terrain(cfg)
    sections = select_sections(terrain, section_choice)
    if cfg.num_envs < len(sections):
        raise UserInputError(f"--episodes: {cfg.num_envs} is too few for {len(sections)} sections; expected at least "
                             f"one episode per section")
    view = TerrainView(terrain, device=cfg.device)
    share = -(-cfg.num_envs // len(sections))
    runs = []
    for i, section in enumerate(sections):
        ep = cfg.episode
        budget = phase_budget(section, ep.max_phases, ep.goal_distance_range_m, ep.success_radius_m)
        count = min(share, cfg.num_envs - i * share)
        if count <= 0:
            break
        sub = dataclasses.replace(cfg, num_envs=count, seed=cfg.seed + i,
                                  episode=dataclasses.replace(ep, max_phases=budget))
        runs.append(rollout_phases(policy, sub, PlannerEnv(sub, view=view, section=section)))
    p = max(r["feet"].shape[1] for r in runs)

    def padded(name: str, x: torch.Tensor) -> torch.Tensor:   # shorter budgets repeat their last slot
        if name not in PHASE_FIELDS or x.shape[1] == p:
            return x
        return torch.cat([x, x[:, -1:].expand(x.shape[0], p - x.shape[1], *x.shape[2:])], 1)

    return {name: torch.cat([padded(name, r[name]) for r in runs], 0) for name in runs[0]}


def export_plan_library(policy, cfg: PlannerEnvConfig, out_path: str | Path, policy_path: str | Path = "",
                        min_phases: int = DEFAULT_MIN_PHASES, section: str | None = None) -> dict:
    """Roll out ``cfg.num_envs`` episodes (with ``section``: crossings of that section, or of every
    section with "all"), keep those with >= ``min_phases`` phases, write the file (format in the
    module doc). Returns a summary: episodes, kept, mean_phases, reached."""
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".npz":
        raise UserInputError(f"--out: {str(out_path)!r} must end in .npz")
    if min_phases < 1:
        raise UserInputError(f"--min-phases: {min_phases} is out of range; expected an integer >= 1")
    run = rollout_phases(policy, cfg) if section is None else rollout_sections(policy, cfg, section)
    keep = (run["num_phases"] >= min_phases).cpu()
    kept = int(keep.sum())
    if kept == 0:
        longest = int(run["num_phases"].max())
        raise UserInputError(f"--min-phases: no episode of {cfg.num_envs} reached {min_phases} phases "
                             f"(longest: {longest}); expected more --episodes or a lower --min-phases")
    np_ = lambda x, dtype: x.cpu()[keep].numpy().astype(dtype)  # noqa: E731
    data = {
        "footholds": np_(run["feet"], np.float32),
        "contacts": np_(run["contacts"], bool),
        "t_elapsed": np_(run["t_elapsed"], np.float32),
        "t_switch": np_(run["t_switch"], np.float32),
        "num_phases": np_(run["num_phases"], np.int64),
        "start_pose": np_(run["start_pose"], np.float32),
        "reached": np_(run["reached"], bool),
        "base_position": np_(run["position"], np.float32),
        "base_euler": np_(run["euler"], np.float32),
        "terrain": np.array(cfg.terrain),
        "terrain_seed": np.array(cfg.terrain_seed, dtype=np.int64),
        "seed": np.array(cfg.seed, dtype=np.int64),
        "policy": np.array(str(policy_path)),
        "version": np.array(PLAN_FILE_VERSION, dtype=np.int64),
    }
    with atomic_path(out_path) as tmp, open(tmp, "wb") as f:  # a file object: np.savez adds no suffix
        np.savez_compressed(f, **data)
    return {"path": str(out_path), "terrain": cfg.terrain, "section": section, "episodes": cfg.num_envs, "kept": kept,
            "mean_phases": float(data["num_phases"].mean()), "reached": int(data["reached"].sum()),
            "min_phases": min_phases}


def format_summary(s: dict) -> str:
    section = s.get("section")
    where = (s["terrain"] if section is None else
             f"{s['terrain']} ({'crossings of every section' if section == 'all' else 'crossings of ' + section})")
    return (f"wrote {s['path']}: {s['kept']} of {s['episodes']} episodes on {where} kept "
            f"(>= {s['min_phases']} phases), {s['mean_phases']:.1f} phases on average, "
            f"{s['reached']} reached the goal")
