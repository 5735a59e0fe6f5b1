"""Figures of path following with DMPs (as Fig. 7): the demonstrated and executed paths in the
first two latent coordinates and seen from above in the true state, and the frames of a rollout."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import _save, plt

_OFFSET_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b"]


def path_figure(
    path: Path, env, demo_latent, demo_true, executed: list[dict], rows: list[dict], dims, name: str
) -> Path:
    """The demonstration and every rollout, in the latent and seen from above; ``name`` is the
    model and environment, e.g. "newtonian on point_mass"."""
    offsets = sorted({r["start_offset"] for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6))
    names = env.position_names
    panels = [
        (axes[0], demo_latent[:, :2], "latents", "latent $x_0$", "latent $x_1$"),
        (axes[1], demo_true[:, list(dims)], "positions", f"true {names[dims[0]]} (m)", f"true {names[dims[1]]} (m)"),
    ]
    for ax, demo, key, xl, yl in panels:
        ax.plot(demo[:, 0], demo[:, 1], "k-", lw=3, alpha=0.35, label="demonstration", zorder=1)
        ax.plot(demo[0, 0], demo[0, 1], "ko", ms=6)
        for r, row in zip(executed, rows, strict=True):
            p = r[key] if key == "latents" else r[key][:, list(dims)]
            color = _OFFSET_COLORS[offsets.index(row["start_offset"]) % len(_OFFSET_COLORS)]
            ax.plot(p[:, 0], p[:, 1], "-", color=color, lw=0.9, alpha=0.8)
            ax.plot(p[0, 0], p[0, 1], "o", color=color, ms=3)
        for k, d in enumerate(offsets):
            color = _OFFSET_COLORS[k % len(_OFFSET_COLORS)]
            ax.plot([], [], "-", color=color, label=f"DMP, start moved {100 * d:g} cm")
        ax.plot([], [], "o", color="0.4", ms=4, label="start")
        ax.legend(fontsize=7, loc="best")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].set_title("first two latent coordinates")
    n = len(rows)
    mean = np.mean([r["rms_m"] for r in rows])
    axes[1].set_title(f"seen from above: {n} rollouts, mean RMS {100 * mean:.1f} cm")
    fig.suptitle(f"{name}: DMP in the latent space, from pixels")
    fig.tight_layout()
    _save(fig, path)
    return path


def frame_strip(path: Path, frames: np.ndarray, dt: float, n: int = 10, name: str = "") -> Path:
    """``n`` frames evenly spaced over one rollout, with their times; ``name`` as in :func:`path_figure`."""
    idx = np.linspace(0, len(frames) - 1, n).round().astype(int)
    fig, axes = plt.subplots(1, n, figsize=(1.3 * n, 1.6))
    for ax, i in zip(axes, idx, strict=True):
        ax.imshow(frames[i])
        ax.set_title(f"{i * dt:.1f} s", fontsize=8)
        ax.axis("off")
    fig.suptitle(f"{name}: " * bool(name) + "frames seen by the model during the first DMP rollout", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    return path
