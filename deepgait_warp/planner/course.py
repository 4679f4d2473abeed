"""Whole courses: from a terrain's start region to its goal region through successive waypoints.

A course terrain (one with a ``course_axis`` in ``planner.config.TERRAIN_DEFAULTS``: Temple-Ascent)
is walked along its axis from a standing start in its ``start`` region to its ``goal`` region.
The start faces along the axis within the episodes' attitude bounds (``CourseSampler``: the
heading training draws around the direction to its goal), not towards a random nearby goal.
Each robot's waypoints are the standing poses (``Terrain.sample_standing_poses``) nearest to
evenly spaced points (at most ``spacing_m`` apart) from its start along the axis, on the start's
line across it (moved into the lateral span of a section narrower than the course, the bridge,
from one leg before it to past it), so every waypoint is a place the robot can stand; the last one lies at the middle of the goal region. ``spacing_m``
(1.5 m) lies within the goal distances the planners train on (1-2 m); where no pose stands near
a point (Temple-Ascent's gap field has none between its gaps) the nearest one may lie up to
~0.9 m off it, so two waypoints can be up to ~2.4 m apart there. With ``--waypoints landings``
only the poses on the landings qualify: a course is then the chain of its section crossings, each
leg from one landing across a section to the next, as a section episode crosses it. A pose
nearest to two consecutive points is one waypoint.

Each leg (start or waypoint to the next waypoint) has the sections' phase budget for its length
(``planner.sections.phases_for_walk``: the training episodes' phases per metre, at least
``episode.max_phases``; a robot may start a leg up to the success radius short of its waypoint
and must come within it of the next): 50 phases where waypoints lie 1.5 m apart, about 80 where
the gap field's lie 2.4 m apart. The env's own episodes stay ``episode.max_phases`` long, so the
policy observes the phase counter it was trained with: a robot still within its leg's budget when
its episode would time out goes on towards the same waypoint with a fresh episode. Reaching a
waypoint (within the success radius) hands the robot the next, with no reset
(``PlannerEnv.continue_from``). A course
fails at its first refused proposal or exhausted budget. Where it failed is named by the next
section not yet crossed: the first section (``planner.sections.course_sections``) whose exit edge
lies ahead of the base, so a robot that stops on the landing before the gaps failed "at the
gaps"; beyond the last exit it is the goal landing (``GOAL_LANDING``).
"""

from __future__ import annotations

import functools
import time

import numpy as np
import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.planner.config import TERRAIN_DEFAULTS, PlannerEnvConfig
from deepgait_warp.planner.episodes import EpisodeSampler
from deepgait_warp.planner.state import PhaseBatch
from deepgait_warp.transition_status import INFEASIBLE, SOLVER_FAILED

DEFAULT_SPACING_M = 1.5
# How a failed course ended: its last proposal refused (proven), the solver failing, or its
# waypoint's phase budget spent.
ENDINGS = ("infeasible", "solver failed", "time out")
GOAL_LANDING = "goal landing"
# Candidate standing poses searched for the waypoints.
POOL_SIZE = 8192
POOL_SEED_OFFSET = 104_729


def course_axis(terrain_name: str) -> int:
    """0 (x) or 1 (y): the axis the terrain's course runs along; a terrain without one is refused."""
    axis = TERRAIN_DEFAULTS.get(terrain_name, {}).get("episode", {}).get("course_axis", "")
    if axis not in ("x", "y"):
        courses = [name for name, d in TERRAIN_DEFAULTS.items() if d.get("episode", {}).get("course_axis")]
        raise UserInputError(f"--course: {terrain_name!r} has no course (start region to goal region); "
                             f"expected one of {', '.join(courses)}")
    return "xy".index(axis)


def _region_centre_m(view, region: str, axis: int) -> float:
    rects = view.regions.get(region)
    if not rects:
        raise UserInputError(f"--course: the terrain has no {region!r} region")
    lo = min(min(r[axis], r[axis + 2]) for r in rects)
    hi = max(max(r[axis], r[axis + 2]) for r in rects)
    return 0.5 * (lo + hi)


