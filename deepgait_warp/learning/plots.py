"""Learning curves from a run's history, as one PNG a person can read at a glance."""

from __future__ import annotations

from pathlib import Path

from deepgait_warp.io_utils import atomic_path

_PREFERRED = ["mean_episode_return", "mean_episode_length", "episode/success", "episode/footholds_within_5cm",
              "episode/fell", "mean_step_reward"]


def rolling_mean(values: list[float], window: int) -> list[float]:
    """Mean of the last ``window`` values at each position (fewer at the start)."""
    out, total = [], 0.0
    for i, v in enumerate(values):
        total += v
        if i >= window:
            total -= values[i - window]
        out.append(total / min(i + 1, window))
    return out


def plot_learning_curves(history: list[dict], out_path: Path, title: str) -> Path | None:
    if not history:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in _PREFERRED if any(k in h for h in history)]
    keys += sorted({k for h in history for k in h if k.startswith(("log/", "episode/")) and k not in keys})
    keys = keys[:12]
    cols = 3
    rows = (len(keys) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        pts = [(h["iteration"], h[key]) for h in history if key in h]
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        smooth = rolling_mean(ys, max(1, len(ys) // 50))
        # Per-iteration values (faint) are the episodes that happened to end in that iteration;
        # the rolling mean over 2 % of the run is the trend a reader looks for.
        ax.plot(xs, ys, lw=0.6, alpha=0.3, color="tab:blue")
        ax.plot(xs, smooth, lw=1.6, color="tab:blue")
        label = {"episode/success": "ESR", "episode/footholds_within_5cm": "planned footholds within 5 cm"}.get(key, key)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("iteration", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(keys):]:
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return out_path
