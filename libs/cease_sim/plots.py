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


def tool_paths(runs: dict[str, list[tuple[np.ndarray | None, np.ndarray, np.ndarray]]], path: Path) -> None:
    """Top view (x, y) of the end effector: the original path (dashed) and the path driven, per run, with the
    hand's position; one panel per policy. ``runs``: policy → [(original, driven, hand)]."""
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 4.0), squeeze=False)
    for ax, (policy, trials) in zip(axes[0], runs.items(), strict=True):
        for k, (original, driven, hand) in enumerate(trials):
            colour = f"C{k % 10}"
            if original is not None:
                ax.plot(original[:, 0], original[:, 1], "--", color="0.6", linewidth=0.8)
            ax.plot(driven[:, 0], driven[:, 1], color=colour, linewidth=1.0)
            ax.plot(*hand[:2], "o", color=colour, markersize=5)
        ax.set_title(policy)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
    fig.suptitle("end effector: original (dashed) and driven paths; dots: the hand")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cpe_and_paths(
    cpe: list[tuple[float, float]],
    replans: list[float],
    original: np.ndarray | None,
    driven: np.ndarray,
    title: str,
    path: Path,
) -> None:
    """CPE over time with the replanning instants, and the original vs driven end-effector paths (side view)."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8))
    if cpe:
        t, p = np.array(cpe).T
        ax1.plot(t, p, linewidth=1.0, label="CPE of the arm's plan")
    for k, t in enumerate(replans):
        ax1.axvline(t, color="C3", linewidth=0.6, alpha=0.6, label="replan" if k == 0 else None)
    ax1.set_xlabel("time (s)")
    ax1.set_ylim(-0.02, 1.02)
    ax1.legend(loc="upper right", fontsize=8)
    if original is not None:
        ax2.plot(original[:, 1], original[:, 2], "--", color="0.5", linewidth=0.8, label="original")
    ax2.plot(driven[:, 1], driven[:, 2], color="C0", linewidth=0.8, label="driven")
    ax2.set_xlabel("y (m)")
    ax2.set_ylabel("z (m)")
    ax2.legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
