"""Figures of the coverage experiment: grouped bars per part and policy, CPE over time per policy."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .human import PARTS


def coverage_bars(results: dict[str, dict[str, float]], title: str, path: Path) -> None:
    columns = [*PARTS, "Avg"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    width = 0.8 / max(len(results), 1)
    x = np.arange(len(columns))
    for k, (policy, cov) in enumerate(results.items()):
        ax.bar(x + (k - (len(results) - 1) / 2) * width, [cov[c] for c in columns], width, label=policy)
    ax.set_xticks(x, columns)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("temporal coverage")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cpe_over_time(series: dict[str, tuple[list[float], list[float]]], title: str, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for policy, (t, cpe) in series.items():
        ax.plot(t, cpe, label=policy, linewidth=1.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("CPE of the arm's plan")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
