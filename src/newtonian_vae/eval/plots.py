"""Figures: latent scatter (Fig. 2), reconstructions, convergence (Fig. 4), trajectories.

Every figure reads without the docs and goes into a paper as it is: a title naming the model,
environment and seeds (the caller gives them; :func:`seed_text`), axis labels with units in
parentheses, a legend for every marker and line saying which run or which statistic over seeds it
shows, a labelled colour bar for every colour-coded value, the Okabe-Ito palette and colour maps
that colour-blind readers can read (viridis, cividis), text of at least ``MIN_FONT_PT`` at a
width of ``COLUMN_IN`` (one-panel figures) or ``PAGE_IN`` (small multiples), and a PDF beside
every PNG (:func:`save_figure`)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from cycler import cycler  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from ..io import atomic_path  # noqa: E402

#: Okabe & Ito's palette, told apart by colour-blind readers (blue, orange, bluish green,
#: vermillion, reddish purple, sky blue, yellow, black).
OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000")
#: A paper's single column and full page width (inches): one-panel figures are drawn at the first,
#: small multiples at most at the second.
COLUMN_IN, PAGE_IN = 3.5, 7.0
#: The smallest text on any figure, at the width it is drawn.
MIN_FONT_PT = 7
#: Resolution of the PNGs; the PDFs are vector.
DPI = 200
#: One colour map per coloured panel: perceptually uniform and readable by colour-blind readers.
_CMAPS = ("viridis", "cividis")
_STYLES = ("-", "--", "-.", ":")
#: Unit of a latent coordinate: the encoder's mean, in no physical unit.
LATENT_UNIT = "latent units"

plt.rcParams.update(
    {
        "font.size": 8,
        "axes.titlesize": 8,
        "axes.labelsize": 8,
        "figure.titlesize": 8,
        "figure.labelsize": 8,
        "xtick.labelsize": 7,
        "ytick.labelsize": 7,
        "legend.fontsize": 7,
        "legend.title_fontsize": 7,
        "axes.prop_cycle": cycler(color=OKABE_ITO),
        "pdf.fonttype": 42,  # TrueType in the PDF: text stays text in a paper's PDF
        "svg.fonttype": "none",
    }
)


def save_figure(fig, path: Path) -> list[Path]:
    """Write ``fig`` to ``path`` (PNG) and, beside it, the same figure as a PDF (vector), each
    atomically (``io.atomic_path``); close the figure. Returns both paths."""
    path = Path(path)
    written = []
    for target, fmt in ((path, "png"), (path.with_suffix(".pdf"), "pdf")):
        with atomic_path(target, suffix=f".{fmt}") as tmp:
            # no creation date in the PDF: the same figure gives the same bytes
            fig.savefig(
                tmp, dpi=DPI, bbox_inches="tight", format=fmt, metadata={"CreationDate": None} if fmt == "pdf" else None
            )
        written.append(target)
    plt.close(fig)
    return written


_save = save_figure


def seed_text(training=None, data=None, goals=None, **others) -> str:
    """``"training seed 0, data seed 0, goals seed 2718"`` for what is given; ``training`` may be a
    list (``"training seeds 31, 32, 33"``); ``others``: further ``name=seed`` pairs (``rollout=3``
    gives ``"rollout seed 3"``)."""
    parts = []
    for name, s in (("training", training), ("data", data), ("goals", goals), *others.items()):
        name = name.replace("_", "-")
        if s is None:
            continue
        if isinstance(s, list | tuple):
            parts.append(f"{name} seed{'s' * (len(s) > 1)} {', '.join(map(str, s))}")
        else:
            parts.append(f"{name} seed {s}")
    return ", ".join(parts)


def wrap(text: str, width_in: float, size: float = 8) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``size`` points (each given line kept)."""
    chars = max(20, int(width_in * 72 / (0.52 * size)))
    return "\n".join(textwrap.fill(line, chars) for line in text.split("\n"))


def _named(title: str, model: str | None = None, env: str | None = None, seeds: str | None = None) -> str:
    """``title`` preceded by ``MODEL on ENV (SEEDS): `` (what is given of them)."""
    who = " on ".join(s for s in (model, env) if s)
    if seeds:
        who = f"{who} ({seeds})" if who else seeds
    return f"{who}: {title}" if who else title


