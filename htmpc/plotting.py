"""Figures of closed-loop runs (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from htmpc.sim import SimResult  # noqa: E402


def plot_run(result: SimResult, path: Path, title: str = "") -> Path:
    """Tracking errors per task and controller time per step; writes a PNG and returns its path."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for i, name in enumerate(result.task_names):
        scale, unit = (1e3, "mm") if name.startswith("ee") else (1.0, "m")
        ax = axes[0] if i == 0 else axes[1]
        ax.plot(result.t, result.errors[:, i] * scale, label=name)
        ax.set_ylabel(f"{name} error [{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
    ms = result.solve_time * 1e3
    for j, phase in enumerate(("linearise", "QP", "line search")):
        axes[2].plot(result.t, ms[:, j], label=phase, lw=0.8)
    axes[2].plot(result.t, ms[:, 3], label="total", color="k")
    axes[2].set_ylabel("controller time [ms]")
    axes[2].set_xlabel("time [s]")
    axes[2].grid(True, alpha=0.3)
    axes[2].legend(loc="upper right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
