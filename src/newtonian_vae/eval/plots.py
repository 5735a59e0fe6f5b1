"""Figures: latent scatter (Fig. 2), reconstructions, convergence (Fig. 4), trajectories.

Every figure reads without the docs: a title (naming the model and environment where the caller
gives them), axis labels with units, a legend for every marker and line, a labelled colour bar for
every colour-coded value, and colour maps that colour-blind readers can read (viridis, cividis)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from ..io import atomic_path  # noqa: E402

#: One colour map per coloured panel: perceptually uniform and readable by colour-blind readers.
_CMAPS = ("viridis", "cividis")
_STYLES = ("-", "--", "-.", ":")


def _save(fig, path: Path) -> None:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)


def _named(title: str, model: str | None = None, env: str | None = None) -> str:
    """``title`` preceded by ``MODEL on ENV: `` (what is given of them)."""
    who = " on ".join(s for s in (model, env) if s)
    return f"{who}: {title}" if who else title


def position_unit(name: str) -> str:
    """Unit of the true coordinate ``name`` of an environment's ``position_names``: the reacher's
    joint angles (``theta1``, ``theta2``) are in radians, every other coordinate in metres."""
    return "rad" if name.startswith("theta") else "m"


def _latent_points(ax, x: np.ndarray, axes, **kwargs):
    """Scatter of the latent on ``axes`` (a strip at 0 for a one-dimensional latent)."""
    if x.shape[1] == 1:
        sc = ax.scatter(x[:, 0], np.zeros(len(x)), **kwargs)
        ax.set_yticks([])
        ax.set_ylabel("(one latent axis)")
    else:
        sc = ax.scatter(x[:, axes[0]], x[:, axes[1]], **kwargs)
        ax.set_ylabel(f"latent x[{axes[1]}]")
    ax.set_xlabel(f"latent x[{axes[0]}]")
    return sc


def latent_scatter(
    x: np.ndarray, positions: np.ndarray, path: Path, title: str, axes=(0, 1), names=None, units=None
) -> None:
    """The latent ``x (N, D)`` on ``axes``, one panel per true coordinate of ``positions (N, P)``
    (the first two), each coloured by that coordinate on a colour-blind-safe map, with a colour
    bar in its unit (``units``, else :func:`position_unit` of ``names``)."""
    names = list(names or ["coordinate 0", "coordinate 1"])
    k = min(2, positions.shape[1], len(names))
    units = list(units or [position_unit(n) for n in names])
    fig, panels = plt.subplots(
        1, k, figsize=(4.6 * k, 4.0), squeeze=False, sharex=True, sharey=True, layout="constrained"
    )
    for j, ax in enumerate(panels[0]):
        sc = _latent_points(ax, x, axes, c=positions[:, j], cmap=_CMAPS[j % len(_CMAPS)], s=4)
        fig.colorbar(sc, ax=ax, label=f"true {names[j]} ({units[j]})")
        ax.set_title(f"colour: true {names[j]}", fontsize=9)
    fig.suptitle(f"{title}\n{len(x)} frames", fontsize=10)
    _save(fig, path)


def latent_vs_true(
    x: np.ndarray,
    positions: np.ndarray,
    matches: list[dict],
    names,
    path: Path,
    *,
    title: str | None = None,
    units=None,
) -> None:
    """Each latent axis against the true coordinate it was matched to (``units``: of the
    coordinates, else :func:`position_unit`)."""
    names = list(names)
    units = list(units or [position_unit(n) for n in names])
    fig, axes = plt.subplots(1, len(matches), figsize=(3.2 * len(matches), 3.2), squeeze=False)
    for ax, m in zip(axes[0], matches, strict=True):
        j = names.index(m["coordinate"])
        ax.scatter(positions[:, j], x[:, m["axis"]], s=2, alpha=0.5)
        ax.set_xlabel(f"true {m['coordinate']} ({units[j]})")
        ax.set_ylabel(f"latent x[{m['axis']}]")
        ax.set_title(f"x[{m['axis']}] vs {m['coordinate']}: r = {m['correlation']:+.3f}", fontsize=9)
    fig.suptitle(title or f"each latent axis against its matched true coordinate ({len(x)} frames)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def frame_rows(rows: list[tuple[str, np.ndarray]], path: Path, *, title: str | None = None) -> None:
    """Rows of uint8 frames ``(K, H, W, 3)`` with a label per row."""
    k = max(len(r[1]) for r in rows)
    fig, axes = plt.subplots(len(rows), k, figsize=(1.1 * k, 1.2 * len(rows) + 0.4), squeeze=False)
    for i, (label, frames) in enumerate(rows):
        for j in range(k):
            ax = axes[i, j]
            ax.axis("off")
            if j < len(frames):
                ax.imshow(frames[j])
        axes[i, 0].set_title(label, fontsize=8, loc="left")
    fig.suptitle(title or f"{' / '.join(r[0] for r in rows)}: {k} frames per row, in time order", fontsize=9)
    _save(fig, path)


def frame_grid(frames: np.ndarray, path: Path, cols: int = 10, *, title: str | None = None) -> None:
    """One episode's frames ``(T, H, W, 3)``, left to right, top to bottom (Appendix B figure)."""
    t, h, w, _ = frames.shape
    rows = -(-t // cols)
    canvas = np.full((rows * (h + 2), cols * (w + 2), 3), 255, np.uint8)
    for i, f in enumerate(frames):
        r, c = divmod(i, cols)
        canvas[r * (h + 2) : r * (h + 2) + h, c * (w + 2) : c * (w + 2) + w] = f
    fig, ax = plt.subplots(figsize=(cols * 0.9, rows * 0.9 + 0.3))
    ax.imshow(canvas)
    ax.axis("off")
    ax.set_title(title or f"one episode: {t} frames, left to right, top to bottom", fontsize=9)
    _save(fig, path)


def _curves(ax, curves: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, float]], threshold: float) -> None:
    """Per label ``(mean, band_low, band_high, success_rate)`` over steps, and the threshold."""
    for k, (label, (mean, lo, hi, success)) in enumerate(curves.items()):  # styles: curves that coincide stay visible
        steps = np.arange(len(mean))
        (line,) = ax.plot(
            steps,
            mean,
            _STYLES[k % len(_STYLES)],
            lw=1.6 if k == 0 else 1.2,
            label=f"{label} ({100 * success:.0f}% < {threshold:g})",
        )
        ax.fill_between(steps, lo, hi, color=line.get_color(), alpha=0.15)
    ax.axhline(threshold, color="k", ls=":", lw=1, label=f"success threshold {threshold:g}")
    ax.legend(fontsize=7)


