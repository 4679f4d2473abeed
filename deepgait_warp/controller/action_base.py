"""What a controller policy's actions move (``ControllerEnvConfig.action_base``), defined once.

- ``default_stance``: q* = q_default + action_scale * clip(a) (the paper's policy);
- ``model_based``: q* = the model-based controller's targets + action_scale * clip(a), its desired
  base from the plan's support points (``model_based.py``): a residual policy;
- ``planned_base``: the same over the model-based controller that follows the planner's base
  poses (``planned_base.py``), the controller deployed under the planner: plans must come with
  base poses (plan files from ``deepgait plans export``).
"""

from __future__ import annotations

ACTION_BASES = ("default_stance", "model_based", "planned_base")
RESIDUAL_BASES = ACTION_BASES[1:]


def make_base_controller(name: str):
    """An unbound controller whose joint targets a residual over ``name`` adds to (None for
    ``default_stance``)."""
    if name == "default_stance":
        return None
    if name == "model_based":
        from deepgait_warp.controller.model_based import ModelBasedController

        return ModelBasedController()
    if name == "planned_base":
        from deepgait_warp.controller.planned_base import PlannedBaseController

        return PlannedBaseController()
    raise ValueError(f"action_base: unknown {name!r}; expected one of {', '.join(ACTION_BASES)}")