def position_unit(name: str) -> str:
    """Unit of the true coordinate ``name`` of an environment's ``position_names``: the reacher's
    joint angles (``theta1``, ``theta2``) are in radians, every other coordinate in metres."""
    return "rad" if name.startswith("theta") else "m"


def latent_label(i: int) -> str:
    return f"latent x[{i}] ({LATENT_UNIT})"


def _latent_points(ax, x: np.ndarray, axes, **kwargs):
    """Scatter of the latent on ``axes`` (a strip at 0 for a one-dimensional latent)."""
    if x.shape[1] == 1:
        sc = ax.scatter(x[:, 0], np.zeros(len(x)), **kwargs)
        ax.set_yticks([])
        ax.set_ylabel("(one latent axis)")
    else:
        sc = ax.scatter(x[:, axes[0]], x[:, axes[1]], **kwargs)
        ax.set_ylabel(latent_label(axes[1]))
    ax.set_xlabel(latent_label(axes[0]))
    return sc


def latent_scatter(
    x: np.ndarray, positions: np.ndarray, path: Path, title: str, axes=(0, 1), names=None, units=None
) -> None:
    """The latent ``x (N, D)`` on ``axes``, one panel per true coordinate of ``positions (N, P)``
    (the first two), each coloured by that coordinate on a colour-blind-safe map, with a colour
    bar in its unit (``units``, else :func:`position_unit` of ``names``). ``title`` names the run
    and its seeds."""
    names = list(names or ["coordinate 0", "coordinate 1"])
    k = min(2, positions.shape[1], len(names))
    units = list(units or [position_unit(n) for n in names])
    fig, panels = plt.subplots(
        1, k, figsize=(COLUMN_IN, 2.9), squeeze=False, sharex=True, sharey=True, layout="constrained"
    )
    for j, ax in enumerate(panels[0]):
        sc = _latent_points(ax, x, axes, c=positions[:, j], cmap=_CMAPS[j % len(_CMAPS)], s=3)
        fig.colorbar(sc, ax=ax, location="bottom", label=f"true {names[j]} ({units[j]})", aspect=15)
        ax.set_title(f"colour: true {names[j]}")
        if j:  # the panels share the latent's axes: labelled on the first
            ax.set_ylabel("")
    fig.suptitle(wrap(f"{title}; {len(x)} frames", COLUMN_IN))
    save_figure(fig, path)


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
    coordinates, else :func:`position_unit`); ``title`` names the run and its seeds."""
    names = list(names)
    units = list(units or [position_unit(n) for n in names])
    width = COLUMN_IN if len(matches) <= 2 else min(PAGE_IN, 1.75 * len(matches))
    fig, axes = plt.subplots(1, len(matches), figsize=(width, 2.3), squeeze=False, layout="constrained")
    for ax, m in zip(axes[0], matches, strict=True):
        j = names.index(m["coordinate"])
        ax.scatter(positions[:, j], x[:, m["axis"]], s=2, alpha=0.5, color=OKABE_ITO[0])
        ax.set_xlabel(f"true {m['coordinate']} ({units[j]})")
        ax.set_ylabel(latent_label(m["axis"]))
        ax.set_title(f"x[{m['axis']}] vs {m['coordinate']}: r = {m['correlation']:+.3f}")
    what = f"each latent axis against its matched true coordinate ({len(x)} frames)"
    fig.suptitle(wrap(f"{title}; {what}" if title else what, width))
    save_figure(fig, path)


def frame_rows(rows: list[tuple[str, np.ndarray]], path: Path, *, title: str | None = None) -> None:
    """Rows of uint8 frames ``(K, H, W, 3)`` with a label per row."""
    k = max(len(r[1]) for r in rows)
    width = min(PAGE_IN, 0.7 * k)
    side = width / k
    fig, axes = plt.subplots(len(rows), k, figsize=(width, (side + 0.2) * len(rows) + 0.5), squeeze=False)
    for i, (label, frames) in enumerate(rows):
        for j in range(k):
            ax = axes[i, j]
            ax.axis("off")
            if j < len(frames):
                ax.imshow(frames[j])
        axes[i, 0].set_title(label, loc="left")
    text = title or f"{' / '.join(r[0] for r in rows)}: {k} frames per row, in time order"
    fig.suptitle(wrap(text, width))
    save_figure(fig, path)


def frame_grid(frames: np.ndarray, path: Path, cols: int = 10, *, title: str | None = None) -> None:
    """One episode's frames ``(T, H, W, 3)``, left to right, top to bottom (Appendix B figure);
    ``title`` names the episode and its seed."""
    t, h, w, _ = frames.shape
    rows = -(-t // cols)
    canvas = np.full((rows * (h + 2), cols * (w + 2), 3), 255, np.uint8)
    for i, f in enumerate(frames):
        r, c = divmod(i, cols)
        canvas[r * (h + 2) : r * (h + 2) + h, c * (w + 2) : c * (w + 2) + w] = f
    width = min(PAGE_IN, 0.7 * cols)
    fig, ax = plt.subplots(figsize=(width, width * rows / cols + 0.4))
    ax.imshow(canvas)
    ax.axis("off")
    ax.set_title(wrap(title or f"one episode: {t} frames, left to right, top to bottom", width))
    save_figure(fig, path)


def _curves(ax, curves: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, str]], threshold: float, unit: str):
    """Per label ``(mean, band_low, band_high, legend text)`` over steps, and the threshold; the
    first curve is drawn on top, each in its own colour and line style so that curves that
    coincide stay visible."""
    for k, (_, (mean, lo, hi, text)) in enumerate(curves.items()):
        steps = np.arange(len(mean))
        color = OKABE_ITO[k % len(OKABE_ITO)]
        ax.plot(
            steps,
            mean,
            _STYLES[k % len(_STYLES)],
            color=color,
            lw=1.4 if k == 0 else 1.1,
            label=text,
            zorder=3 + len(curves) - k,
        )
        ax.fill_between(steps, lo, hi, color=color, alpha=0.15, lw=0)
    ax.axhline(threshold, color="k", ls=":", lw=0.8, label=f"success threshold {threshold:g} {unit}".rstrip())


def _unit_of(ylabel: str) -> str:
    """The unit in the parentheses that end ``ylabel`` (short ones only, for the legend)."""
    if ylabel.endswith(")") and "(" in ylabel:
        unit = ylabel[ylabel.rindex("(") + 1 : -1]
        return unit if len(unit) <= 4 else ""
    return ""


def convergence(
    results: dict[str, dict], threshold: float, path: Path, ylabel: str, *, title: str | None = None
) -> None:
    """Mean and interquartile range over episodes of the true distance to the goal per step, per
    controller of one run. ``ylabel`` carries the distance's unit; ``title`` names the run (its
    model, environment and seeds): the legend's rates are that one run's."""
    fig, ax = plt.subplots(figsize=(COLUMN_IN, 2.8), layout="constrained")
    curves, episodes = {}, set()
    for label, res in results.items():
        d = np.array([e["distances"] for e in res["episodes"]])
        episodes.add(len(d))
        text = f"{label}: {100 * res['success_rate']:.0f}% of episodes succeed"
        curves[label] = d.mean(0), np.percentile(d, 25, 0), np.percentile(d, 75, 0), text
    _curves(ax, curves, threshold, _unit_of(ylabel))
    ax.legend(loc="upper right")
    ax.set_xlabel("time (control steps)")
    ax.set_ylabel(ylabel)
    n = "/".join(str(e) for e in sorted(episodes))
    what = f"{n} episodes per controller (line: mean, band: 25-75%)"
    ax.set_title(wrap(f"{title}\n{what}" if title else what, 0.85 * COLUMN_IN))
    save_figure(fig, path)


def convergence_panels(
    panels: dict[str, dict[str, list[dict]]],
    threshold: float,
    path: Path,
    ylabel: str,
    title: str,
    cols: int = 3,
    *,
    seeds: list[int] | None = None,
) -> None:
    """Small multiples of :func:`convergence`: one panel per model (shared axes), the curves of
    its controllers, each given as one result per training seed (``seeds``, named in the legend).
    Line: the mean over seeds of each seed's mean over episodes; band: the range of those means over
    seeds (with one seed, the 25-75% range over its episodes). Each panel's title gives the mean
    and standard deviation over seeds of each controller's success rate."""
    n = len(panels)
    cols = min(cols, n)
    rows = -(-n // cols)
    width = COLUMN_IN if cols == 1 else PAGE_IN
    fig, axes = plt.subplots(
        rows, cols, figsize=(width, 1.9 * rows + 1.1), squeeze=False, sharex=True, sharey=True, layout="constrained"
    )
    counts, episodes, controllers = set(), set(), []
    for ax, (model, curves_of) in zip(axes.flat, panels.items(), strict=False):
        curves, rates = {}, []
        for label, per_seed in curves_of.items():
            d = [np.array([e["distances"] for e in res["episodes"]]) for res in per_seed]
            counts.add(len(d))
            episodes.update(len(di) for di in d)
            means = np.array([di.mean(0) for di in d])
            lo, hi = (means.min(0), means.max(0)) if len(d) > 1 else np.percentile(d[0], [25, 75], 0)
            success = 100 * np.array([r["success_rate"] for r in per_seed])
            rates.append(f"{label} {success.mean():.0f}" + (f" ± {success.std():.0f}%" if len(d) > 1 else "%"))
            curves[label] = means.mean(0), lo, hi, label
            if label not in controllers:
                controllers.append(label)
        for k, label in enumerate(curves):  # one style per controller in every panel
            mean, lo, hi, _ = curves[label]
            j = controllers.index(label)
            steps = np.arange(len(mean))
            ax.plot(steps, mean, _STYLES[j % len(_STYLES)], color=OKABE_ITO[j], lw=1.2, zorder=4 - k)
            ax.fill_between(steps, lo, hi, color=OKABE_ITO[j], alpha=0.18, lw=0)
        ax.axhline(threshold, color="k", ls=":", lw=0.8)
        ax.set_title(f"{model}\n{', '.join(rates)} succeed")
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for i, ax in enumerate(axes.flat[:n]):  # a time axis under every column's lowest panel
        if i + cols >= n:
            ax.xaxis.set_tick_params(labelbottom=True)
            ax.set_xlabel("time (control steps)")
    many = counts != {1}
    who = (
        f"mean over training seeds {', '.join(map(str, seeds))}"
        if many and seeds
        else f"training seed {seeds[0]}"
        if seeds
        else "mean over training seeds"
    )
    band = "range over training seeds" if many else "25-75% over episodes"
    handles = [
        Line2D([], [], ls=_STYLES[j % len(_STYLES)], color=OKABE_ITO[j], lw=1.2, label=f"{c} ({who})")
        for j, c in enumerate(controllers)
    ]
    threshold_text = f"success threshold {threshold:g} {_unit_of(ylabel)}".rstrip()
    handles.append(Line2D([], [], color="k", ls=":", lw=0.8, label=threshold_text))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 2))
    s, e = "/".join(map(str, sorted(counts))), "/".join(map(str, sorted(episodes)))
    what = f"{s} training seed(s) x {e} episodes per model (line: mean, band: {band}); success: mean ± sd over seeds"
    fig.suptitle(wrap(f"{title}\n{what}", width))
    fig.supylabel(ylabel)
    save_figure(fig, path)