WAYPOINT_MODES = ("spaced", "landings")


def course_waypoints(view, starts: torch.Tensor, axis: int, spacing_m: float, seed: int,
                     mode: str = "spaced") -> tuple[torch.Tensor, torch.Tensor]:
    """(waypoints (N,W,3) as (x, y, ground z), count (N,)) for starts (N,3): standing poses nearest to
    evenly spaced points (at most ``spacing_m`` apart) from each start to the goal region's middle,
    along ``axis``; with ``mode`` "landings" only poses on the landings (a course as a chain of
    section crossings). A pose nearest to two consecutive points is one waypoint; a robot's
    ``count`` waypoints come first, the last of them repeated after."""
    from deepgait_warp.planner.sections import LANDING_REGIONS

    if mode not in WAYPOINT_MODES:
        raise UserInputError(f"--waypoints: {mode!r} is not allowed; expected one of {', '.join(WAYPOINT_MODES)}")
    end = _region_centre_m(view, "goal", axis)
    rng = np.random.default_rng(seed + POOL_SEED_OFFSET)
    pool = torch.as_tensor(view.standing_poses(rng, POOL_SIZE)[0], dtype=torch.float32)  # (P,3)
    if mode == "landings":
        on = torch.zeros(len(pool), dtype=torch.bool)
        for name in LANDING_REGIONS:
            for x0, y0, x1, y1 in view.regions.get(name, ()):
                on |= ((pool[:, 0] >= min(x0, x1)) & (pool[:, 0] <= max(x0, x1))
                       & (pool[:, 1] >= min(y0, y1)) & (pool[:, 1] <= max(y0, y1)))
        pool = pool[on]
    start_along = starts[:, axis].float()  # (N,)
    # one count of points for every course (the longest needs it), so each robot's points are evenly
    # spaced from its own start, at most spacing_m apart
    points = max(1, int(np.ceil(float((end - start_along).max()) / spacing_m)))
    fraction = torch.arange(1, points + 1, dtype=torch.float32) / points  # (W,)
    targets = starts[:, None, :2].float().repeat(1, points, 1)
    targets[..., axis] = start_along[:, None] + (end - start_along)[:, None] * fraction
    _align_with_narrow_sections(targets, view.terrain, axis, spacing_m)
    nearest = torch.cdist(targets.reshape(-1, 2), pool[:, :2]).argmin(1).reshape(starts.shape[0], points)
    # drop a pose repeated by the next point, keep the order: the kept ones first, the last one after
    new = torch.ones_like(nearest, dtype=torch.bool)
    new[:, 1:] = nearest[:, 1:] != nearest[:, :-1]
    count = new.sum(1)
    packed = nearest.gather(1, torch.argsort((~new).long(), dim=1, stable=True))  # kept ones first, in order
    kept = torch.arange(points)[None, :] < count[:, None]
    packed = torch.where(kept, packed, nearest[:, -1:].expand_as(nearest))
    return pool[packed], count


def _align_with_narrow_sections(targets: torch.Tensor, terrain, axis: int, spacing_m: float) -> None:
    """Moves target points (N,W,2) across the course into each crossing's ``episode_lateral_m``
    from one spacing before its episodes' span (``Section.episode_span_m``) to its end: a section
    narrower than the course (Temple-Ascent's bridge) is walked onto along its middle, as its
    section episodes start, not from a line beside it. Points over another section stay where they
    are."""
    from deepgait_warp.planner.sections import course_sections

    across = 1 - axis
    along = targets[..., axis].clone()
    crossings = [(section, c) for section in course_sections(terrain, "xy"[axis]) for c in section.crossings
                 if c.axis == axis]
    for section, c in crossings:
        lo, hi = section.episode_span_m(c)
        if c.direction > 0:
            lo -= spacing_m
        else:
            hi += spacing_m
        near = (along >= lo) & (along <= hi)
        for _, other in crossings:  # points over another section keep their line
            if other is not c:
                near &= ~((along >= min(other.entry_m, other.exit_m)) & (along <= max(other.entry_m, other.exit_m)))
        side_lo, side_hi = c.episode_lateral_m
        targets[..., across] = torch.where(near, targets[..., across].clamp(side_lo, side_hi), targets[..., across])


