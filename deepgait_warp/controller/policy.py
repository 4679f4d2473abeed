"""The gait controller's policy and training config.

An MLP Gaussian policy with a state-independent (learned) standard deviation, as in the paper
(rsl-rl's ``MLPModel``, two hidden layers of 128, tanh), on the 67 proprioceptive and plan
observations of ``observations.OBS_LAYOUT``; the critic has the same shape and observations.
The shipped policy is ``deepgait_warp/policies/controller_flat_world.pt`` (``learning.shipped``).
"""

from __future__ import annotations


def controller_train_cfg(num_steps_per_env: int = 24) -> dict:
    from deepgait_warp.learning import ppo_config

    return ppo_config(obs_groups={"actor": ["actor"], "critic": ["critic"]}, actor_hidden_dims=(128, 128),
                      critic_hidden_dims=(128, 128), activation="tanh", init_std=0.25,
                      num_steps_per_env=num_steps_per_env, save_interval=25, learning_rate=5e-4)
