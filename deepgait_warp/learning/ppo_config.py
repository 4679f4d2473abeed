"""rsl-rl train configs: PPO with a Gaussian policy (state-independent std)."""

from __future__ import annotations


def ppo_config(
    *,
    obs_groups: dict[str, list[str]],
    actor_hidden_dims: tuple[int, ...] = (128, 128),
    critic_hidden_dims: tuple[int, ...] = (128, 128),
    activation: str = "tanh",
    cnn_cfg: dict | None = None,
    init_std: float = 1.0,
    num_steps_per_env: int = 24,
    save_interval: int = 50,
    learning_rate: float = 3e-4,
    num_learning_epochs: int = 5,
    num_mini_batches: int = 4,
    entropy_coef: float = 0.005,
    gamma: float = 0.99,
    lam: float = 0.95,
    desired_kl: float = 0.01,
    obs_normalization: bool = True,
) -> dict:
    """An rsl-rl 5.5 OnPolicyRunner config.

    With ``cnn_cfg`` the actor and critic are rsl-rl ``CNNModel`` s (2-D observation groups
    go through the CNN, 1-D groups straight to the MLP head); otherwise ``MLPModel`` s.
    The Gaussian's standard deviation is a learned parameter independent of the
    observation, as in the paper.
    """
    model_class = "rsl_rl.models.CNNModel" if cnn_cfg is not None else "rsl_rl.models.MLPModel"

    def model(hidden: tuple[int, ...], stochastic: bool) -> dict:
        cfg: dict = {
            "class_name": model_class,
            "hidden_dims": list(hidden),
            "activation": activation,
            "obs_normalization": obs_normalization,
        }
        if cnn_cfg is not None:
            cfg["cnn_cfg"] = dict(cnn_cfg)
        if stochastic:
            cfg["distribution_cfg"] = {
                "class_name": "rsl_rl.modules.distribution.GaussianDistribution",
                "init_std": init_std,
                "std_type": "log",
            }
        return cfg

    return {
        "num_steps_per_env": num_steps_per_env,
        "save_interval": save_interval,
        "obs_groups": {k: list(v) for k, v in obs_groups.items()},
        "check_for_nan": True,
        "logger": "tensorboard",
        "algorithm": {
            "class_name": "rsl_rl.algorithms.PPO",
            "learning_rate": learning_rate,
            "num_learning_epochs": num_learning_epochs,
            "num_mini_batches": num_mini_batches,
            "clip_param": 0.2,
            "gamma": gamma,
            "lam": lam,
            "value_loss_coef": 1.0,
            "entropy_coef": entropy_coef,
            "max_grad_norm": 1.0,
            "schedule": "adaptive",
            "desired_kl": desired_kl,
        },
        "actor": model(actor_hidden_dims, stochastic=True),
        "critic": model(critic_hidden_dims, stochastic=False),
    }
