"""Verdict codes of a support-phase transition check, shared by the feasibility LP
(``feasibility/``), the planner's quasi-static stand-in and everything that reads their
answers (planner rewards, evaluation, plots, plan export).

Integers, so that batched verdicts are plain int64 tensors / arrays.
"""

FEASIBLE = 0  # a CoM motion exists between the two phases
INFEASIBLE = 1  # none exists (LP primal infeasible, or a structural pre-filter said so)
SOLVER_FAILED = 2  # the solver gave no verdict (iteration limit, numerical trouble): neither of the above

STATUS_NAMES = {FEASIBLE: "FEASIBLE", INFEASIBLE: "INFEASIBLE", SOLVER_FAILED: "SOLVER_FAILED"}
