"""Planner policy: the CNN + MLP Gaussian actor, ONNX parity, shipped policies, learning signal."""

import numpy as np
import pytest
import torch

from deepgait_warp.planner.config import default_config
from deepgait_warp.planner.env import PlannerEnv
from deepgait_warp.learning.shipped import POLICY_DIR
from deepgait_warp.planner.policy import planner_train_cfg


def _actor(env):
    from deepgait_warp.learning.checkpoint import build_actor, obs_spec_of

    cfg = planner_train_cfg()
    meta = {"train_cfg": cfg, "obs_spec": obs_spec_of(env.get_observations()), "num_actions": env.num_actions}
    torch.manual_seed(0)
    actor = build_actor(meta)
    actor.eval()
    return actor, meta


def test_actor_is_a_cnn_gaussian_with_state_independent_std():
    from rsl_rl.models import CNNModel
    from rsl_rl.modules.distribution import GaussianDistribution

    env = PlannerEnv(default_config(num_envs=4, feasibility="static"))
    actor, _ = _actor(env)
    assert isinstance(actor, CNNModel) and isinstance(actor.distribution, GaussianDistribution)
    assert actor.obs_groups_2d == ["heightmap"] and actor.obs_groups == ["state"]
    assert actor.distribution.log_std_param.shape == (env.num_actions,)   # one std per action, no obs input
    out = actor(env.get_observations())
    assert out.shape == (4, env.num_actions)


def test_onnx_parity(tmp_path):
    import onnxruntime as ort

    from deepgait_warp.learning.export import export_actor

    env = PlannerEnv(default_config(terrain="temple_ascent", num_envs=64, feasibility="static"))
    actor, _ = _actor(env)
    with torch.no_grad():   # non-trivial normaliser statistics
        actor.obs_normalizer.train()
        actor.obs_normalizer(env.get_observations()["state"])
        actor.obs_normalizer.eval()
    path = tmp_path / "p.onnx"
    export_actor(actor, path)
    obs = env.get_observations()
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    out = sess.run(None, {"obs": obs["state"].numpy(), "heightmap": obs["heightmap"].numpy()})[0]
    with torch.no_grad():
        ref = actor(obs).numpy()
    assert np.abs(out - ref).max() <= 1e-5


@pytest.mark.parametrize("path", sorted(POLICY_DIR.glob("planner_*.pt")) + sorted(POLICY_DIR.glob("checked/planner_*.pt")),
                         ids=lambda p: str(p.relative_to(POLICY_DIR)))
def test_shipped_policy_loads_and_its_onnx_matches(path, tmp_path):
    from deepgait_warp.learning import export_onnx, load_policy

    policy = load_policy(path)
    terrain = path.stem.removeprefix("planner_")
    env = PlannerEnv(default_config(terrain, num_envs=16, feasibility="static"))
    act = policy(env.get_observations())
    assert act.shape == (16, env.num_actions) and torch.isfinite(act).all()
    assert export_onnx(path, tmp_path / "p.onnx") <= 1e-5


@pytest.mark.slow
def test_short_training_run_improves(tmp_path):
    """60 PPO iterations on flat ground (static check): the mean reward rises over the run."""
    from deepgait_warp.config import to_dict
    from deepgait_warp.learning import train_policy

    cfg = default_config(num_envs=128, feasibility="static", seed=2)
    env = PlannerEnv(cfg)
    lines = []
    train_policy(env, planner_train_cfg(num_steps_per_env=16), tmp_path / "run", 60, seed=2, kind="planner",
                 resolved_config=to_dict(cfg), printer=lines.append)
    hist = torch.load(sorted((tmp_path / "run" / "checkpoints").glob("*.pt"))[-1], weights_only=False)["meta"]["history"]
    key = "mean_step_reward"
    first = np.mean([h[key] for h in hist[:10]])
    last = np.mean([h[key] for h in hist[-10:]])
    assert last > first + 0.2, (first, last)
