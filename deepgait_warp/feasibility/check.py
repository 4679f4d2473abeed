"""``check_transitions``: the public entry point of the feasibility check.

For N pairs (prev, nxt) of support phases it decides whether a CoM motion exists from
prev to nxt (see docs/feasibility.md for the formulation). Timing: the motion lasts
T = prev.t_switch + nxt.t_elapsed; the stance of prev holds for prev.t_switch, then the
stance of nxt for nxt.t_elapsed; at the switch instant the feet common to both must carry
the robot.

Cheap structural pre-filters answer INFEASIBLE without an LP:
  * prev or nxt has fewer than two stance feet (policy: a single point contact cannot
    carry a phase of finite duration with zero angular-momentum rate; not an LP verdict);
  * T < min_duration_s;
  * a stance foot farther than the leg reach from its hip at the given base pose (a rule
    the LP cannot express; documented in robot/reach.py);
  * kinematic rows that no free point satisfies (LPBlocks.kinematics_empty): the start CoM
    outside the old stance's box or the end CoM outside the new one's (rows with no
    dependence on x), an empty box, or the two stances' boxes for x disjoint; an exact
    INFEASIBLE of the same LP.

Then, with ``certificate_fast_path`` (default), certify.py tries batched minimum-norm
certificates on the LP's block form; a case is FEASIBLE without an LP only if its
certificate passes the rule a proxsuite answer must pass (solve.verify). Only the rest is
laid out as dense matrices and goes to proxsuite (solve_batch). A large batch runs as one
chunk per solver thread (``_run_chunks``), each chunk through all of these stages.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import torch

from deepgait_warp.errors import UserInputError
from deepgait_warp.feasibility import assembly
from deepgait_warp.feasibility.certify import CERTIFY_PASSES, certify
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.feasibility.solve import solve_batch
from deepgait_warp.phases import SupportPhase
from deepgait_warp.robot.reach import feet_within_reach
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, STATUS_NAMES


@dataclass
class FeasibilityResult:
    status: torch.Tensor  # (N,) int64: deepgait_warp.transition_status codes
    feasible: torch.Tensor  # (N,) bool
    com_control_point: torch.Tensor  # (N,3) world frame, m; NaN where not feasible
    # feasible / infeasible / solver_failed / prefiltered / total; certified: FEASIBLE by the fast path;
    # unproven_infeasible: INFEASIBLE answers of the solver that no Farkas certificate backs (solve.py)
    counts: dict = field(default_factory=dict)


def _prefilter(prev: SupportPhase, nxt: SupportPhase, cfg: FeasibilityConfig) -> torch.Tensor:
    """(N,) bool: True where the case is INFEASIBLE without an LP."""
    bad = (prev.num_contacts() < 2) | (nxt.num_contacts() < 2)
    bad |= (prev.t_switch + nxt.t_elapsed) < cfg.min_duration_s
    if cfg.check_reach:
        bad |= ~feet_within_reach(prev.base_rotation, prev.base_position, prev.feet, prev.contacts)
        bad |= ~feet_within_reach(nxt.base_rotation, nxt.base_position, nxt.feet, nxt.contacts)
    return bad


def check_transitions(prev: SupportPhase, nxt: SupportPhase, mu: float | torch.Tensor = 0.7,
                      config: FeasibilityConfig | None = None) -> FeasibilityResult:
    """Verdicts for N transitions prev[i] -> nxt[i]; ``mu`` a scalar or (N,) friction coefficient."""
    # Input checks included: with intra-op threads even they stall when another process holds a core.
    with _single_torch_thread():
        return _check(prev, nxt, mu, config or FeasibilityConfig())


_FLOAT_FIELDS = ("base_rotation", "base_position", "base_velocity", "feet", "t_elapsed", "t_switch")


def _check(prev: SupportPhase, nxt: SupportPhase, mu, cfg: FeasibilityConfig) -> FeasibilityResult:
    if len(prev) != len(nxt):
        raise ValueError(f"check_transitions: {len(prev)} prev phases but {len(nxt)} next phases")
    device = prev.base_position.device
    prev = prev.to("cpu", torch.float64)
    nxt = nxt.to("cpu", torch.float64)
    N = len(prev)
    mu_t = torch.as_tensor(mu, dtype=torch.float64).cpu().reshape(-1).expand(N).clone()
    if not bool(torch.isfinite(mu_t).all()) or bool((mu_t <= 0).any()):
        raise UserInputError("mu: expected positive finite friction coefficients")
    fields = [(which, name, getattr(ph, name)) for name in _FLOAT_FIELDS for which, ph in (("prev", prev), ("nxt", nxt))]
    if not bool(torch.isfinite(torch.cat([t.reshape(-1) for _, _, t in fields])).all()):  # one test; the culprit named after
        which, name, _ = next(f for f in fields if not bool(torch.isfinite(f[2]).all()))
        raise UserInputError(f"{which}.{name}: expected finite numbers, got NaN or inf")
    if bool(((prev.t_switch < 0) | (nxt.t_elapsed < 0)).any()):
        raise UserInputError("prev.t_switch / nxt.t_elapsed: negative duration; expected values >= 0 s")
    status = torch.full((N,), INFEASIBLE, dtype=torch.int64)
    point = torch.full((N, 3), float("nan"), dtype=torch.float64)
    counts = {"total": N, "prefiltered": 0, "screened": 0, "certified": 0, "unproven_infeasible": 0}
    if N:
        _run_chunks(prev, nxt, mu_t, cfg, status, point, counts)
    for code, name in STATUS_NAMES.items():
        counts[name.lower()] = int((status == code).sum())
    feasible = status == FEASIBLE
    point[~feasible] = float("nan")
    return FeasibilityResult(status.to(device), feasible.to(device), point.to(device), counts)


@contextlib.contextmanager
def _single_torch_thread():
    """Assembly runs many small tensor ops: torch's intra-op threads only add sync cost and
    fight the solver's threads (docs/benchmarks.md, "Figures behind choices in the code").
    Restored afterwards."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


