"""Figures: latent scatter (Fig. 2), reconstructions, convergence (Fig. 4), trajectories."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402

from ..io import atomic_path  # noqa: E402


def _save(fig, path: Path) -> None:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)


def red_green(positions: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Colour by true position: red = first coordinate, green = second (paper, Fig. 2)."""
    p = np.clip((positions[:, :2] - low[:2]) / (high[:2] - low[:2]), 0, 1)
    return np.stack([p[:, 0], p[:, 1], np.zeros(len(p))], 1)


def latent_scatter(x: np.ndarray, colors: np.ndarray, path: Path, title: str, axes=(0, 1), names=None) -> None:
    """The latent coloured by true position (``red_green``), with a key: red grows with the first
    true coordinate, green with the second."""
    fig = plt.figure(figsize=(5.2, 4))
    ax = fig.add_axes([0.13, 0.12, 0.6, 0.78])
    if x.shape[1] == 1:
        ax.scatter(x[:, 0], np.zeros(len(x)), c=colors, s=4)
    else:
        ax.scatter(x[:, axes[0]], x[:, axes[1]], c=colors, s=4)
        ax.set_ylabel(f"x[{axes[1]}]")
    ax.set_xlabel(f"x[{axes[0]}]")
    ax.set_title(title, fontsize=9)
    key = fig.add_axes([0.78, 0.55, 0.18, 0.24])
    r, g = np.meshgrid(np.linspace(0, 1, 32), np.linspace(0, 1, 32))
    key.imshow(np.stack([r, g, np.zeros_like(r)], -1), origin="lower", extent=(0, 1, 0, 1))
    names = list(names or ["coordinate 0", "coordinate 1"])
    key.set_xlabel(f"true {names[0]}", fontsize=7)
    key.set_ylabel(f"true {names[1] if len(names) > 1 else ''}", fontsize=7)
    key.set_xticks([0, 1], ["low", "high"], fontsize=6)
    key.set_yticks([0, 1], ["low", "high"], fontsize=6)
    key.set_title("colour key", fontsize=7)
    _save(fig, path)


def latent_vs_true(x: np.ndarray, positions: np.ndarray, matches: list[dict], names, path: Path) -> None:
    """Each latent axis against the true coordinate it was matched to."""
    fig, axes = plt.subplots(1, len(matches), figsize=(3.2 * len(matches), 3), squeeze=False)
    for ax, m in zip(axes[0], matches, strict=True):
        j = list(names).index(m["coordinate"])
        ax.scatter(positions[:, j], x[:, m["axis"]], s=2, alpha=0.5)
        ax.set_xlabel(f"true {m['coordinate']}")
        ax.set_ylabel(f"x[{m['axis']}]")
        ax.set_title(f"r = {m['correlation']:+.3f}", fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def frame_rows(rows: list[tuple[str, np.ndarray]], path: Path) -> None:
    """Rows of uint8 frames ``(K, H, W, 3)`` with a label per row."""
    k = max(len(r[1]) for r in rows)
    fig, axes = plt.subplots(len(rows), k, figsize=(1.1 * k, 1.2 * len(rows)), squeeze=False)
    for i, (label, frames) in enumerate(rows):
        for j in range(k):
            ax = axes[i, j]
            ax.axis("off")
            if j < len(frames):
                ax.imshow(frames[j])
        axes[i, 0].set_title(label, fontsize=8, loc="left")
    _save(fig, path)


def frame_grid(frames: np.ndarray, path: Path, cols: int = 10) -> None:
    """One episode's frames ``(T, H, W, 3)``, left to right, top to bottom (Appendix B figure)."""
    t, h, w, _ = frames.shape
    rows = -(-t // cols)
    canvas = np.full((rows * (h + 2), cols * (w + 2), 3), 255, np.uint8)
    for i, f in enumerate(frames):
        r, c = divmod(i, cols)
        canvas[r * (h + 2) : r * (h + 2) + h, c * (w + 2) : c * (w + 2) + w] = f
    fig, ax = plt.subplots(figsize=(cols * 0.9, rows * 0.9))
    ax.imshow(canvas)
    ax.axis("off")
    _save(fig, path)


def convergence(results: dict[str, dict], threshold: float, path: Path, ylabel: str) -> None:
    """Mean and interquartile range of the true distance to the goal per step, per controller."""
    fig, ax = plt.subplots(figsize=(5, 3.4))
    styles = ["-", "--", "-.", ":"]
    for k, (label, res) in enumerate(results.items()):  # line styles: curves that coincide stay visible
        d = np.array([e["distances"] for e in res["episodes"]])
        steps = np.arange(d.shape[1])
        ax.plot(steps, d.mean(0), styles[k % len(styles)], lw=1.6 if k == 0 else 1.2,
                label=f"{label} ({100 * res['success_rate']:.0f}% < {threshold:g})")  # fmt: skip
        ax.fill_between(steps, np.percentile(d, 25, 0), np.percentile(d, 75, 0), alpha=0.15)
    ax.axhline(threshold, color="k", ls=":", lw=1)
    ax.set_xlabel("control step")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    ax.set_title(f"convergence over {d.shape[0]} episodes (mean, band: 25-75%)", fontsize=9)
    _save(fig, path)


def latent_trajectories(result: dict, path: Path, n: int = 6) -> None:
    """A few controlled episodes drawn in the latent plane: start (o), goal (*)."""
    fig, ax = plt.subplots(figsize=(4.2, 4))
    axes = (result.get("axes") or [0, 1])[:2]
    i0, i1 = axes[0], axes[1] if len(axes) > 1 else None
    for i, ep in enumerate(result["episodes"][:n]):
        x, g = np.asarray(ep["latents"]), np.asarray(ep["x_goal"])
        y, gy = (x[:, i1], g[i1]) if i1 is not None else (np.zeros(len(x)), 0.0)
        color = f"C{i}"
        ax.plot(x[:, i0], y, "-", color=color, lw=1)
        ax.plot(x[0, i0], y[0], "o", color=color)
        ax.plot(g[i0], gy, "*", color=color, ms=12)
    ax.plot([], [], "ko", label="start")
    ax.plot([], [], "k*", ms=10, label="goal (encoded goal image)")
    ax.legend(fontsize=7, loc="best")
    ax.set_xlabel(f"x[{i0}]")
    ax.set_ylabel(f"x[{i1}]")
    shown = min(n, len(result["episodes"]))
    ax.set_title(f"{result['controller']} trajectories in latent space: {shown} of {len(result['episodes'])} episodes",
                 fontsize=9)  # fmt: skip
    _save(fig, path)


def fold_map(rel: np.ndarray, g0: np.ndarray, g1: np.ndarray, names, path: Path, title: str) -> None:
    """The relative Jacobian determinant of :func:`newtonian_vae.eval.latent.fold_map` over the
    true coordinates: blue regular, white flat, red folded."""
    fig, ax = plt.subplots(figsize=(4.6, 3.6))
    extent = (g0[1], g0[-2], g1[1], g1[-2])
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-1.0, vmax=2.0)
    im = ax.imshow(np.clip(rel.T, -1, 2), origin="lower", extent=extent, aspect="auto", cmap="RdBu", norm=norm)
    if (rel < 0).any() and (rel >= 0).any():
        ax.contour(rel.T, levels=[0.0], colors="k", linewidths=0.8, origin="lower", extent=extent)
    fig.colorbar(im, ax=ax, label="det(dx/dp) / median |det|")
    ax.set_xlabel(f"true {names[0]}")
    ax.set_ylabel(f"true {names[1]}")
    ax.set_title(title, fontsize=9)
    _save(fig, path)
