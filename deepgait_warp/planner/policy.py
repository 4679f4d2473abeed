"""The planner's policy and training config.

A Gaussian policy with a state-independent (learned) standard deviation, as in the paper: rsl-rl's
``CNNModel`` encodes the 32x32 heightmap with a small CNN (two strided convolutions), joins the
result with the 1-D ``state`` group and maps both through an MLP to the 24 action means; the
critic has the same shape. Built through ``deepgait_warp.learning.ppo_config``.
Shipped policies (``deepgait_warp/policies/planner_<terrain>.pt``, found by ``learning.shipped``) are
trimmed checkpoints: the actor weights and the meta needed to rebuild it, loaded with ``learning.load_policy``.
"""

from __future__ import annotations

from pathlib import Path

from deepgait_warp.errors import UserInputError
from deepgait_warp.planner.observations import OBS_GROUPS

CNN_CFG = {
    "output_channels": [8, 16],
    "kernel_size": [5, 3],
    "stride": [2, 2],
    "activation": "elu",
    "flatten": True,
}


def planner_train_cfg(num_steps_per_env: int = 16, save_interval: int = 25, init_std: float = 0.3,
                      learning_rate: float = 5e-4, entropy_coef: float = 0.003) -> dict:
    from deepgait_warp.learning import ppo_config

    return ppo_config(
        obs_groups=OBS_GROUPS,
        actor_hidden_dims=(128, 128),
        critic_hidden_dims=(128, 128),
        activation="elu",
        cnn_cfg=CNN_CFG,
        init_std=init_std,
        num_steps_per_env=num_steps_per_env,
        save_interval=save_interval,
        learning_rate=learning_rate,
        num_learning_epochs=4,
        num_mini_batches=4,
        entropy_coef=entropy_coef,
        gamma=0.98,
        lam=0.95,
    )


def load_planner_policy(path: str | Path):
    """A callable obs TensorDict -> actions (the Gaussian's mean), with ``.meta``."""
    from deepgait_warp.learning import load_policy

    policy = load_policy(path)
    meta = policy.meta or {}
    if meta.get("kind") not in (None, "planner"):
        raise UserInputError(f"--policy: {str(path)!r} is a {meta.get('kind')!r} policy; expected a planner policy")
    return policy