def latent_trajectories(
    result: dict,
    path: Path,
    n: int = 6,
    *,
    model: str | None = None,
    env: str | None = None,
    seeds: str | None = None,
) -> None:
    """A few controlled episodes drawn in the latent plane: start (o), end (x), goal (*); one
    colour per episode. ``model``, ``env`` and ``seeds`` (:func:`seed_text`) name the run in the
    title."""
    fig, ax = plt.subplots(figsize=(COLUMN_IN, 3.3), layout="constrained")
    axes = (result.get("axes") or [0, 1])[:2]
    i0, i1 = axes[0], axes[1] if len(axes) > 1 else None
    shown = result["episodes"][:n]
    for k, ep in enumerate(shown):
        color = OKABE_ITO[k % len(OKABE_ITO)]
        x, g = np.asarray(ep["latents"]), np.asarray(ep["x_goal"])
        y, gy = (x[:, i1], g[i1]) if i1 is not None else (np.zeros(len(x)), 0.0)
        ax.plot(x[:, i0], y, "-", color=color, lw=1)
        ax.plot(x[0, i0], y[0], "o", color=color, ms=4)
        ax.plot(x[-1, i0], y[-1], "x", color=color, ms=5)
        ax.plot(g[i0], gy, "*", color=color, mec="k", mew=0.4, ms=9)
    handles = [
        Line2D([], [], color="0.4", lw=1, label="latent path (colour: episode)"),
        Line2D([], [], color="k", marker="o", ms=4, ls="", label="start"),
        Line2D([], [], color="k", marker="x", ms=5, ls="", label="end"),
        Line2D([], [], color="k", marker="*", ms=8, ls="", label="goal (encoded goal image)"),
    ]
    ax.legend(handles=handles, loc="best")
    ax.set_xlabel(latent_label(i0))
    if i1 is None:
        ax.set_yticks([])
        ax.set_ylabel("(one latent axis)")
    else:
        ax.set_ylabel(latent_label(i1))
    what = f"{result['controller']} trajectories in latent space: {len(shown)} of {len(result['episodes'])} episodes"
    ax.set_title(wrap(_named(what, model, env, seeds), 0.85 * COLUMN_IN))
    save_figure(fig, path)


