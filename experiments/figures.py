"""Shared figure helpers (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

METHOD_COLOURS = {"HTMPC": "tab:blue", "HTIDKC": "tab:red", "HTMPC_WPT": "tab:green", "HTMPC_EEW10": "tab:purple"}
"""One colour per method across every figure."""


def save(fig: Figure, path: Path) -> str:
    """Write ``fig`` as PNG to ``path``, close it and return the file name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def new(rows: int = 1, cols: int = 1, size: tuple[float, float] = (8, 5), **kwargs):
    """A figure and its axes."""
    return plt.subplots(rows, cols, figsize=size, **kwargs)
