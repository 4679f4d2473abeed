"""The planner's observation TensorDict.

Groups (N = number of environments):

- ``heightmap`` (N,1,32,32): terrain height minus base height (m) on a 32x32 grid of 4 cm cells
  centred on the base, aligned with the base yaw (x forward), clipped to ±heightmap_clip_m.
- ``state`` (N,29), all in the base frame B (R_B^T applied; m, m/s, s):
  [0:3] gravity direction (world -z) in B; [3:6] base velocity in B; [6:18] feet positions
  relative to the base in B (LF RF LH RH, x y z each); [18:22] contact flags (0/1);
  [22:24] t_elapsed, t_switch (s); [24:26] goal direction in B (unit xy); [26] goal distance
  (m, clipped to goal_distance_clip_m); [27] goal height difference (m); [28] phase index / max_phases.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from deepgait_warp.frames import world_to_base
from deepgait_warp.planner.state import PhaseBatch

STATE_DIM = 29
OBS_GROUPS = {"actor": ["heightmap", "state"], "critic": ["heightmap", "state"]}


def state_vector(phase: PhaseBatch, goal: torch.Tensor, phase_index: torch.Tensor, max_phases: int,
                 goal_clip_m: float) -> torch.Tensor:
    n = phase.num
    rot = phase.rotation()
    gravity = -rot[:, 2, :]                                   # R^T (0,0,-1)
    vel_b = world_to_base(rot, phase.velocity)
    feet_b = world_to_base(rot, phase.feet - phase.position.unsqueeze(1)).reshape(n, 12)
    to_goal = world_to_base(rot, goal - phase.position)
    dist = to_goal[:, :2].norm(dim=1)
    direction = to_goal[:, :2] / dist.clamp_min(1e-6).unsqueeze(1)
    dz = goal[:, 2] - (phase.feet[:, :, 2].mean(1))
    return torch.cat(
        [
            gravity, vel_b, feet_b, phase.contacts.float(),
            phase.t_elapsed.unsqueeze(1), phase.t_switch.unsqueeze(1),
            direction, dist.clamp(max=goal_clip_m).unsqueeze(1), dz.unsqueeze(1),
            (phase_index.float() / max_phases).unsqueeze(1),
        ],
        dim=1,
    )


def build_observations(heightmap: torch.Tensor, state: torch.Tensor, clip_m: float) -> TensorDict:
    n = state.shape[0]
    return TensorDict(
        {"heightmap": heightmap.clamp(-clip_m, clip_m).unsqueeze(1), "state": state},
        batch_size=[n],
        device=state.device,
    )


def observe_phases(view, cfg, max_phases: int, phase: PhaseBatch, goal: torch.Tensor,
                   phase_index: torch.Tensor) -> TensorDict:
    """The observation of any M phases (M,) towards ``goal`` (M,3) at ``phase_index`` (M,) on the
    terrain of ``view`` (a ``TerrainView``), under ``cfg`` (a ``PlannerEnvConfig``): the planner
    env's, the deployment's and a model-based planner's look ahead."""
    heightmap = view.heightmaps(phase.position, phase.yaw)
    state = state_vector(phase, goal, phase_index, max_phases, cfg.goal_distance_clip_m)
    return build_observations(heightmap, state, cfg.heightmap_clip_m)
