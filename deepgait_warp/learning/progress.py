"""Per-iteration metrics: a one-line progress report, TensorBoard scalars, history."""

from __future__ import annotations

import datetime
import time

import torch


class EpisodeTracker:
    """Accumulates per-step rewards into episode returns and collects env metrics.

    Env contract (extras of ``step``): ``"log"``: scalar tensors, averaged over the
    iteration's steps; ``"episode"``: 1-D tensors, one value per episode that ended at
    that step (e.g. ``"success"`` in {0, 1}), averaged over the iteration's episodes.
    """

    def __init__(self, num_envs: int, device: str):
        self.returns = torch.zeros(num_envs, device=device)
        self.lengths = torch.zeros(num_envs, device=device)
        self.reset_iteration()

    def reset_iteration(self) -> None:
        self.finished_returns: list[torch.Tensor] = []
        self.finished_lengths: list[torch.Tensor] = []
        self.step_rewards: list[torch.Tensor] = []
        self.log_sums: dict[str, float] = {}
        self.log_counts: dict[str, int] = {}
        self.episode_values: dict[str, list[torch.Tensor]] = {}

    def add_step(self, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        rewards = rewards.reshape(-1)
        done = dones.reshape(-1).bool()
        self.returns += rewards
        self.lengths += 1
        self.step_rewards.append(rewards.mean())
        if done.any():
            self.finished_returns.append(self.returns[done].clone())
            self.finished_lengths.append(self.lengths[done].clone())
            self.returns[done] = 0.0
            self.lengths[done] = 0.0
        for key, value in extras.get("log", {}).items():
            v = float(value.float().mean()) if isinstance(value, torch.Tensor) else float(value)
            self.log_sums[key] = self.log_sums.get(key, 0.0) + v
            self.log_counts[key] = self.log_counts.get(key, 0) + 1
        for key, values in extras.get("episode", {}).items():
            if isinstance(values, torch.Tensor) and values.numel():
                self.episode_values.setdefault(key, []).append(values.reshape(-1).float())

    def summary(self) -> dict[str, float]:
        out: dict[str, float] = {"mean_step_reward": float(torch.stack(self.step_rewards).mean())}
        if self.finished_returns:
            out["mean_episode_return"] = float(torch.cat(self.finished_returns).mean())
            out["mean_episode_length"] = float(torch.cat(self.finished_lengths).mean())
            out["episodes"] = float(torch.cat(self.finished_lengths).numel())
        for key, total in self.log_sums.items():
            out[f"log{key if key.startswith('/') else '/' + key}"] = total / self.log_counts[key]
        for key, chunks in self.episode_values.items():
            out[f"episode/{key}"] = float(torch.cat(chunks).mean())
        return out


class ProgressPrinter:
    """``it 12/200 | 5,432 samples/s | reward ... | ESR ... | ETA 0:03:10``."""

    def __init__(self, start_iteration: int, total_iterations: int, samples_per_iteration: int):
        self.start_iteration = start_iteration
        self.total_iterations = total_iterations
        self.samples_per_iteration = samples_per_iteration
        self.start_time = time.monotonic()

    def line(self, iteration_done: int, iteration_time_s: float, metrics: dict[str, float]) -> str:
        done = iteration_done - self.start_iteration
        elapsed = time.monotonic() - self.start_time
        eta_s = elapsed / max(done, 1) * (self.total_iterations - iteration_done)
        parts = [
            f"it {iteration_done}/{self.total_iterations}",
            f"{self.samples_per_iteration / max(iteration_time_s, 1e-9):,.0f} samples/s",
            f"step reward {metrics['mean_step_reward']:+.3f}",
        ]
        if "mean_episode_return" in metrics:
            parts.append(f"ep return {metrics['mean_episode_return']:+.2f}")
            parts.append(f"ep len {metrics['mean_episode_length']:.1f}")
        if "episode/success" in metrics:
            parts.append(f"ESR {100 * metrics['episode/success']:.1f}%")
        parts.append(f"ETA {datetime.timedelta(seconds=int(eta_s))}")
        return " | ".join(parts)
