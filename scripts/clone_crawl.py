#!/usr/bin/env python
"""Warm-start a planner actor by cloning a model-based crawl (behaviour cloning + DAgger), for PPO to refine.

    python scripts/clone_crawl.py --init CHECKPOINT.pt --out CLONED.pt [--teacher heightmap|search|search_deployed|search_nearest]
        [--sections stairs_up,stairs_down,bridge] [--keep usual,SECTION,...] [--envs 256] [--steps 120]
        [--epochs 30] [--dagger 0] [--seed 0] [--std 0.1] [--courses 0 [--course-waypoints spaced|landings] [--course-sections gaps,...] [--course-repeat 1]
        [--retries K [--retry-noise S] [--lookahead L [--lookahead-depth D]]]]

Teachers (planner/baselines.py, planner/search.py):

- ``heightmap``: the heightmap crawl, rolled out in the checkpoint's own env config (its
  decoding, so the crawl's actions mean to the actor what they meant to the env);
- ``search``: the LP-search crawl, which asks the transition LP before it commits and steps up
  to 0.55 m along x and ±0.2 m across (``search_env_config``; 0.45 and ±0.1 m before 25 Dec;
  the shipped checked clone records the ranges it was cloned with). The clone is written with that env config (its
  action decoding), so it is evaluated and trained in the decoding its teacher used;
- ``search_deployed``: the same search with the gait ``deepgait run --planner search_crawl``
  deploys in physics (``DEPLOYED_SEARCH_OPTIONS``: the HFE stance, a 0.2 m lead along the heading,
  turns of up to 0.25 rad a phase within 0.1 rad of the feet's heading), so the clone walks the
  gait that the planned-base controller carries;
- ``search_nearest``: the same search, but of the candidates it would take it labels the one
  nearest the actor's own action (``SearchCrawl.nearest_feasible``): the --init actor's in the
  first round, the clone's in the DAgger rounds. The search's choices are many-valued (which
  base move, which of several landings past a gap); a fit to its first choice averages them,
  a fit to the choice nearest the actor keeps the actor's own where the LP allows it.

The teacher is rolled out on crossings of the given sections and on the terrain's usual
episodes, recording (observation, teacher action) pairs; the actor's mean is fitted to the
actions (mean squared error on the clipped action vector; the contact logits regress to the
teacher's one-hot choice, so their argmax is the teacher's). ``--keep`` names sections (and
``usual``) where the --init actor labels instead, re-encoded into the teacher's decoding: the
clone keeps what it already does well there and learns the teacher where it does not. ``--dagger K`` then runs K rounds
of DAgger: the clone drives (its deterministic actions), the teacher labels the states the clone
reaches, the pairs are added and the actor refitted, so it learns to recover from its own
mistakes rather than only to follow the teacher's path. ``--courses N`` adds N whole courses per round (``planner/course.py``: from the
start region through waypoints to the goal region, each leg with its phase budget), driven like
the sections' episodes and labelled by the teacher at every phase of a course still under way: a
course asks for what a section episode does not, goals close beyond an obstacle (a waypoint on
the ledge past the next gap) and legs that begin where the last one ended. ``--course-sections`` keeps only the phases on the
named sections' stretches of the course (from their episodes' farthest start to their farthest
goal), where the teacher is the one to learn from; ``--course-repeat K`` counts each course pair K
times in the fit (a course leaves fewer pairs there than a section collection); with ``--retries``
(and the eval command's other retry options) the actor drives every round's courses with its
LP-checked retries (the first round's with the --init weights), as it is evaluated on them, so the
teacher labels the states it reaches that way. The observation normaliser is kept as
it is. The output is an actor-only checkpoint like a shipped policy: ``deepgait train planner
--init-from CLONED.pt`` starts PPO from it with a fresh critic and optimiser. Its action noise
(the Gaussian's standard deviation, one per action number) is set to ``--std``. Training seeds
only (``--seed`` + 1000 x collection + 100 x round): the evaluation seed 7 is never used here.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import time

import torch
from tensordict import TensorDict

from deepgait_warp.cli_types import int_at_least
from deepgait_warp.config import to_dict
from deepgait_warp.errors import UserInputError
from deepgait_warp.learning.checkpoint import build_actor, load_checkpoint, save_checkpoint
from deepgait_warp.learning.run_config import env_table_of
from deepgait_warp.planner.actions import decoding_differences_beyond_foot_steps, reencode_foot_steps
from deepgait_warp.planner.baselines import HeightmapCrawl
from deepgait_warp.planner.config import load_env_terrain
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.planner.commands import add_retry_arguments, check_retry_arguments, checked_policy, retry_settings
from deepgait_warp.planner.evaluate import env_config_for
from deepgait_warp.planner.search import DEPLOYED_SEARCH_OPTIONS, search_crawl_for, search_env_config
from deepgait_warp.planner.sections import select_sections, with_phase_budget
from deepgait_warp.planner.terrain_view import TerrainView

TEACHERS = ("heightmap", "search", "search_deployed", "search_nearest")
SEARCH_TEACHERS = ("search", "search_deployed", "search_nearest")


def teacher_env_config(teacher: str, cfg):
    """The env config the teacher's actions are decoded in (and the clone is written with)."""
    return search_env_config(cfg) if teacher in SEARCH_TEACHERS else cfg


