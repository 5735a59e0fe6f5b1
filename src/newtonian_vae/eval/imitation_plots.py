"""Figures of imitation: goals and segmentation in latent space (Fig. 5 left), rollouts (Fig. 5
right) and a demonstration's frames coloured by the active component (as Fig. 6).

Component ``k`` has colour ``_color(k)`` everywhere: its goal (a numbered diamond), the frames it
is active on, and (shaded) the region where it is the most likely component. The palette leaves
out red, green and blue, the colours of the reacher's balls, so that a goal's colour never names a
ball it is not at."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .plots import COLUMN_IN, PAGE_IN, latent_label, plt, save_figure, wrap

#: Okabe & Ito's orange, reddish purple, sky blue and yellow, then grey and a dark brown: told apart
#: by colour-blind readers, far from the balls' red, green and blue (``envs.reacher.BALL_COLORS``;
#: Okabe & Ito's bluish green, blue and vermillion are left out as too near them), and numbered on
#: the diamonds besides.
_COLORS = ["#E69F00", "#CC79A7", "#56B4E9", "#F0E442", "#999999", "#7F4F24"]


def _color(n: int) -> str:
    return _COLORS[n % len(_COLORS)]


def _background(ax, grid_labels: np.ndarray, extent, components: int) -> None:
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([_color(n) for n in range(components)])
    ax.imshow(
        grid_labels.T,
        origin="lower",
        extent=extent,
        cmap=cmap,
        vmin=-0.5,
        vmax=components - 0.5,
        alpha=0.18,
        aspect="auto",
        interpolation="nearest",
    )


def _goals(ax, goals: np.ndarray, ms: float, label: bool) -> None:
    """Goal ``k`` as a diamond in component ``k``'s colour, numbered ``k``."""
    for k, g in enumerate(goals):
        ax.plot(
            g[0],
            g[1],
            "D",
            color=_color(k),
            mec="k",
            ms=ms,
            zorder=5,
            label=f"goal {k} (x_goal[{k}]); shaded: where it is active" if label else None,
        )
        ax.annotate(str(k), (g[0], g[1]), fontsize=7, ha="center", va="center", zorder=6)


def _background_key() -> Patch:
    return Patch(facecolor="0.85", edgecolor="0.6", label="shaded: argmax_k pi_k(x), the most likely component")


def goals_figure(
    path: Path,
    grid_labels: np.ndarray,
    extent,
    demos: list[np.ndarray],
    labels: list[np.ndarray],
    goals: np.ndarray,
    goal_images: np.ndarray,
    captions: list[str],
    title: str,
) -> None:
    """Left: the demonstrations' latent trajectories ``(T, 2)`` coloured by the active component,
    over the background of ``argmax pi(x)`` on a grid, goals as numbered diamonds. Right: each
    goal decoded into an image ``(N, H, W, 3)`` with its caption, framed in its colour."""
    n = len(goals)
    cols = min(n, 2)  # two captions of 7 pt fit side by side
    rows = -(-n // cols)
    fig = plt.figure(figsize=(PAGE_IN, 4.4))
    ax = fig.add_axes([0.08, 0.36, 0.42, 0.52])
    _background(ax, grid_labels, extent, n)
    for x, lab in zip(demos, labels, strict=True):
        ax.plot(x[:, 0], x[:, 1], "-", color="0.4", lw=0.6, alpha=0.6)
        ax.scatter(x[: len(lab), 0], x[: len(lab), 1], c=[_color(c) for c in lab], s=7, zorder=3)
        ax.plot(x[0, 0], x[0, 1], "ko", ms=4, zorder=4)
    _goals(ax, goals, 10, label=True)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel(latent_label(0))
    ax.set_ylabel(latent_label(1))
    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Line2D([], [], color="0.4", lw=0.6, label=f"demonstration path ({len(demos)} shown)"),
        Line2D([], [], color="0.4", marker="o", ms=3, ls="", label="demo frame (colour: active component)"),
        Line2D([], [], color="k", marker="o", ms=4, ls="", label="start of a demonstration"),
        _background_key(),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(-0.1, -0.14), ncol=2)
    fig.suptitle(wrap(title, PAGE_IN), y=0.99)
    cw, ch = 0.42 / cols, 0.5 / rows  # a cell of the goals' grid: the image, its caption above
    for k in range(n):
        r, c = divmod(k, cols)
        a = fig.add_axes([0.56 + (c + 0.15) * cw, 0.80 - (r + 1) * ch, 0.7 * cw, 0.62 * ch])
        a.imshow(goal_images[k])
        a.set_xticks([])
        a.set_yticks([])
        for s in a.spines.values():
            s.set_color(_color(k))
            s.set_linewidth(3)
        a.set_title(captions[k], fontsize=7)
    fig.text(0.56, 0.84, "each goal decoded into an image (frame: its colour)", fontsize=8)
    save_figure(fig, path)


