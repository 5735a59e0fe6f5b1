"""Every figure kind goes into a paper as it is: each axis (colour bars included) is labelled with
its unit in parentheses or brackets, the title names the seeds, no text is smaller than
``plots.MIN_FONT_PT`` at the width the figure is saved at (one-panel figures at most a column wide,
others at most a page), and a PDF lies beside the PNG. Each figure is drawn and saved for real
(``Figure.savefig`` is wrapped, not replaced) from small synthetic inputs, through the callers that
build the titles where those run without a trained model (``compare``), else as the callers call
the plotting functions."""

import re
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text
from PIL import Image

from newtonian_vae import compare, standin
from newtonian_vae.eval import dmp_plots, plots
from newtonian_vae.eval import imitation_plots as ip

#: A unit at the end of a label: ``(m)``, ``[rad]``, ``(latent units)``.
UNIT = re.compile(r"[(\[][^()\[\]]+[)\]]\s*$")
SEED = re.compile(r"\bseeds? \d+")
#: Slack on the saved width: a tight bounding box may reach past the figure by a little.
SLACK = 1.05

RNG = np.random.default_rng(0)
SEEDS = plots.seed_text(training=31, data=31, goals=2718)


@pytest.fixture
def saved(monkeypatch) -> list[tuple[Figure, str]]:
    """``(figure, path)`` of every PNG saved while the test runs; the figure is still saved."""
    figures, real = [], Figure.savefig

    def spy(fig, fname, *args, **kwargs):
        if kwargs.get("format", "png") == "png":
            figures.append((fig, str(fname)))
        return real(fig, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    monkeypatch.setattr(plots, "DPI", 60)  # the layout in inches is the same; fewer pixels to draw
    return figures


def _picture(ax) -> bool:
    """A frame or decoded image: no ticks, nothing plotted on it, or its axis turned off."""
    if not ax.axison:
        return True
    plotted = ax.lines or ax.collections
    return bool(ax.images) and not plotted and not len(ax.get_xticks()) and not len(ax.get_yticks())


def _colorbar(ax) -> bool:
    return getattr(ax, "_colorbar", None) is not None


def _label(ax, which: str) -> str:
    """``ax``'s label on axis ``which``, else that of a panel sharing the axis (small multiples
    label a shared axis once, beside its tick labels)."""
    shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
    for other in [ax, *shared.get_siblings(ax)]:
        if label := (other.get_xlabel() if which == "x" else other.get_ylabel()):
            return label
    return ""


def label_problems(fig: Figure) -> list[str]:
    """Axes whose labels give no unit, and a title that names no seed."""
    found = []
    for ax in fig.axes:
        if not ax.get_visible() or (_picture(ax) and not _colorbar(ax)):
            continue
        if _colorbar(ax):
            horizontal = ax._colorbar.orientation == "horizontal"
            labels = {"colour bar": ax.get_xlabel() if horizontal else ax.get_ylabel()}
        else:
            if not ax.has_data():
                continue
            labels = {"x": _label(ax, "x") or fig.get_supxlabel(), "y": _label(ax, "y") or fig.get_supylabel()}
        for which, label in labels.items():
            if not UNIT.search(label or ""):
                found.append(f"{ax.get_title()!r}: {which} label {label!r} has no unit")
    titles = " ".join([fig.get_suptitle(), *(ax.get_title() for ax in fig.axes)])
    if not SEED.search(titles):
        found.append(f"no seed in the title {titles!r}")
    return found


def size_problems(fig: Figure, png: str) -> list[str]:
    found = []
    small = sorted(
        {
            (t.get_text()[:30], t.get_fontsize())
            for t in fig.findobj(Text)
            if t.get_visible() and t.get_text().strip() and t.get_fontsize() < plots.MIN_FONT_PT
        }
    )
    if small:
        found.append(f"text below {plots.MIN_FONT_PT} pt: {small}")
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.has_data() and not _colorbar(ax)]
    widest = plots.COLUMN_IN if len(panels) == 1 else plots.PAGE_IN
    width = Image.open(png).size[0] / plots.DPI
    if width > SLACK * widest:
        found.append(f"saved {width:.2f} in wide, more than {widest} in")
    return found


def check(saved, expected: int) -> None:
    assert len(saved) == expected, [p for _, p in saved]
    found = {}
    for fig, tmp in saved:
        png = _final(tmp)
        found[png.rsplit("/", 1)[-1]] = label_problems(fig) + size_problems(fig, png)
    assert not any(found.values()), found


