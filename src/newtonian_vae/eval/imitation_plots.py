"""Figures of imitation: goals and segmentation in latent space (Fig. 5 left), rollouts (Fig. 5
right) and a demonstration's frames coloured by the active component (as Fig. 6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import _save, plt

_COLORS = ["#d62728", "#2ca02c", "#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"]


def _color(n: int) -> str:
    return _COLORS[n % len(_COLORS)]


def _background(ax, grid_labels: np.ndarray, extent, components: int) -> None:
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([_color(n) for n in range(components)])
    ax.imshow(grid_labels.T, origin="lower", extent=extent, cmap=cmap, vmin=-0.5, vmax=components - 0.5,
              alpha=0.18, aspect="auto", interpolation="nearest")  # fmt: skip


def goals_figure(path: Path, grid_labels: np.ndarray, extent, demos: list[np.ndarray], labels: list[np.ndarray],
                 goals: np.ndarray, goal_images: np.ndarray, captions: list[str], title: str) -> None:  # fmt: skip
    """Left: the demonstrations' latent trajectories ``(T, 2)`` coloured by the active component,
    over the background of ``argmax pi(x)`` on a grid, goals as diamonds. Right: each goal
    decoded into an image ``(N, H, W, 3)`` with its caption."""
    n = len(goals)
    fig = plt.figure(figsize=(4.6 + 1.5 * n, 4.2))
    ax = fig.add_axes([0.07, 0.12, 4.0 / (4.6 + 1.5 * n), 0.78])
    _background(ax, grid_labels, extent, n)
    for x, lab in zip(demos, labels, strict=True):
        ax.plot(x[:, 0], x[:, 1], "-", color="0.4", lw=0.6, alpha=0.6)
        ax.scatter(x[: len(lab), 0], x[: len(lab), 1], c=[_color(c) for c in lab], s=7, zorder=3)
        ax.plot(x[0, 0], x[0, 1], "ko", ms=4, zorder=4)
    for k, g in enumerate(goals):
        ax.plot(g[0], g[1], "D", color=_color(k), mec="k", ms=10, zorder=5, label=f"x_goal[{k}]")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x[0]")
    ax.set_ylabel("x[1]")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title, fontsize=9)
    for k in range(n):
        a = fig.add_axes([(4.6 + 1.5 * k) / (4.6 + 1.5 * n), 0.35, 1.35 / (4.6 + 1.5 * n), 0.4])
        a.imshow(goal_images[k])
        a.set_xticks([])
        a.set_yticks([])
        for s in a.spines.values():
            s.set_color(_color(k))
            s.set_linewidth(3)
        a.set_title(captions[k], fontsize=7)
    _save(fig, path)


def rollouts_figure(path: Path, panels: list[tuple[str, list[np.ndarray]]], grid_labels: np.ndarray, extent,
                    goals: np.ndarray) -> None:  # fmt: skip
    """One panel per (title, latent trajectories ``(T, 2)``): start (o), end (x), goals (diamonds)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.6), squeeze=False)
    for ax, (title, trajectories) in zip(axes[0], panels, strict=True):
        _background(ax, grid_labels, extent, len(goals))
        for i, x in enumerate(trajectories):
            ax.plot(x[:, 0], x[:, 1], "-", color=f"C{i % 10}", lw=0.9)
            ax.plot(x[0, 0], x[0, 1], "o", color=f"C{i % 10}", ms=4)
            ax.plot(x[-1, 0], x[-1, 1], "x", color=f"C{i % 10}", ms=6)
        for k, g in enumerate(goals):
            ax.plot(g[0], g[1], "D", color=_color(k), mec="k", ms=8, zorder=5)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_xlabel("x[0]")
        ax.set_title(title, fontsize=8)
    axes[0, 0].set_ylabel("x[1]")
    _save(fig, path)


def segmentation_figure(path: Path, frames: np.ndarray, labels: np.ndarray, title: str, shown: int = 20) -> None:
    """``shown`` equally spaced frames ``(T, H, W, 3)`` of one demonstration, each framed in the
    colour of its active component ``labels (T,)``."""
    idx = np.linspace(0, len(labels) - 1, min(shown, len(labels))).round().astype(int)
    fig, axes = plt.subplots(1, len(idx), figsize=(0.8 * len(idx), 1.2), squeeze=False)
    for ax, t in zip(axes[0], idx, strict=True):
        ax.imshow(frames[t])
        ax.set_xticks([])
        ax.set_yticks([])
        for s in ax.spines.values():
            s.set_color(_color(int(labels[t])))
            s.set_linewidth(3)
        ax.set_title(f"t={t}", fontsize=6)
    fig.suptitle(title, fontsize=8, y=1.08)
    _save(fig, path)
