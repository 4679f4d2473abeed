"""Baseline policies for the planner's ESR, evaluated on the same episodes as a trained policy.

Both are callables ``obs TensorDict -> actions (N, A)`` like a loaded planner policy; their
actions go through the same decoding (``planner/actions.py``) and the same transition check.

* ``zero_actions``: every action number 0. The contact logits tie, argmax picks row 0 of
  ``CONTACT_TABLE`` (all four feet), so no foot lands or lifts: the decoded proposal is the
  neutral base over the same four feet, i.e. standing still. It can only succeed where the goal
  is already within the success radius, so it checks that a section's episodes need motion.
* ``ScriptedCrawl``: a blind statically stable crawl. Lift order LH, LF, RH, RF; a phase with
  four feet lifts the next foot, the next phase lands it ``CRAWL_STEP_M`` towards the goal (in
  the base frame, clipped to the step ranges). It never turns (a turn on every lift made the LP
  refuse its early transitions even on Flat-World); it steers by stepping sideways. Base offsets,
  height, attitude and velocity are the zero (neutral) ones. It reads only the observation
  (contacts, goal direction, phase index), never the heightmap: a lower bound that walks, not a
  terrain-aware planner.
"""

from __future__ import annotations

import torch

from deepgait_warp.planner.actions import action_dim, action_names, normalised_action, num_contact_logits
from deepgait_warp.planner.config import ActionConfig

# Legs in state order LF, RF, LH, RH; the crawl lifts LH, LF, RH, RF (the static walk's order).
CRAWL_ORDER = (2, 0, 3, 1)
# How far a landing foot steps towards the goal (m), before clipping to the action's step ranges.
CRAWL_STEP_M = 0.25


def zero_actions(action_cfg: ActionConfig):
    def policy(obs) -> torch.Tensor:
        n = obs["state"].shape[0]
        return torch.zeros(n, action_dim(action_cfg))

    return policy


class ScriptedCrawl:
    def __init__(self, action_cfg: ActionConfig, max_phases: int):
        self.cfg = action_cfg
        self.max_phases = max_phases
        self.names = action_names(action_cfg)
        self.k = num_contact_logits(action_cfg)

    def __call__(self, obs) -> torch.Tensor:
        state = obs["state"]
        n = state.shape[0]
        cfg = self.cfg
        contacts = state[:, 18:22] > 0.5
        goal_dir = state[:, 24:26]                                    # unit xy in the base frame
        phase = torch.round(state[:, 28] * self.max_phases).long()    # phases since the start
        a = torch.zeros(n, action_dim(cfg))
        four = contacts.all(1)
        # Lift: the next leg in the order (two phases per leg: lift, land).
        leg = torch.as_tensor(CRAWL_ORDER)[(phase // 2) % 4]
        a[four, 1 + leg[four]] = 1.0                                  # CONTACT_TABLE row 1 + leg: swing it
        # Land: all four feet; the swinging foot steps towards the goal.
        land = ~four
        a[land, 0] = 1.0
        step_x = normalised_action(CRAWL_STEP_M * goal_dir[:, 0], cfg.foot_step_x_range_m)
        step_y = normalised_action(CRAWL_STEP_M * goal_dir[:, 1], cfg.foot_step_y_range_m)
        for i, leg_name in enumerate(("LF", "RF", "LH", "RH")):
            rows = land & ~contacts[:, i]
            a[rows, self.names.index(f"{leg_name}_step_x")] = step_x[rows]
            a[rows, self.names.index(f"{leg_name}_step_y")] = step_y[rows]
        # The rest stay 0: the neutral base, no turn, mid-range height and timing, zero velocity
        # (the velocity ranges are symmetric), no roll or pitch.
        return a


def baseline_policies(action_cfg: ActionConfig, max_phases: int) -> dict[str, object]:
    """Name -> policy callable, in the order they appear in the section table."""
    return {"zero actions": zero_actions(action_cfg), "scripted crawl": ScriptedCrawl(action_cfg, max_phases)}