def convergence(
    results: dict[str, dict], threshold: float, path: Path, ylabel: str, *, title: str | None = None
) -> None:
    """Mean and interquartile range over episodes of the true distance to the goal per step, per
    controller of one run. ``ylabel`` carries the distance's unit; ``title`` names the run (its
    model, environment and seeds)."""
    fig, ax = plt.subplots(figsize=(5.4, 3.6))
    curves, episodes = {}, set()
    for label, res in results.items():
        d = np.array([e["distances"] for e in res["episodes"]])
        episodes.add(len(d))
        curves[label] = d.mean(0), np.percentile(d, 25, 0), np.percentile(d, 75, 0), res["success_rate"]
    _curves(ax, curves, threshold)
    ax.set_xlabel("control step")
    ax.set_ylabel(ylabel)
    n = "/".join(str(e) for e in sorted(episodes))
    what = f"convergence over {n} episodes per controller (line: mean, band: 25-75%)"
    ax.set_title(f"{title}\n{what}" if title else what, fontsize=9)
    _save(fig, path)


def convergence_panels(
    panels: dict[str, dict[str, list[dict]]], threshold: float, path: Path, ylabel: str, title: str, cols: int = 3
) -> None:
    """Small multiples of :func:`convergence`: one panel per model (shared axes), the curves of
    its controllers, each given as one result per training seed. Line: the mean over seeds of each
    seed's mean over episodes; band: the range of those means over seeds (with one seed, the
    25-75% range over its episodes)."""
    n = len(panels)
    cols = min(cols, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(3.8 * cols, 2.9 * rows + 0.6), squeeze=False, sharex=True, sharey=True
    )
    seeds, episodes = set(), set()
    for ax, (model, controllers) in zip(axes.flat, panels.items(), strict=False):
        curves = {}
        for label, per_seed in controllers.items():
            d = [np.array([e["distances"] for e in res["episodes"]]) for res in per_seed]
            seeds.add(len(d))
            episodes.update(len(di) for di in d)
            means = np.array([di.mean(0) for di in d])
            lo, hi = (means.min(0), means.max(0)) if len(d) > 1 else np.percentile(d[0], [25, 75], 0)
            curves[label] = means.mean(0), lo, hi, float(np.mean([r["success_rate"] for r in per_seed]))
        _curves(ax, curves, threshold)
        ax.set_title(model, fontsize=9)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    s, e = "/".join(map(str, sorted(seeds))), "/".join(map(str, sorted(episodes)))
    band = "range over training seeds" if seeds != {1} else "25-75% over episodes"
    fig.suptitle(f"{title}\n{s} training seed(s) x {e} episodes per model (line: mean, band: {band})", fontsize=10)
    fig.supxlabel("control step", fontsize=9)
    fig.supylabel(ylabel, fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def latent_trajectories(
    result: dict, path: Path, n: int = 6, *, model: str | None = None, env: str | None = None
) -> None:
    """A few controlled episodes drawn in the latent plane: start (o), end (x), goal (*); one
    colour per episode. ``model`` and ``env`` name the run in the title."""
    fig, ax = plt.subplots(figsize=(4.6, 4.2))
    axes = (result.get("axes") or [0, 1])[:2]
    i0, i1 = axes[0], axes[1] if len(axes) > 1 else None
    shown = result["episodes"][:n]
    colors = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(shown)))
    for color, ep in zip(colors, shown, strict=True):
        x, g = np.asarray(ep["latents"]), np.asarray(ep["x_goal"])
        y, gy = (x[:, i1], g[i1]) if i1 is not None else (np.zeros(len(x)), 0.0)
        ax.plot(x[:, i0], y, "-", color=color, lw=1)
        ax.plot(x[0, i0], y[0], "o", color=color)
        ax.plot(x[-1, i0], y[-1], "x", color=color)
        ax.plot(g[i0], gy, "*", color=color, ms=12)
    handles = [
        Line2D([], [], color="0.4", lw=1, label="latent path (colour: episode)"),
        Line2D([], [], color="k", marker="o", ls="", label="start"),
        Line2D([], [], color="k", marker="x", ls="", label="end"),
        Line2D([], [], color="k", marker="*", ms=10, ls="", label="goal (encoded goal image)"),
    ]
    ax.legend(handles=handles, fontsize=7, loc="best")
    ax.set_xlabel(f"latent x[{i0}]")
    if i1 is None:
        ax.set_yticks([])
        ax.set_ylabel("(one latent axis)")
    else:
        ax.set_ylabel(f"latent x[{i1}]")
    what = f"{result['controller']} trajectories in latent space: {len(shown)} of {len(result['episodes'])} episodes"
    ax.set_title(_named(what, model, env), fontsize=9)
    _save(fig, path)


