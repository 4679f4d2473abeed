"""Settings of the transition feasibility check (validated like every project config)."""

from __future__ import annotations

from dataclasses import dataclass, field

from deepgait_warp.config import bounds
from deepgait_warp.robot.anymal_b import ANYMAL_B


@dataclass
class FeasibilityConfig:
    # "continuous" (default): wrench and kinematics at every Bézier control point of each piece, so
    # they hold at every instant; "discrete": at sampled instants only (faster, may accept motions
    # that leave the cone between samples). docs/feasibility.md, "Discrete or continuous by default".
    mode: str = field(default="continuous", metadata=bounds(choices=("discrete", "continuous")))
    # Discrete mode: instants per contact phase, both ends included (the switch is shared).
    samples_per_phase: int = field(default=3, metadata=bounds(2, 20))
    # Continuous mode: first decide every case in discrete mode at this density; a proven
    # discrete INFEASIBLE is final (a continuous-feasible motion passes every sample). 0: off.
    screen_samples_per_phase: int = field(default=3, metadata=bounds(0, 20))
    # ... only when at least this many cases are left for it: a screen call costs a few
    # milliseconds whatever its size, more than proxsuite's continuous LPs of a handful of cases
    # (the deployment's replans; docs/benchmarks.md, "Figures behind choices in the code").
    screen_min_cases: int = field(default=32, metadata=bounds(1, 1_000_000))
    num_generators: int = field(default=4, metadata=bounds(3, 16))
    mass_kg: float = field(default=ANYMAL_B.total_mass_kg, metadata=bounds(1.0, 500.0))
    # CoM = base origin + R_B · offset (base frame, m); the CoM velocity is taken as v_B.
    com_offset_base_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # Per-axis |c̈| bound in m/s²; 0 disables it.
    acc_bound_m_s2: float = field(default=0.0, metadata=bounds(0.0, 100.0))
    # Two-contact relaxation: |moment about the support line| allowed (N·m); 0 = exact.
    two_contact_slack_nm: float = field(default=1.5, metadata=bounds(0.0, 100.0))
    # Transitions shorter than this (t_S + t_E, s) are INFEASIBLE (no curve to fit).
    min_duration_s: float = field(default=1e-3, metadata=bounds(0.0, 1.0))
    # proxsuite's primal proximal parameter ρ. Its own default, 1e-6, lets a few weakly
    # infeasible LPs run for seconds (docs/feasibility.md, "On planner transitions ...").
    rho: float = field(default=1e-5, metadata=bounds(1e-12, 1.0))
    # Solver: absolute tolerance in scaled units (body weights), threads, and the cap on outer
    # iterations: past 50 the weakly infeasible LPs of noisy proposals only burn time (docs).
    eps_abs: float = field(default=1e-6, metadata=bounds(1e-12, 1e-2))
    max_iter: int = field(default=50, metadata=bounds(1, 100000))
    num_threads: int = field(default=2, metadata=bounds(1, 64))
    # "box": solve_no_gil with native box bounds on a thread pool (the faster path, solve.py);
    # "batchqp": BatchQP + solve_in_parallel, bounds as rows (see solve.py).
    solver: str = field(default="box", metadata=bounds(choices=("box", "batchqp")))
    # A SOLVED answer must reproduce the wrench to this residual (body weights) to count as FEASIBLE.
    verify_tol: float = field(default=1e-4, metadata=bounds(1e-12, 1.0))
    # An INFEASIBLE answer counts as proven when its Farkas margin (solve.farkas_margin) exceeds this.
    farkas_tol: float = field(default=1e-9, metadata=bounds(0.0, 1.0))
    # Unproven INFEASIBLE answers are solved again with objective ½ε|z|² (ε = this); 0: not re-solved.
    resolve_regularization: float = field(default=1e-2, metadata=bounds(0.0, 1.0))
    # Upper bound per generator weight, in body weights (no practical restriction).
    max_generator_weight: float = field(default=100.0, metadata=bounds(1.0, 1e6))
    # Certificate fast path (certify.py): try batched minimum-norm certificates first; a case is
    # FEASIBLE without an LP only if its certificate passes the same re-verification as a
    # proxsuite answer. Everything not certified goes to proxsuite. False: plain LP path.
    certificate_fast_path: bool = True
    # Apply the reach prefilter (hip-to-foot distance at the given base poses).
    check_reach: bool = True
