"""Figures of path following with DMPs (as Fig. 7): the demonstrated and executed paths in the
first two latent coordinates and seen from above in the true state, and the frames of a rollout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from .plots import _STYLES, OKABE_ITO, PAGE_IN, latent_label, plt, position_unit, save_figure, wrap

#: One colour and line style per start offset; the demonstration is drawn in grey.
_OFFSET_COLORS = OKABE_ITO[:6]


def _offset_style(k: int, n: int) -> dict:
    """Offset ``k`` of ``n``: its own colour and dash, the smallest offset on top (its rollouts follow
    the demonstration, and the others' converge onto it), widths growing downwards so that each
    line shows beside the ones above it."""
    return {
        "color": _OFFSET_COLORS[k % len(_OFFSET_COLORS)],
        "ls": _STYLES[k % len(_STYLES)],
        "lw": 0.9 + 0.6 * k,
        "zorder": 3 + n - k,
    }


def path_figure(
    path: Path,
    env,
    demo_latent,
    demo_true,
    executed: list[dict],
    rows: list[dict],
    dims,
    name: str,
    *,
    seeds: str | None = None,
) -> Path:
    """The demonstration and every rollout, in the latent and seen from above; ``name`` is the
    model and environment, e.g. "newtonian on point_mass", ``seeds`` the run's and the rollouts'
    (:func:`newtonian_vae.eval.plots.seed_text`)."""
    offsets = sorted({r["start_offset"] for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(PAGE_IN, 3.4), layout="constrained")
    names = env.position_names
    units = [position_unit(names[d]) for d in dims]
    panels = [
        (axes[0], demo_latent[:, :2], "latents", latent_label(0), latent_label(1)),
        (
            axes[1],
            demo_true[:, list(dims)],
            "positions",
            f"true {names[dims[0]]} ({units[0]})",
            f"true {names[dims[1]]} ({units[1]})",
        ),
    ]
    for ax, demo, key, xl, yl in panels:
        ax.plot(demo[:, 0], demo[:, 1], "-", color="0.6", lw=4, alpha=0.6, zorder=1)
        ax.plot(demo[0, 0], demo[0, 1], "o", color="0.4", ms=6, zorder=2)
        for r, row in zip(executed, rows, strict=True):
            p = r[key] if key == "latents" else r[key][:, list(dims)]
            style = _offset_style(offsets.index(row["start_offset"]), len(offsets))
            ax.plot(p[:, 0], p[:, 1], alpha=0.9, **style)
            ax.plot(p[0, 0], p[0, 1], "o", color=style["color"], ms=3, zorder=style["zorder"])
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal", adjustable="datalim")
    handles = [Line2D([], [], color="0.6", lw=4, alpha=0.6, label="demonstration")]
    handles += [
        Line2D(
            [],
            [],
            **{k: v for k, v in _offset_style(k, len(offsets)).items() if k != "zorder"},
            label=f"DMP, start moved {100 * d:g} cm",
        )
        for k, d in enumerate(offsets)
    ]
    handles.append(Line2D([], [], marker="o", color="0.4", ms=4, ls="", label="start"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 4))
    axes[0].set_title("first two latent coordinates")
    n = len(rows)
    mean = np.mean([r["rms_m"] for r in rows])
    axes[1].set_title(f"seen from above: {n} rollouts, mean RMS {100 * mean:.1f} cm")
    who = f"{name} ({seeds})" if seeds else name
    fig.suptitle(wrap(f"{who}: DMP in the latent space, from pixels", PAGE_IN))
    save_figure(fig, path)
    return path


def frame_strip(path: Path, frames: np.ndarray, dt: float, n: int = 10, name: str = "", *, seeds: str = "") -> Path:
    """``n`` frames evenly spaced over one rollout, with their times; ``name`` and ``seeds`` as in
    :func:`path_figure`."""
    idx = np.linspace(0, len(frames) - 1, n).round().astype(int)
    width = min(PAGE_IN, 0.75 * n)
    fig, axes = plt.subplots(1, n, figsize=(width, width / n + 0.7), layout="constrained")
    for ax, i in zip(axes, idx, strict=True):
        ax.imshow(frames[i])
        ax.set_title(f"{i * dt:.1f} s")
        ax.axis("off")
    who = f"{name} ({seeds})" if name and seeds else name or seeds
    fig.suptitle(wrap(f"{who}: " * bool(who) + "frames seen by the model during the first DMP rollout", width))
    save_figure(fig, path)
    return path