def fold_map(rel: np.ndarray, g0: np.ndarray, g1: np.ndarray, names, path: Path, title: str, *, units=None) -> None:
    """The relative Jacobian determinant of :func:`newtonian_vae.eval.latent.fold_map` over the
    true coordinates (``units``: theirs, else :func:`position_unit`): blue regular, white flat,
    red folded (a diverging map that colour-blind readers can read), the fold line in black;
    ``title`` names the run and its seeds."""
    units = list(units or [position_unit(n) for n in names])
    fig, ax = plt.subplots(figsize=(COLUMN_IN, 2.9), layout="constrained")
    extent = (g0[1], g0[-2], g1[1], g1[-2])
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-1.0, vmax=2.0)
    im = ax.imshow(np.clip(rel.T, -1, 2), origin="lower", extent=extent, aspect="auto", cmap="RdBu", norm=norm)
    if (rel < 0).any() and (rel >= 0).any():
        ax.contour(rel.T, levels=[0.0], colors="k", linewidths=0.8, origin="lower", extent=extent)
        ax.legend(handles=[Line2D([], [], color="k", lw=0.8, label="fold: det = 0")], loc="upper right")
    fig.colorbar(im, ax=ax, label="det(dx/dp) / median |det| (no unit)")
    ax.set_xlabel(f"true {names[0]} ({units[0]})")
    ax.set_ylabel(f"true {names[1]} ({units[1]})")
    ax.set_title(wrap(title, 0.85 * COLUMN_IN))
    save_figure(fig, path)