class CourseSampler(EpisodeSampler):
    """Starts from the start-region pool whose heading goal lies ``spacing_m`` further along the
    course axis, so the start faces along the course (within the episode's attitude bounds); the
    course then replaces that goal by its first waypoint."""

    def __init__(self, view, cfg, action_cfg, seed: int, device="cpu", stand_check=None, *, axis: int,
                 spacing_m: float):
        self.axis = axis
        self.spacing_m = spacing_m
        super().__init__(view, cfg, action_cfg, seed, device, stand_check)

    def pick_starts_and_goals(self, n: int):
        start = self.start_pool[torch.randint(len(self.start_pool), (n,), generator=self.gen)]
        ahead = start.clone()
        ahead[:, self.axis] += self.spacing_m
        return start, ahead


def failure_section(sections, along_m: float, axis: int) -> str:
    """The name of the next section not yet crossed at ``along_m`` on the course axis."""
    ahead = [(max(c.entry_m, c.exit_m), s.name) for s in sections for c in s.crossings
             if c.axis == axis and max(c.entry_m, c.exit_m) > along_m]
    return min(ahead)[1] if ahead else GOAL_LANDING


@torch.no_grad()
def run_courses(policy, cfg: PlannerEnvConfig, spacing_m: float = DEFAULT_SPACING_M, view=None,
                waypoint_mode: str = "spaced", on_phase=None) -> dict:
    """``cfg.num_envs`` courses of ``policy`` (deterministic actions) from the start region; returns
    the share completed, the failures per section and per ending, and each course's record.
    ``on_phase(obs, active)``, where given, sees every phase's observations before the policy acts,
    with the mask of the courses still under way (a cloning script records their labels)."""
    from deepgait_warp.planner.env import PlannerEnv
    from deepgait_warp.planner.evaluate import bind_policy
    from deepgait_warp.planner.sections import course_sections, phases_for_walk

    if not 0.2 <= spacing_m <= 5.0:
        raise UserInputError(f"--spacing: {spacing_m} m is out of range; expected 0.2 to 5 m between waypoints")
    axis = course_axis(cfg.terrain)
    t0 = time.perf_counter()
    env = PlannerEnv(cfg, view=view, sampler_factory=functools.partial(CourseSampler, axis=axis, spacing_m=spacing_m))
    bind_policy(policy, env)
    sections = course_sections(env.view.terrain, "xy"[axis])
    n = env.num_envs
    waypoints, count = course_waypoints(env.view, env.phase.position.cpu(), axis, spacing_m, cfg.seed, waypoint_mode)
    waypoints, count = waypoints.to(env.device), count.to(env.device)
    num_waypoints = waypoints.shape[1]
    ep = cfg.episode
    legs_m = torch.cat([env.phase.position[:, None, :2].cpu(), waypoints[..., :2].cpu()], 1).diff(dim=1).norm(dim=-1)
    leg_budget = phases_for_walk(legs_m, ep.max_phases, ep.goal_distance_range_m, ep.success_radius_m)  # (N,W)
    leg_phases = torch.zeros(n, dtype=torch.long)  # phases on the current leg
    reached_count = torch.zeros(n, dtype=torch.long, device=env.device)
    env.continue_from(torch.arange(n, device=env.device), None, waypoints[:, 0])
    active = torch.ones(n, dtype=torch.bool, device=env.device)
    completed = torch.zeros_like(active)
    ended_by = torch.full((n,), -1, dtype=torch.long)  # index into ENDINGS; -1: not failed
    fail_along = torch.full((n,), float("nan"))
    end_xy = torch.full((n, 2), float("nan"))          # base where a failed course ended (m)
    end_to_waypoint = torch.full((n,), float("nan"))   # its distance to the waypoint it was heading for (m)
    phases = torch.zeros(n, dtype=torch.long)
    obs = env.get_observations()
    course_index = torch.arange(n)
    for _ in range(int(leg_budget.sum(1).max()) + 1):
        if not bool(active.any()):
            break
        # an episode about to time out within its leg's budget goes on towards the same waypoint
        leg = reached_count.cpu().clamp(max=num_waypoints - 1)
        renew = (active.cpu() & (env.episode_length_buf.cpu() >= env.max_episode_length - 1)
                 & (leg_phases + 1 < leg_budget[course_index, leg])).nonzero().flatten()
        if renew.numel():
            env.continue_from(renew.to(env.device), None, waypoints[renew.to(env.device), reached_count[renew.to(env.device)]])
            obs = env.get_observations()
        before = env.phase.position[:, axis].clone()
        before_xy = env.phase.position[:, :2].clone()
        if on_phase is not None:
            on_phase(obs, active)
        obs, _, dones, _ = env.step(policy(obs))
        info = env.last_info
        phases += active.long().cpu()
        leg_phases += active.long().cpu()
        reached = info["reached"] & active
        failed = dones.bool() & ~info["reached"] & active
        status = info["status"].cpu()
        code = torch.where(status == INFEASIBLE, 0, torch.where(status == SOLVER_FAILED, 1, 2))
        failed_cpu = failed.cpu()
        ended_by[failed_cpu] = code[failed_cpu]
        fail_along[failed_cpu] = before.cpu()[failed_cpu]
        if bool(failed_cpu.any()):
            lost = failed.nonzero().flatten()
            end_xy[lost.cpu()] = before_xy[lost].cpu()
            heading_for = waypoints[lost, reached_count[lost].clamp(max=num_waypoints - 1), :2]
            end_to_waypoint[lost.cpu()] = (before_xy[lost] - heading_for).norm(dim=1).cpu()
        active &= ~failed
        reached_count += reached.long()
        leg_phases[reached.cpu()] = 0
        finished = reached & (reached_count >= count)
        completed |= finished
        active &= ~finished
        going_on = (reached & ~finished).nonzero().flatten()
        if going_on.numel():
            proposal = info["proposal"]
            rows = PhaseBatch(**{k: v[going_on] for k, v in proposal.__dict__.items()})
            env.continue_from(going_on, rows, waypoints[going_on, reached_count[going_on]])
            obs = env.get_observations()
    where = [None if completed[i] else failure_section(sections, float(fail_along[i]), axis) for i in range(n)]
    names = [s.name for s in sorted(sections, key=lambda s: min(min(c.entry_m, c.exit_m) for c in s.crossings))]
    failures = {name: where.count(name) for name in names + [GOAL_LANDING]}
    endings = {name: int((ended_by == k).sum()) for k, name in enumerate(ENDINGS) if bool((ended_by == k).any())}
    return {
        "terrain": cfg.terrain, "terrain_seed": cfg.terrain_seed, "terrain_file": cfg.terrain_file,
        "seed": cfg.seed, "courses": n,
        "waypoints": num_waypoints, "mean_waypoints": float(count.float().mean()), "waypoint_mode": waypoint_mode,
        "spacing_m": spacing_m, "phase_budget_per_leg_min": int(leg_budget.min()),
        "phase_budget_per_leg_max": int(leg_budget.max()),
        "completed_rate": float(completed.float().mean()),
        "failures_by_section": failures, "endings": endings,
        "mean_waypoints_reached": float(reached_count.float().mean()),
        "mean_phases": float(phases.float().mean()),
        "mean_phases_completed": (float(phases[completed.cpu()].float().mean()) if bool(completed.any()) else None),
        "records": [{"completed": bool(completed[i]), "waypoints_reached": int(reached_count[i]),
                     "ending": None if ended_by[i] < 0 else ENDINGS[int(ended_by[i])], "section": where[i],
                     "end_xy_m": None if completed[i] else [round(float(v), 3) for v in end_xy[i]],
                     "end_to_waypoint_m": None if completed[i] else round(float(end_to_waypoint[i]), 3),
                     "phases": int(phases[i])} for i in range(n)],
        "wall_s": time.perf_counter() - t0,
    }


