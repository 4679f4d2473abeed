"""A short PPO run on flat ground whose reward rises (slow: a few minutes on 2 CPU cores)."""

import pytest
import torch


@pytest.mark.slow
def test_short_training_run_reward_rises(tmp_path):
    from deepgait_warp.config import to_dict
    from deepgait_warp.controller.config import ControllerEnvConfig
    from deepgait_warp.controller.env import ControllerEnv
    from deepgait_warp.controller.policy import controller_train_cfg
    from deepgait_warp.learning import load_checkpoint, train_policy

    torch.set_num_threads(1)
    cfg = ControllerEnvConfig(num_envs=64)
    env = ControllerEnv(cfg, seed=0)
    run = train_policy(env, controller_train_cfg(24), tmp_path / "run", 80, seed=0, kind="controller",
                       resolved_config={"controller": to_dict(cfg)}, printer=lambda line: None)
    history = load_checkpoint(run.latest_checkpoint())["meta"]["history"]
    reward = [h["mean_step_reward"] for h in history]
    first, last = sum(reward[2:12]) / 10, sum(reward[-10:]) / 10
    assert last > first, (first, last)