class KeepActor:
    """The actor being cloned into, frozen as it was: labels in the teacher's decoding for the
    episodes where it keeps what it already does (``--keep``)."""

    def __init__(self, actor, actor_cfg, teacher_cfg):
        self.actor = copy.deepcopy(actor).eval()
        self.actor_cfg, self.teacher_cfg = actor_cfg, teacher_cfg

    def __call__(self, obs) -> torch.Tensor:
        return reencode_foot_steps(self.actor(obs), self.actor_cfg, self.teacher_cfg)


def make_teacher(teacher, env: PlannerEnv, prefer=None):
    """The labeller: ``teacher`` itself where it is callable, else the named crawl;
    ``search_nearest`` labels nearest ``prefer``'s actions."""
    cfg = env.cfg
    if callable(teacher):
        return teacher
    if teacher in SEARCH_TEACHERS:
        options = DEPLOYED_SEARCH_OPTIONS if teacher == "search_deployed" else {}
        search = search_crawl_for(cfg, env.max_episode_length, **options).bind(env)
        if teacher != "search_nearest":
            return search
        if prefer is None:
            raise ValueError("the search_nearest teacher needs an actor to label nearest")
        return lambda obs: search.nearest_feasible(obs, prefer(obs))
    return HeightmapCrawl(cfg.action, env.max_episode_length, cfg.episode.gap_depth_m)


@torch.no_grad()
def collect(cfg, view, section, steps: int, teacher, student=None, prefer=None) -> tuple[TensorDict, torch.Tensor, float]:
    """(observations, teacher actions, share of episodes ended at the goal (nan where none ended))
    over ``steps`` phases;
    ``teacher`` is one of TEACHERS or a callable labeller (``KeepActor``); the env follows the
    teacher, or ``student`` (DAgger) where one is given; ``prefer``: the actor ``search_nearest``
    labels nearest."""
    env = PlannerEnv(cfg, view=view, section=section)
    label = make_teacher(teacher, env, prefer)
    obs = env.get_observations()
    observations, actions = [], []
    ended = succeeded = 0
    for _ in range(steps):
        a = label(obs)
        observations.append(obs.clone())
        actions.append(a.clone())
        obs, _, dones, extras = env.step(a if student is None else student(obs))
        ended += int(dones.sum())
        succeeded += int(extras["episode"]["success"].sum())
    return torch.cat(observations), torch.cat(actions), succeeded / ended if ended else float("nan")