def _final(tmp: str) -> str:
    """The path an atomic write's temporary ``DIR/.NAME.XXXX.tmp.png`` was renamed to."""
    folder, name = tmp.rsplit("/", 1)
    if name.startswith("."):
        name = name[1:].rsplit(".tmp", 1)[0].rsplit(".", 1)[0]
    return f"{folder}/{name}"


def pdfs_beside_pngs(folder) -> None:
    pngs = sorted(folder.rglob("*.png"))
    assert pngs
    for png in pngs:
        pdf = png.with_suffix(".pdf")
        assert pdf.is_file(), f"no PDF beside {png.name}"
        assert pdf.read_bytes()[:5] == b"%PDF-", pdf


# ----------------------------------------------------------------------------------- synthetic inputs


def _control_result(controller: str, episodes: int = 4, steps: int = 6, dim: int = 2) -> dict:
    eps = []
    for _ in range(episodes):
        d = np.exp(-np.linspace(0, 3, steps + 1)) * RNG.uniform(0.05, 0.3)
        x = np.cumsum(RNG.normal(size=(steps + 1, dim)), 0)
        eps.append({"distances": d.tolist(), "latents": x.tolist(), "x_goal": x[-1].tolist()})
    final = np.array([e["distances"][-1] for e in eps])
    return {"controller": controller, "axes": list(range(dim)), "episodes": eps, "success_rate": (final < 0.03).mean()}


def _frames(n: int, size: int = 8) -> np.ndarray:
    return RNG.integers(0, 255, (n, size, size, 3), dtype=np.uint8)


def _latent(n: int = 100):
    positions = RNG.uniform(-0.3, 0.3, (n, 2))
    return positions @ np.array([[2.0, 0.3], [-0.2, 3.0]]), positions


# ----------------------------------------------------------------------------------- the figures


def test_latent_and_control_figures_of_a_run(saved, tmp_path):
    x, positions = _latent()
    named = f"vae on point_mass ({plots.seed_text(training=31, data=31, held_out=1)})"
    plots.latent_scatter(x, positions, tmp_path / "latent_space.png", named, (0, 1), names=("x", "y"))
    matches = [{"coordinate": "x", "axis": 0, "correlation": 0.99}, {"coordinate": "y", "axis": 1, "correlation": 0.98}]
    plots.latent_vs_true(x, positions, matches, ("x", "y"), tmp_path / "latent_vs_true.png", title=named)
    g = np.linspace(-0.3, 0.3, 9)
    plots.fold_map(RNG.uniform(-1, 2, (9, 9)), g, g, ("theta1", "theta2"), tmp_path / "fold_map.png", named)
    results = {"P": _control_result("P"), "PID": _control_result("PID")}
    plots.convergence(
        results, 0.03, tmp_path / "convergence.png", "true distance to goal (m)", title=f"vae, run seed_31 ({SEEDS})"
    )
    plots.latent_trajectories(
        results["PID"], tmp_path / "trajectories_PID.png", model="vae", env="reacher", seeds=SEEDS
    )
    plots.frame_rows([("real I_t", _frames(10)), ("reconstruction", _frames(10))], tmp_path / "rec.png", title=named)
    plots.frame_grid(_frames(12), tmp_path / "demo.png", cols=6, title="point_mass: demonstration 0 (data seed 3)")
    check(saved, 7)
    pdfs_beside_pngs(tmp_path)


def test_compare_figures(saved, tmp_path):
    models = ["newtonian", "full-newtonian", "e2c", "vae"]
    seeds = [31, 32, 33]
    controls = {
        m: [{"P": _control_result("P"), "PID": _control_result("PID"), "MPC": _control_result("MPC")} for _ in seeds]
        for m in models
    }
    compare._convergence_figures(
        tmp_path, controls, 0.03, "point_mass", "m", seeds, "test goals", data_seed=31, control_seed=2718
    )
    runs = []
    for m in models:
        run = tmp_path / m / "seed_31"
        x, positions = _latent()
        (run / "eval").mkdir(parents=True)
        np.savez(run / "eval" / plots.LATENT_POINTS, x=x, positions=positions, axes=[0, 1], names=["x", "y"])
        runs.append(run)
    compare._latent_spaces(runs, models, tmp_path / "latent_spaces.png", "point_mass: latents (training seed 31)")
    check(saved, 3)
    pdfs_beside_pngs(tmp_path)
    pid = saved[0][0]
    legend = [t.get_text() for leg in pid.legends for t in leg.get_texts()]
    assert "PID (mean over training seeds 31, 32, 33)" in legend  # which runs the lines are
    bars = [ax for ax in saved[2][0].axes if _colorbar(ax)]
    assert len(bars) == 2  # one colour key per true coordinate, shared by the models' panels