def format_course_report(result: dict, policy_path) -> str:
    from deepgait_warp.planner.evaluate import terrain_label

    lines = [f"planner courses on {terrain_label(result)}, seed {result['seed']}: "
             f"{result['courses']} courses, {result['mean_waypoints']:.1f} waypoints ({result['waypoint_mode']}, "
             f"points {result['spacing_m']} m apart), "
             f"{result['phase_budget_per_leg_min']}-{result['phase_budget_per_leg_max']} phases per leg "
             f"(the sections' phases per metre); policy {policy_path}",
             f"completed: {100 * result['completed_rate']:.1f} %  (waypoints reached per course: "
             f"{result['mean_waypoints_reached']:.1f} of {result['mean_waypoints']:.1f})",
             "failures by section (the next section not yet crossed):"]
    for name, count in result["failures_by_section"].items():
        lines.append(f"  {name:<16} {count:>5}  ({100 * count / max(result['courses'], 1):.1f} %)")
    lines.append("endings of the failed courses: " + (", ".join(f"{k} {v}" for k, v in result["endings"].items())
                                                      or "none"))
    checked = result.get("with_retries")
    if checked is not None:
        worst = max(checked["failures_by_section"].items(), key=lambda kv: kv[1])
        ahead = "" if checked.get("lookahead") is None else f", lookahead {checked['lookahead']} x {checked['lookahead_depth']}"
        lines.append(f"policy with {checked['retries']} LP-checked retries{ahead}: completed "
                     f"{100 * checked['completed_rate']:5.1f} %, waypoints reached {checked['mean_waypoints_reached']:.1f}, "
                     f"most failures at {worst[0]} ({worst[1]})")
    for name, base in result.get("baselines", {}).items():
        worst = max(base["failures_by_section"].items(), key=lambda kv: kv[1])
        lines.append(f"baseline {name:<16} completed {100 * base['completed_rate']:5.1f} %, waypoints reached "
                     f"{base['mean_waypoints_reached']:.1f}, most failures at {worst[0]} ({worst[1]})")
    return "\n".join(lines)


