"""The env registry drives the CLI's train targets; every registered env builds, steps and
matches its train config (a smoke test over the registry)."""

import pytest
import torch

from deepgait_warp.envs import ENVS, env_spec


def test_cli_train_targets_are_the_registry():
    from deepgait_warp.cli import build_parser

    parser = build_parser()
    train = next(a for a in parser._subparsers._group_actions[0].choices["train"]._subparsers._group_actions)
    assert set(train.choices) == set(ENVS)


@pytest.mark.parametrize("name", sorted(ENVS))
def test_every_registered_env_builds_and_steps(name):
    spec = env_spec(name)
    tables = {"num_envs": 3}
    if name == "controller":
        tables["episode_length_s"] = 0.5
    cfg = spec.make_config("flat_world", **tables)
    env = spec.make_env(cfg, seed=1)
    assert isinstance(env, spec.env_type) and env.num_envs == 3
    train_cfg = spec.make_train_config()
    assert spec.make_train_config(7)["num_steps_per_env"] == 7 != train_cfg["num_steps_per_env"]
    obs = env.get_observations()
    for group in {g for groups in train_cfg["obs_groups"].values() for g in groups}:
        assert obs[group].shape[0] == 3 and bool(torch.isfinite(obs[group]).all())
    for _ in range(2):
        obs, rewards, dones, extras = env.step(torch.zeros(3, env.num_actions))
        assert rewards.shape == (3,) and bool(torch.isfinite(rewards).all()) and dones.shape == (3,)


def test_unknown_env_is_one_line():
    from deepgait_warp.errors import UserInputError

    with pytest.raises(UserInputError, match="expected one of planner, controller"):
        env_spec("quadrotor")