def rollouts_figure(
    path: Path,
    panels: list[tuple[str, list[np.ndarray]]],
    grid_labels: np.ndarray,
    extent,
    goals: np.ndarray,
    *,
    title: str | None = None,
) -> None:
    """One panel per (title, latent trajectories ``(T, 2)``): start (o), end (x), goals (numbered
    diamonds) over the most likely component; ``title`` (the figure's) names the model and the
    environment."""
    width = COLUMN_IN if len(panels) == 1 else PAGE_IN
    fig, axes = plt.subplots(
        1, len(panels), figsize=(width, 2.4 + 1.0), squeeze=False, sharex=True, sharey=True, layout="constrained"
    )
    for ax, (panel, trajectories) in zip(axes[0], panels, strict=True):
        _background(ax, grid_labels, extent, len(goals))
        for x in trajectories:
            ax.plot(x[:, 0], x[:, 1], "-", color="k", lw=0.8, alpha=0.6)
            ax.plot(x[0, 0], x[0, 1], "o", color="k", ms=4)
            ax.plot(x[-1, 0], x[-1, 1], "x", color="k", ms=6)
        _goals(ax, goals, 8, label=False)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_xlabel(latent_label(0))
        ax.set_ylabel(latent_label(1))
        ax.set_title(panel)
    handles = [
        Line2D([], [], color="k", lw=0.8, alpha=0.6, label="rollout in latent space"),
        Line2D([], [], color="k", marker="o", ms=4, ls="", label="start"),
        Line2D([], [], color="k", marker="x", ms=6, ls="", label="end"),
        *[
            Line2D([], [], color=_color(k), marker="D", mec="k", ms=7, ls="", label=f"goal {k}")
            for k in range(len(goals))
        ],
        _background_key(),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 4))
    fig.suptitle(wrap(title or "rollouts in latent space", width))
    save_figure(fig, path)


def segmentation_figure(path: Path, frames: np.ndarray, labels: np.ndarray, title: str, shown: int = 20) -> None:
    """``shown`` equally spaced frames ``(T, H, W, 3)`` of one demonstration, each framed in the
    colour of its active component ``labels (T,)``."""
    idx = np.linspace(0, len(labels) - 1, min(shown, len(labels))).round().astype(int)
    cols = min(len(idx), 10)
    rows = -(-len(idx) // cols)
    side = PAGE_IN / cols
    fig, axes = plt.subplots(rows, cols, figsize=(PAGE_IN, rows * side + 0.75), squeeze=False, layout="constrained")
    for ax in axes.flat[len(idx) :]:
        ax.axis("off")
    for ax, t in zip(axes.flat, idx, strict=False):
        ax.imshow(frames[t])
        ax.set_xticks([])
        ax.set_yticks([])
        for s in ax.spines.values():
            s.set_color(_color(int(labels[t])))
            s.set_linewidth(3)
        ax.set_title(f"step {t}", fontsize=7)
    fig.suptitle(wrap(f"{title} ({len(idx)} of {len(labels)} frames)", PAGE_IN))
    active = sorted({int(c) for c in labels})
    key = [Patch(facecolor="none", edgecolor=_color(c), lw=2, label=f"component {c} active") for c in active]
    fig.legend(handles=key, loc="outside lower center", ncol=min(len(key), 6))
    save_figure(fig, path)


def goal_frames_figure(path: Path, episodes, nearest, *, title: str | None = None) -> Path:
    """Each component's goal as the recorded frame nearest to it: ``nearest[k] = (episode, frame)``
    of ``episodes.frames``; ``title`` names the run and its seeds."""
    width = min(PAGE_IN, 1.2 * len(nearest))
    fig, axes = plt.subplots(1, len(nearest), figsize=(width, width / len(nearest) + 0.9), squeeze=False)
    for k, (e, t) in enumerate(nearest):
        axes[0, k].imshow(episodes.frames[e][t])
        axes[0, k].set_title(f"component {k}\nepisode {e}, frame {t}", fontsize=7)
        axes[0, k].axis("off")
    what = "each goal's nearest recorded frame"
    fig.suptitle(wrap(f"{title}: {what}" if title else what, max(width, 2.5)))
    save_figure(fig, path)
    return path