def plot_course_failures(result: dict, out) -> None:
    """Bar chart: courses completed and failed per section, written atomically to ``out`` (.png);
    with ``result["with_retries"]`` the checked policy's bars beside the policy's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from deepgait_warp.io_utils import atomic_path

    runs = [("policy", result)]
    if result.get("with_retries") is not None:
        from deepgait_warp.planner.checked import CHECKED_NAME

        runs.append((CHECKED_NAME, result["with_retries"]))
    names = list(result["failures_by_section"]) + ["completed"]
    x = np.arange(len(names))
    width = 0.8 / len(runs)
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for k, (label, run) in enumerate(runs):
        counts = list(run["failures_by_section"].values()) + [round(run["completed_rate"] * run["courses"])]
        colours = ["tab:red" if k == 0 else "tab:orange"] * (len(names) - 1) + ["tab:green" if k == 0 else "tab:olive"]
        offset = (k - (len(runs) - 1) / 2) * width
        ax.bar(x + offset, counts, width, color=colours, label=label)
        for i, c in enumerate(counts):
            ax.text(i + offset, c, str(c), ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, names)
    ax.set_ylabel("courses")
    done = ", ".join(f"{label} {100 * run['completed_rate']:.0f} %" for label, run in runs)
    ax.set_title(f"{result['terrain']}: where {result['courses']} courses end (completed: {done})")
    if len(runs) > 1:
        ax.legend(fontsize=8)
    ax.tick_params(axis="x", labelrotation=20)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
