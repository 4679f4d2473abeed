"""Support-phase transition feasibility: a CROC-style LP solved with proxsuite.

Public API::

    from deepgait_warp.feasibility import check_transitions, FeasibilityConfig
    result = check_transitions(prev, nxt, mu=0.7)   # prev, nxt: SupportPhase (N)
    result.status      # (N,) FEASIBLE / INFEASIBLE / SOLVER_FAILED (deepgait_warp.transition_status)
    result.feasible    # (N,) bool
    result.com_control_point  # (N,3) world frame, NaN where not feasible
    result.counts      # dict

See docs/feasibility.md.
"""

from deepgait_warp.feasibility.check import FeasibilityResult, check_transitions
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.transition_status import FEASIBLE, INFEASIBLE, SOLVER_FAILED, STATUS_NAMES

__all__ = ["check_transitions", "FeasibilityConfig", "FeasibilityResult", "FEASIBLE", "INFEASIBLE",
           "SOLVER_FAILED", "STATUS_NAMES"]
