"""rsl-rl glue shared by the planner and the controller.

    ppo_config(...)         an rsl-rl train config (PPO, Gaussian policy, MLP or CNN actor)
    train_policy(...)       a resumable training run in one folder (see run_dir.RunDir)
    load_policy(path)       a checkpoint (.pt) or ONNX file as a callable on TensorDict obs
    export_onnx(ckpt, out)  ONNX export with an onnxruntime parity check
"""

from deepgait_warp.learning.checkpoint import build_actor, load_checkpoint, obs_spec_of
from deepgait_warp.learning.export import export_onnx, onnx_parity
from deepgait_warp.learning.policy import load_policy
from deepgait_warp.learning.ppo_config import ppo_config
from deepgait_warp.learning.run_dir import RunDir
from deepgait_warp.learning.trainer import train_policy

__all__ = [
    "RunDir",
    "build_actor",
    "export_onnx",
    "load_checkpoint",
    "load_policy",
    "obs_spec_of",
    "onnx_parity",
    "ppo_config",
    "train_policy",
]
