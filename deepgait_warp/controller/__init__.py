"""The gait controller (GC): phase plans, the rsl-rl environment, evaluation (docs/controller.md).

    from deepgait_warp.controller import ControllerEnv, ControllerEnvConfig
    env = ControllerEnv(ControllerEnvConfig(num_envs=64), seed=0)
"""

from deepgait_warp.controller.config import (ControllerEnvConfig, ObsScaleConfig, PlanConfig, ResetConfig,
                                             RewardConfig, TerminationConfig)
from deepgait_warp.controller.env import ControllerEnv
from deepgait_warp.controller.observations import OBS_DIM, OBS_LAYOUT, RobotState
from deepgait_warp.controller.phase_plan import PhasePlan, generate_cyclic_plans, plan_from_support_phases

__all__ = [
    "OBS_DIM", "OBS_LAYOUT", "ControllerEnv", "ControllerEnvConfig", "ObsScaleConfig", "PhasePlan", "PlanConfig",
    "ResetConfig", "RewardConfig", "RobotState", "TerminationConfig", "generate_cyclic_plans",
    "plan_from_support_phases",
]