def test_dmp_figures(saved, tmp_path):
    env = SimpleNamespace(name="point_mass", position_names=["x", "y"])
    demo = np.cumsum(RNG.normal(size=(11, 2)), 0)
    executed = [{"latents": demo + 0.1 * RNG.normal(size=demo.shape), "positions": demo / 10} for _ in range(4)]
    rows = [{"start_offset": d, "rms_m": 0.01} for d in (0.0, 0.0, 0.05, 0.05)]
    seeds = plots.seed_text(training=0, data=0, dmp=3)
    dmp_plots.path_figure(tmp_path / "paths.png", env, demo, demo / 10, executed, rows, (0, 1), "vae", seeds=seeds)
    dmp_plots.frame_strip(tmp_path / "frames.png", _frames(11), 0.1, n=10, name="vae", seeds=seeds)
    check(saved, 2)
    pdfs_beside_pngs(tmp_path)
    lines = saved[0][0].axes[1].lines
    moved = {line.get_color(): line for line in lines if line.get_linestyle() != "None" and len(line.get_xdata()) > 1}
    zero, five = (moved[dmp_plots._offset_style(k, 2)["color"]] for k in (0, 1))
    assert zero.get_zorder() > five.get_zorder() and zero.get_linestyle() != five.get_linestyle()  # 0 cm on top


def test_imitation_and_standin_figures(saved, tmp_path):
    import torch

    k = 3
    grid = RNG.integers(0, k, (20, 20))
    extent = (-2.0, 2.0, -2.0, 2.0)
    demos = [np.cumsum(RNG.normal(scale=0.2, size=(12, 2)), 0) for _ in range(2)]
    labels = [RNG.integers(0, k, 11) for _ in demos]
    goals = RNG.uniform(-1.5, 1.5, (k, 2))
    named = f"newtonian on reacher ({plots.seed_text(training=0, data=0, demos=5, imitation=0)})"
    captions = [f"goal {j}: ball {j}\nP-law ends 1.0 cm off" for j in range(k)]
    ip.goals_figure(tmp_path / "goals.png", grid, extent, demos, labels, goals, _frames(k), captions, f"{named}: MDN")
    panels = [(f"{m}, clean", [np.cumsum(RNG.normal(size=(10, 2)), 0) for _ in range(3)]) for m in ("sp", "lstm")]
    ip.rollouts_figure(tmp_path / "rollouts.png", panels, grid, extent, goals, title=f"{named}: rollouts")
    ip.segmentation_figure(tmp_path / "seg.png", _frames(30), RNG.integers(0, k, 30), f"{named}: demonstration 0")
    episodes = SimpleNamespace(frames=_frames(12)[None])
    ip.goal_frames_figure(tmp_path / "goal_frames.png", episodes, [(0, 2), (0, 5), (0, 9)], title=named)
    model = SimpleNamespace(decode=lambda x: torch.zeros(len(x), 3, 8, 8))
    true = RNG.integers(0, 6, 19)
    standin._figure(
        tmp_path / "standin.png", model, np.zeros((6, 3)), {j: j for j in range(6)}, true, true, None, seed=1
    )
    check(saved, 5)
    pdfs_beside_pngs(tmp_path)


@pytest.mark.slow
def test_figures_of_a_run_name_its_seeds(saved, tiny_pm_run):
    """Through the callers that build the titles from the run's config: evaluation and control."""
    from newtonian_vae import workflow
    from newtonian_vae.control.pid import PIDGains

    workflow.evaluate_run(tiny_pm_run, episodes=2, steps=10, seed=5, device="cpu")
    workflow.control_run(tiny_pm_run, [PIDGains()], episodes=2, steps=3, seed=7)
    check(saved, len(saved))
    assert len(saved) >= 5  # latent, latent vs true, reconstructions, convergence, trajectories
    for fig, _ in saved:
        title = " ".join([fig.get_suptitle(), *(ax.get_title() for ax in fig.axes)])
        assert "data seed" in title and "training seed" in title, title
    pdfs_beside_pngs(tiny_pm_run / "eval")
    pdfs_beside_pngs(tiny_pm_run / "control")
    assert (tiny_pm_run / "eval" / plots.LATENT_POINTS).is_file()