def fold_map(rel: np.ndarray, g0: np.ndarray, g1: np.ndarray, names, path: Path, title: str, *, units=None) -> None:
    """The relative Jacobian determinant of :func:`newtonian_vae.eval.latent.fold_map` over the
    true coordinates (``units``: theirs, else :func:`position_unit`): blue regular, white flat,
    red folded (a diverging map that colour-blind readers can read), the fold line in black."""
    units = list(units or [position_unit(n) for n in names])
    fig, ax = plt.subplots(figsize=(4.8, 3.8))
    extent = (g0[1], g0[-2], g1[1], g1[-2])
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-1.0, vmax=2.0)
    im = ax.imshow(np.clip(rel.T, -1, 2), origin="lower", extent=extent, aspect="auto", cmap="RdBu", norm=norm)
    if (rel < 0).any() and (rel >= 0).any():
        ax.contour(rel.T, levels=[0.0], colors="k", linewidths=0.8, origin="lower", extent=extent)
        ax.legend(handles=[Line2D([], [], color="k", lw=0.8, label="fold: det = 0")], fontsize=7, loc="upper right")
    fig.colorbar(im, ax=ax, label="det(dx/dp) / median |det|  (< 0: folded)")
    ax.set_xlabel(f"true {names[0]} ({units[0]})")
    ax.set_ylabel(f"true {names[1]} ({units[1]})")
    ax.set_title(title, fontsize=9)
    _save(fig, path)