class CourseLabeller:
    """The policy ``run_courses`` drives: it labels each phase of the courses still under way with
    the teacher (bound to the course env) and acts as ``driver`` (the teacher itself where None).
    ``stretches`` ((axis, from_m, to_m), ...; None: the whole course): only phases whose base lies
    within one of them along its axis are kept."""

    def __init__(self, teacher, driver=None, prefer=None, stretches=None):
        self.teacher, self.driver, self.prefer, self.stretches = teacher, driver, prefer, stretches
        self.observations, self.actions = [], []
        self.active = None

    def bind(self, env):
        self.env = env
        self.label = make_teacher(self.teacher, env, self.prefer)
        bind = getattr(self.driver, "bind", None)
        if bind is not None:  # a driver with LP-checked retries plans against the same env
            bind(env)
        return self

    def on_phase(self, obs, active) -> None:
        self.active = active

    def __call__(self, obs) -> torch.Tensor:
        action = self.label(obs)
        keep = self.active.clone()
        if self.stretches is not None:
            position = self.env.phase.position
            within = torch.zeros_like(keep)
            for axis, lo, hi in self.stretches:
                within |= (position[:, axis] >= lo) & (position[:, axis] <= hi)
            keep &= within
        rows = keep.nonzero().flatten()
        self.observations.append(obs[rows].clone())
        self.actions.append(action[rows].clone())
        return action if self.driver is None else self.driver(obs)


def section_stretches(sections) -> list[tuple[int, float, float]]:
    """(axis, from_m, to_m) of each crossing of ``sections``: from its episodes' farthest start
    before the entry edge to their farthest goal past the exit edge."""
    return [(c.axis, *section.episode_span_m(c)) for section in sections for c in section.crossings]


@torch.no_grad()
def collect_courses(cfg, view, courses: int, teacher, student=None, prefer=None,
                    waypoint_mode: str = "spaced", stretches=None) -> tuple[TensorDict, torch.Tensor, float]:
    """(observations, teacher actions, share of courses completed) over ``courses`` whole courses
    of ``cfg``'s terrain, driven by ``student`` (the teacher where None); ``stretches``: only the
    phases there are labelled (``CourseLabeller``)."""
    from deepgait_warp.planner.course import run_courses

    course_cfg = dataclasses.replace(cfg, num_envs=courses, episode=dataclasses.replace(
        cfg.episode, start_region="start", goal_region=""))
    labeller = CourseLabeller(teacher, student, prefer, stretches)
    result = run_courses(labeller, course_cfg, view=view, waypoint_mode=waypoint_mode, on_phase=labeller.on_phase)
    return torch.cat(labeller.observations), torch.cat(labeller.actions), result["completed_rate"]