# Cases per worker below which splitting the batch costs more than it saves.
CHUNK_MIN_CASES = 256


@functools.cache
def _workers(threads: int) -> ThreadPoolExecutor:
    """One team of chunk workers per size, kept for the process."""
    return ThreadPoolExecutor(threads, thread_name_prefix="feasibility")


def _run_chunks(prev, nxt, mu_t, cfg, status, point, counts) -> None:
    """``_run`` on ``cfg.num_threads`` contiguous chunks at once, each with one solver thread.

    torch's batched kernels and proxsuite's solves both release the GIL, and every case is
    decided on its own, so chunks give the verdicts of one pass while both stages use every
    core (torch's own intra-op threads only add sync cost on these small ops).
    """
    N = len(prev)
    chunks = min(cfg.num_threads, N // CHUNK_MIN_CASES)
    if chunks <= 1:
        _run(prev, nxt, mu_t, cfg, status, point, counts)
        return
    one_thread = dataclasses.replace(cfg, num_threads=1)
    bounds_ = [round(i * N / chunks) for i in range(chunks + 1)]
    parts = [slice(a, b) for a, b in zip(bounds_[:-1], bounds_[1:])]
    part_counts = [dict.fromkeys(counts, 0) for _ in parts]

    def run(i):
        sl = parts[i]
        with _single_torch_thread():
            _run(prev.select(sl), nxt.select(sl), mu_t[sl], one_thread, status[sl], point[sl], part_counts[i])

    list(_workers(chunks).map(run, range(chunks)))
    for part in part_counts:  # "total" and the verdict counts are set afterwards, from ``status``
        for key, value in part.items():
            if key != "total":
                counts[key] += value


def _run(prev, nxt, mu_t, cfg, status, point, counts) -> None:
    tr = assembly.make_transition(prev, nxt, mu_t, cfg)
    pre = _prefilter(prev, nxt, cfg)
    counts["prefiltered"] = int(pre.sum())
    todo = torch.nonzero(~pre).squeeze(-1)
    if not todo.numel():
        return
    blocks = assembly.build_blocks(tr.select(todo), cfg)
    empty = blocks.kinematics_empty()
    if bool(empty.any()):  # the kinematic rows alone have no solution: INFEASIBLE, proven
        counts["prefiltered"] += int(empty.sum())
        keep = torch.nonzero(~empty).squeeze(-1)
        todo, blocks = todo[keep], blocks.select(keep)
    # the certificate's later passes run after the continuous screen, which settles most of the
    # cases the first pass leaves (they are infeasible) with a smaller LP
    first, later = CERTIFY_PASSES[:1], CERTIFY_PASSES[1:]
    if cfg.certificate_fast_path:
        todo, blocks = _certify_stage(tr, todo, blocks, cfg, status, point, counts, first)
    if cfg.mode == "continuous" and cfg.screen_samples_per_phase > 0 and todo.numel() >= cfg.screen_min_cases:
        proven = _proven_infeasible_in_discrete(tr.select(todo), cfg)
        counts["screened"] = int(proven.sum())
        keep = torch.nonzero(~proven).squeeze(-1)
        todo, blocks = todo[keep], blocks.select(keep)
    if cfg.certificate_fast_path and later and todo.numel():
        todo, blocks = _certify_stage(tr, todo, blocks, cfg, status, point, counts, later)
    unproven = torch.zeros(len(prev), dtype=torch.bool)
    _lp_stage(tr, todo, blocks, cfg, status, point, unproven)
    counts["unproven_infeasible"] = int(unproven.sum())


def _proven_infeasible_in_discrete(tr: assembly.Transition, cfg: FeasibilityConfig) -> torch.Tensor:
    """(M,) bool: the cases of ``tr`` that the discrete LP at ``screen_samples_per_phase`` proves
    INFEASIBLE. Every continuous-feasible motion is discrete-feasible (the control points bound
    the curve at every instant, the samples included), so these verdicts are continuous mode's
    too, from a smaller LP. The curve's data (``tr``) do not depend on the mode."""
    screen_cfg = dataclasses.replace(cfg, mode="discrete", samples_per_phase=cfg.screen_samples_per_phase)
    m = len(tr.mu)
    status = torch.full((m,), INFEASIBLE, dtype=torch.int64)
    unproven = torch.zeros(m, dtype=torch.bool)
    point = torch.empty(m, 3, dtype=torch.float64)
    todo, blocks = torch.arange(m), assembly.build_blocks(tr, screen_cfg)
    if cfg.certificate_fast_path:  # one pass: what it leaves is mostly infeasible, the LP's to prove
        todo, blocks = _certify_stage(tr, todo, blocks, screen_cfg, status, point, {}, CERTIFY_PASSES[:1])
    _lp_stage(tr, todo, blocks, screen_cfg, status, point, unproven)
    return (status == INFEASIBLE) & ~unproven


def _certify_stage(tr, todo, blocks, cfg, status, point, counts, passes):
    """FEASIBLE by certificate (certify.py, from ``passes``) where one re-verifies; returns the
    cases left (indices into ``tr``) and their blocks."""
    ok, xc = certify(blocks, cfg.verify_tol, passes=passes)
    counts["certified"] = counts.get("certified", 0) + int(ok.sum())
    status[todo[ok]] = FEASIBLE
    point[todo[ok]] = xc[ok] + tr.origin[todo[ok]]
    rest = torch.nonzero(~ok).squeeze(-1)
    return todo[rest], blocks.select(rest)


def _lp_stage(tr, todo, blocks, cfg, status, point, unproven) -> None:
    """proxsuite's verdicts (solve.py) for the cases ``todo`` of ``tr`` (their LPs: ``blocks``);
    writes status, point (world frame) and the unproven-INFEASIBLE mask there."""
    if todo.numel():
        st, z, unproven_mask = solve_batch(blocks.dense(), cfg)
        status[todo] = torch.from_numpy(st)
        point[todo] = torch.from_numpy(z[:, :3]) + tr.origin[todo]
        unproven[todo] = torch.from_numpy(unproven_mask)