#: What :func:`newtonian_vae.workflow.evaluate_run` keeps of the latent it drew, for figures that
#: draw several runs' latents on shared colour scales (``nvae compare``'s ``latent_spaces.png``).
LATENT_POINTS = "latent_points.npz"


def latent_grid(runs: dict[str, dict], path: Path, title: str) -> None:
    """Small multiples of :func:`latent_scatter`: one column per run (``runs[label]`` holds ``x (N, D)``,
    ``positions (N, P)``, ``axes`` and ``names``, as :data:`LATENT_POINTS` does), one row per true
    coordinate (the first two), each row coloured on one scale with one colour bar."""
    first = next(iter(runs.values()))
    names = [str(n) for n in first["names"]]
    k = min(2, len(names), first["positions"].shape[1])
    units = [position_unit(n) for n in names]
    cols = len(runs)
    fig, axes = plt.subplots(  # a column is one run's latent: its panels share both axes
        k, cols, figsize=(PAGE_IN, 1.45 * k + 0.9), squeeze=False, sharex="col", sharey="col", layout="constrained"
    )
    for j in range(k):
        lo = min(float(r["positions"][:, j].min()) for r in runs.values())
        hi = max(float(r["positions"][:, j].max()) for r in runs.values())
        for c, (label, r) in enumerate(runs.items()):
            ax = axes[j, c]
            x = np.asarray(r["x"])
            shown = [int(a) for a in r["axes"]]
            sc = _latent_points(
                ax, x, shown, c=r["positions"][:, j], cmap=_CMAPS[j % len(_CMAPS)], vmin=lo, vmax=hi, s=2
            )
            if j == 0:
                ax.set_title(label)
            if j < k - 1:
                ax.set_xlabel("")
        fig.colorbar(sc, ax=list(axes[j]), label=f"true {names[j]} ({units[j]})", aspect=12, pad=0.01)
    fig.suptitle(wrap(f"{title}\nrow: colour by one true coordinate, on one scale for every model", PAGE_IN))
    save_figure(fig, path)