def fit(actor, obs, target, epochs: int, t0: float, label: str) -> None:
    actor.train()
    optimiser = torch.optim.Adam(actor.parameters(), lr=1e-3)
    n = len(target)
    for epoch in range(epochs):
        order = torch.randperm(n)
        total = 0.0
        for start in range(0, n, 1024):
            idx = order[start:start + 1024]
            loss = ((actor(obs[idx]) - target[idx]) ** 2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(idx)
        if epoch == 0 or epoch + 1 == epochs or (epoch + 1) % 10 == 0:
            print(f"{label} epoch {epoch + 1}/{epochs}: loss {total / n:.4f} ({time.perf_counter() - t0:.0f} s)", flush=True)
    actor.eval()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--init", required=True, help="planner checkpoint whose actor (architecture, normaliser, env config) is cloned into")
    parser.add_argument("--out", required=True, help="the actor-only checkpoint to write (.pt)")
    parser.add_argument("--teacher", default="heightmap", help=f"one of {', '.join(TEACHERS)} (default heightmap)")
    parser.add_argument("--sections", default="stairs_up,stairs_down,bridge",
                        help="sections whose crossings are collected, comma-separated (a name twice: twice the data)")
    parser.add_argument("--keep", default="",
                        help="sections (and 'usual' for the terrain's usual episodes) labelled by the --init actor "
                             "itself rather than the teacher, so the clone keeps what it does there (default none)")
    parser.add_argument("--envs", type=int_at_least(1), default=256)
    parser.add_argument("--steps", type=int_at_least(1), default=120)
    parser.add_argument("--epochs", type=int_at_least(1), default=30)
    parser.add_argument("--dagger", type=int_at_least(0), default=0, help="DAgger rounds after the first fit (default 0)")
    parser.add_argument("--seed", type=int_at_least(0), default=0)
    parser.add_argument("--std", type=float, default=0.1, help="action noise of the cloned actor for PPO (default 0.1)")
    parser.add_argument("--courses", type=int_at_least(0), default=0,
                        help="whole courses per round, labelled by the teacher (course terrains only; default 0)")
    parser.add_argument("--course-waypoints", default="spaced",
                        help="with --courses: the courses' waypoints, spaced or landings (planner/course.py)")
    parser.add_argument("--course-repeat", type=int_at_least(1), default=1,
                        help="with --courses: each course pair counts this many times in the fit (default 1)")
    add_retry_arguments(parser, "with --courses: the actor drives every round's courses")
    parser.add_argument("--course-sections", default="",
                        help="with --courses: label only the phases on these sections' stretches of the course "
                             "(comma-separated; default: the whole course)")
    args = parser.parse_args()
    if args.seed == 7:
        parser.error("--seed: 7 is the held-out evaluation seed; expected another")
    if args.teacher not in TEACHERS:
        parser.error(f"--teacher: {args.teacher!r} is not allowed; expected one of {', '.join(TEACHERS)}")
    if not args.std > 0.0:
        parser.error(f"--std: {args.std:g} is not allowed; expected a positive standard deviation")
    if not args.out.endswith(".pt"):
        parser.error(f"--out: {args.out!r} must end in .pt")
    try:
        if args.courses:
            from deepgait_warp.planner.course import WAYPOINT_MODES

            if args.course_waypoints not in WAYPOINT_MODES:
                raise UserInputError(f"--course-waypoints: {args.course_waypoints!r} is not allowed; expected one of "
                                     f"{', '.join(WAYPOINT_MODES)}")
        state = load_checkpoint(args.init)
        if state["meta"].get("kind") != "planner":
            raise UserInputError(f"--init: {args.init!r} is a {state['meta'].get('kind')!r} checkpoint; expected a planner one")
        section_names = [s.strip() for s in args.sections.split(",") if s.strip()]
        terrain = load_env_terrain(env_config_for(state["meta"], env_table_of(state["meta"], "planner")["terrain"], 1, 0))
        for name in section_names:
            select_sections(terrain, name)
        course_section_names = [s.strip() for s in args.course_sections.split(",") if s.strip()]
        if (course_section_names or args.course_repeat != 1 or args.retries) and not args.courses:
            raise UserInputError("--course-sections/--course-repeat/--retries: only with --courses")
        check_retry_arguments(args)
        course_stretches = (section_stretches([c for name in course_section_names for c in select_sections(terrain, name)])
                            if course_section_names else None)
        keep = {s.strip() for s in args.keep.split(",") if s.strip()}
        for name in keep - {"usual"}:
            if name not in section_names:
                raise UserInputError(f"--keep: {name!r} is not one of --sections ({args.sections}) or 'usual'")
        meta = state["meta"]
        terrain_name = env_table_of(meta, "planner")["terrain"]
        if args.courses:
            from deepgait_warp.planner.course import course_axis

            try:
                course_axis(terrain_name)
            except UserInputError as exc:  # the eval command's flag is --course, this script's --courses
                raise UserInputError(str(exc).replace("--course:", "--courses:", 1)) from None
        own = env_config_for(meta, terrain_name, args.envs, args.seed)
        base = teacher_env_config(args.teacher, own)
        differing = decoding_differences_beyond_foot_steps(own.action, base.action)
        if keep and differing:
            raise UserInputError(f"--keep: {args.init!r} decodes {', '.join(differing)} otherwise than the "
                                 f"{args.teacher} crawl, so its actions cannot label for it; expected no --keep")
        if args.teacher == "search_nearest" and differing:
            raise UserInputError(f"--teacher: {args.init!r} decodes {', '.join(differing)} otherwise than the "
                                 f"search, so search_nearest cannot label nearest its actions; expected --teacher search")
    except UserInputError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    torch.manual_seed(args.seed)
    t0 = time.perf_counter()
    terrain = load_env_terrain(base)
    view = TerrainView(terrain, device=base.device)
    episodes = [(None, base)]
    for name in section_names:
        for section in select_sections(terrain, name):
            episodes.append((section, with_phase_budget(base, section)))

    actor = build_actor(meta)
    actor.load_state_dict(state["actor_state_dict"])
    actor.eval()
    # the --init actor as it is, in the teacher's decoding: labels for --keep, and in the first
    # round the actions search_nearest labels nearest
    init_actor = KeepActor(actor, own.action, base.action) if keep or args.teacher == "search_nearest" else None
    obs_parts, target_parts = [], []
    for round_index in range(args.dagger + 1):
        student = None if round_index == 0 else actor
        for index, (section, cfg) in enumerate(episodes):
            # each collection draws its own episodes (a section named twice is twice the data, not a copy)
            seed = args.seed + 1000 * index + 100 * round_index
            name = section.name if section else "usual"
            labeller = init_actor if name in keep else args.teacher
            prefer = (student if student is not None else init_actor) if args.teacher == "search_nearest" else None
            obs, target, esr = collect(dataclasses.replace(cfg, seed=seed), view, section, args.steps, labeller, student, prefer)
            obs_parts.append(obs)
            target_parts.append(target.clamp(-1.0, 1.0))
            driver = "labeller" if student is None else "clone"
            ended = "no episode ended" if math.isnan(esr) else f"{100 * esr:.1f} % of ended episodes at the goal"
            print(f"round {round_index}: {name} episodes labelled by {'--init' if name in keep else args.teacher}: "
                  f"{len(target)} pairs, {driver} drove, {ended} ({time.perf_counter() - t0:.0f} s)", flush=True)
        if args.courses:
            prefer = (student if student is not None else init_actor) if args.teacher == "search_nearest" else None
            course_seed = args.seed + 1000 * len(episodes) + 100 * round_index
            # with retries the actor drives every round's courses as it is evaluated, the first
            # round's included (the --init weights then): the states a checked clone reaches
            driver = checked_policy(args, actor) if args.retries else student
            obs, target, done = collect_courses(dataclasses.replace(base, seed=course_seed), view, args.courses,
                                                args.teacher, driver, prefer, args.course_waypoints,
                                                course_stretches)
            obs_parts.extend([obs] * args.course_repeat)
            target_parts.extend([target.clamp(-1.0, 1.0)] * args.course_repeat)
            where = f" on {args.course_sections}" if course_stretches else ""
            print(f"round {round_index}: {args.courses} courses ({args.course_waypoints}) labelled by {args.teacher}{where}: "
                  f"{len(target)} pairs, {'clone with retries' if args.retries else 'labeller' if student is None else 'clone'} "
                  f"drove, {100 * done:.1f} % "
                  f"completed ({time.perf_counter() - t0:.0f} s)", flush=True)
        fit(actor, torch.cat(obs_parts), torch.cat(target_parts), args.epochs, t0, f"round {round_index}")
    n = sum(len(t) for t in target_parts)
    with torch.no_grad():
        log_std = dict(actor.named_parameters())["distribution.log_std_param"]
        log_std.fill_(float(torch.log(torch.tensor(args.std))))
    cloned_meta = dict(meta, cloned_from=f"{args.teacher} crawl", clone_sections=args.sections, clone_seed=args.seed,
                       clone_std=args.std, clone_pairs=n, clone_dagger_rounds=args.dagger, clone_keep=args.keep, clone_courses=args.courses,
                       clone_course_waypoints=args.course_waypoints if args.courses else None,
                       clone_course_sections=args.course_sections, clone_course_repeat=args.course_repeat,
                       clone_course_driver_retries=retry_settings(args), init_from=str(args.init))
    settings = dict(meta.get("env_config") or {})
    planner_table = dict(env_table_of(meta, "planner"), action=to_dict(base.action))
    cloned_meta["env_config"] = dict(settings, planner=planner_table) if isinstance(settings.get("planner"), dict) else planner_table
    save_checkpoint(args.out, {"actor_state_dict": actor.state_dict(), "meta": cloned_meta,
                               "iteration": state.get("iteration")})
    print(f"wrote {args.out}: {n} pairs, {args.dagger} DAgger rounds, {args.epochs} epochs per fit, "
          f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
