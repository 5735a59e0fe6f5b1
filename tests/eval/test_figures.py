"""Every figure the plotting modules write reads without the docs: a title, axis
labels on every data axes, a legend wherever an axes has several labelled series (naming every
marker it draws), a labelled colour bar for every colour-coded value, colour maps that colour-blind
readers can read, units on the distance axis of convergence plots, and the model and environment in
the title of trajectory plots. Each figure is read from its matplotlib objects as it is saved
(``Figure.savefig`` is wrapped), the plotting functions being called with small synthetic inputs
the way their callers call them."""

from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest
from matplotlib.collections import Collection, PathCollection
from matplotlib.colors import ListedColormap, to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from newtonian_vae import compare, standin
from newtonian_vae.envs.reacher import BALL_COLORS
from newtonian_vae.eval import imitation_plots as ip
from newtonian_vae.eval import plots

matplotlib.use("Agg")

#: Colour maps a colour-blind reader cannot read (red-green or rainbow-like).
UNREADABLE_CMAPS = {
    "jet",
    "hsv",
    "rainbow",
    "gist_rainbow",
    "nipy_spectral",
    "gist_ncar",
    "prism",
    "flag",
    "brg",
    "RdYlGn",
    "RdYlBu",
    "Spectral",
    "turbo",
    "gist_stern",
    "terrain",
}
#: The reacher's balls: red, green, blue.
BALLS_RGB = [tuple(float(v) for v in rgba.split()[:3]) for rgba in BALL_COLORS]


@pytest.fixture
def saved(monkeypatch) -> list[Figure]:
    """The figures saved while the test runs, in order."""
    figures = []

    def spy(fig, *args, **kwargs):  # read, not drawn: the machine's cores are for training
        if not any(f is fig for f in figures):  # once per figure: each is saved as a PNG and a PDF
            figures.append(fig)

    monkeypatch.setattr(Figure, "savefig", spy)
    return figures


def _is_colorbar(ax) -> bool:
    return getattr(ax, "_colorbar", None) is not None


def _is_picture(ax) -> bool:
    """An image shown as a picture (a frame, a decoded goal): no ticks, nothing plotted on it."""
    plotted = ax.lines or ax.collections
    return bool(ax.images) and not plotted and not len(ax.get_xticks()) and not len(ax.get_yticks())


def _shown(fig) -> list:
    return [ax for ax in fig.axes if not _is_colorbar(ax) and ax.has_data()]


def _data_axes(fig) -> list:
    return [ax for ax in _shown(fig) if ax.axison and not _is_picture(ax)]


def _labelled(ax) -> list:
    artists = [*ax.lines, *ax.collections, *ax.patches]
    return [a for a in artists if a.get_label() and not a.get_label().startswith("_")]


def _legends(ax, fig) -> list:
    return [leg for leg in [ax.get_legend(), *fig.legends] if leg is not None]


def _marker(artist):
    if isinstance(artist, Line2D) and artist.get_marker() not in (None, "None", "", " "):
        return "o" if artist.get_marker() in ("o", ".") else str(artist.get_marker())
    if isinstance(artist, PathCollection):  # a scatter's points: keyed by any point marker
        return "o"
    return None


def _shared_label(ax, which: str) -> str:
    """``ax``'s label on axis ``which``, else that of a panel sharing the axis (labelled once)."""
    shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
    labels = [a.get_xlabel() if which == "x" else a.get_ylabel() for a in [ax, *shared.get_siblings(ax)]]
    return next((label for label in labels if label), "")


def problems(fig) -> list[str]:
    """What a reader of ``fig`` would have to look up elsewhere."""
    found = []
    if not fig.get_suptitle() and not all(ax.get_title() for ax in _shown(fig)):
        found.append("no figure title, and an axes without a title")
    for ax in _data_axes(fig):
        name = ax.get_title() or fig.get_suptitle() or "an axes"
        if not (_shared_label(ax, "x") or fig.get_supxlabel()):
            found.append(f"{name!r}: no x label")
        if not (_shared_label(ax, "y") or fig.get_supylabel()):
            found.append(f"{name!r}: no y label")
        labelled, legends = _labelled(ax), _legends(ax, fig)
        if len(labelled) > 1 and not legends:
            found.append(f"{name!r}: {len(labelled)} labelled series and no legend")
        keyed = {t.get_text() for leg in legends for t in leg.get_texts()}
        missing = sorted({a.get_label() for a in labelled} - keyed) if legends else []
        if missing:
            found.append(f"{name!r}: not in the legend: {missing}")
        if legends:  # a marker drawn on a keyed axes has an entry in the key
            handles = [h for leg in legends for h in leg.legend_handles]
            keyed_markers = {_marker(h) for h in handles}
            drawn = {_marker(a) for a in [*ax.lines, *ax.collections]} - {None}
            if not drawn <= keyed_markers:
                found.append(f"{name!r}: markers {sorted(drawn - keyed_markers)} not in the legend")
        for m in [*ax.images, *ax.collections]:
            if m.get_array() is None:
                if isinstance(m, Collection) and _red_green(m.get_facecolors()):
                    found.append(f"{name!r}: points coloured on a red-green scale")
                continue
            cmap = m.get_cmap()
            if cmap.name in UNREADABLE_CMAPS or cmap.name.removesuffix("_r") in UNREADABLE_CMAPS:
                found.append(f"{name!r}: colour map {cmap.name} is unreadable to colour-blind readers")
            categorical = isinstance(cmap, ListedColormap) and cmap.N <= 16
            if not categorical and getattr(m, "colorbar", None) is None:
                found.append(f"{name!r}: colour-coded values without a colour bar")
            elif not categorical and not (m.colorbar.ax.get_ylabel() or m.colorbar.ax.get_xlabel()):
                found.append(f"{name!r}: colour bar without a label")
            elif categorical and not legends:
                found.append(f"{name!r}: colour-coded categories without a legend")
    return found


def _red_green(colors: np.ndarray) -> bool:
    """Per-point colours that vary in red and green at zero blue, as the paper's Fig. 2 colouring."""
    return len(colors) > 2 and np.ptp(colors[:, 0]) > 0.2 and np.ptp(colors[:, 1]) > 0.2 and colors[:, 2].max() < 0.05


def assert_readable(figures: list[Figure], expected: int) -> None:
    assert len(figures) == expected
    found = {i: problems(fig) for i, fig in enumerate(figures)}
    assert not any(found.values()), found


# ----------------------------------------------------------------------------------- synthetic inputs

RNG = np.random.default_rng(0)


def _control_result(controller: str, episodes: int = 4, steps: int = 6, dim: int = 2, scale: float = 1.0) -> dict:
    eps = []
    for _ in range(episodes):
        d = scale * np.exp(-np.linspace(0, 3, steps + 1)) * RNG.uniform(0.5, 1.5)
        x = np.cumsum(RNG.normal(size=(steps + 1, dim)), 0)
        eps.append({"distances": d.tolist(), "latents": x.tolist(), "x_goal": x[-1].tolist()})
    final = np.array([e["distances"][-1] for e in eps])
    return {
        "controller": controller,
        "axes": list(range(dim)),
        "episodes": eps,
        "steps": steps,
        "success_rate": float((final < 0.05).mean()),
    }


def _frames(n: int, size: int = 8) -> np.ndarray:
    return RNG.integers(0, 255, (n, size, size, 3), dtype=np.uint8)


def _latent(n: int = 200):
    positions = RNG.uniform(-0.3, 0.3, (n, 2))
    x = positions @ np.array([[2.0, 0.3], [-0.2, 3.0]]) + 0.01 * RNG.normal(size=(n, 2))
    return x, positions


def _imitation(components: int = 3):
    grid = RNG.integers(0, components, (20, 20))
    extent = (-2.0, 2.0, -2.0, 2.0)
    demos = [np.cumsum(RNG.normal(scale=0.2, size=(12, 2)), 0) for _ in range(2)]
    labels = [RNG.integers(0, components, 11) for _ in demos]
    goals = RNG.uniform(-1.5, 1.5, (components, 2))
    return grid, extent, demos, labels, goals


# ----------------------------------------------------------------------------------- the figures


def test_latent_figures_read_without_the_docs(saved, tmp_path):
    x, positions = _latent()
    plots.latent_scatter(x, positions, tmp_path / "a.png", "vae on point_mass: latent", (0, 1), names=("x", "y"))
    plots.latent_scatter(x[:, :1], positions, tmp_path / "b.png", "vae on point_mass: latent", (0,), names=("x", "y"))
    matches = [{"coordinate": "x", "axis": 0, "correlation": 0.99}, {"coordinate": "y", "axis": 1, "correlation": 0.98}]
    plots.latent_vs_true(x, positions, matches, ("x", "y"), tmp_path / "c.png", title="vae on point_mass")
    g0 = g1 = np.linspace(-0.3, 0.3, 9)
    plots.fold_map(RNG.uniform(-1, 2, (9, 9)), g0, g1, ("x", "y"), tmp_path / "d.png", "vae: folded on 30%")
    assert_readable(saved, 4)
    bars = [ax.get_ylabel() or ax.get_xlabel() for ax in saved[0].axes if _is_colorbar(ax)]
    assert bars == ["true x (m)", "true y (m)"]  # values and units of what the colour shows


def test_position_units():
    assert [plots.position_unit(n) for n in ("x", "y", "z", "opening", "theta1", "theta2")] == ["m"] * 4 + ["rad"] * 2


def test_frame_figures_read_without_the_docs(saved, tmp_path):
    plots.frame_rows([("real I_t", _frames(5)), ("reconstruction", _frames(5))], tmp_path / "a.png")
    plots.frame_grid(_frames(12), tmp_path / "b.png", cols=5)
    assert_readable(saved, 2)


def test_convergence_reads_without_the_docs_and_gives_its_unit_and_run(saved, tmp_path):
    results = {"P": _control_result("P"), "PID": _control_result("PID"), "MPC": _control_result("MPC")}
    plots.convergence(results, 0.03, tmp_path / "a.png", "true distance to goal (m)", title="vae on point_mass, seed 0")
    assert_readable(saved, 1)
    ax = saved[0].axes[0]
    assert "(m)" in ax.get_ylabel() and "vae on point_mass, seed 0" in ax.get_title()


def test_latent_trajectories_name_the_model_and_environment(saved, tmp_path):
    plots.latent_trajectories(_control_result("PID"), tmp_path / "a.png", model="e2c", env="reacher")
    plots.latent_trajectories(_control_result("PID", dim=1), tmp_path / "b.png", model="e2c", env="reacher")
    assert_readable(saved, 2)
    assert all(fig.axes[0].get_title().startswith("e2c on reacher: PID trajectories") for fig in saved)


def test_dmp_figures_read_without_the_docs_and_name_the_model_and_environment(saved, tmp_path):
    from newtonian_vae.eval import dmp_plots

    env = SimpleNamespace(name="point_mass", position_names=["x", "y"])
    demo = np.cumsum(RNG.normal(size=(11, 2)), 0)
    executed = [{"latents": demo + RNG.normal(size=demo.shape), "positions": demo / 10} for _ in range(4)]
    rows = [{"start_offset": d, "rms_m": 0.01} for d in (0.0, 0.0, 0.05, 0.05)]
    dmp_plots.path_figure(tmp_path / "a.png", env, demo, demo / 10, executed, rows, (0, 1), "vae on point_mass")
    dmp_plots.frame_strip(tmp_path / "b.png", _frames(11), 0.1, n=5, name="vae on point_mass")
    assert_readable(saved, 2)
    assert all(fig.get_suptitle().startswith("vae on point_mass: ") for fig in saved)


@pytest.mark.parametrize("seeds", [1, 2])
def test_compare_figures_read_without_the_docs(saved, tmp_path, seeds):
    models = ["newtonian", "full-newtonian", "fixed-newtonian", "e2c", "vae", "pixel"]
    controls = {
        m: [
            {
                "P": _control_result("P"),
                "PID": _control_result("PID"),
                **({"MPC": _control_result("MPC")} if m in compare.MPC_MODELS else {}),
            }
            for _ in range(seeds)
        ]
        for m in models
    }
    compare._convergence_figures(tmp_path, controls, 0.03, "point_mass", "m", list(range(seeds)), "test goals")
    images = []
    for m in models:
        images.append(tmp_path / f"{m}.png")
        matplotlib.pyplot.imsave(images[-1], _frames(1, 16)[0])
    compare._tile(images, models, tmp_path / "latent_spaces.png", title="point_mass: latents")
    assert_readable(saved, 3)
    for fig in saved[:2]:  # PID (with MPC), then P
        assert "(m)" in fig.get_supylabel() and "point_mass" in fig.get_suptitle()
        assert f"{seeds} training seed(s)" in fig.get_suptitle()
        panels = _data_axes(fig)
        assert [ax.get_title().split("\n")[0] for ax in panels] == models  # one panel per model: six do not overlap
        assert len({ax.get_ylim() for ax in panels}) == 1  # on shared axes
    assert "newtonian MPC" not in str(saved[1].get_suptitle())


def test_compare_gives_the_unit_of_each_environment():
    assert compare._distance_unit("point_mass") == "m"
    assert compare._distance_unit("reacher") == "largest joint error / joint range"


def test_imitation_figures_read_without_the_docs(saved, tmp_path):
    grid, extent, demos, labels, goals = _imitation()
    captions = [f"goal {k}: ball {k}" for k in range(len(goals))]
    ip.goals_figure(
        tmp_path / "goals.png",
        grid,
        extent,
        demos,
        labels,
        goals,
        _frames(len(goals)),
        captions,
        "newtonian on reacher: MDN of 3 P-controllers on 1 demonstration(s)",
    )
    panels = [
        ("switching-p, clean", [np.cumsum(RNG.normal(size=(10, 2)), 0) for _ in range(3)]),
        ("lstm, clean", [np.cumsum(RNG.normal(size=(10, 2)), 0) for _ in range(3)]),
    ]
    ip.rollouts_figure(tmp_path / "rollouts.png", panels, grid, extent, goals, title="newtonian on reacher: rollouts")
    ip.segmentation_figure(tmp_path / "seg.png", _frames(30), RNG.integers(0, 3, 30), "demonstration 0")
    assert_readable(saved, 3)
    assert saved[1].get_suptitle().startswith("newtonian on reacher")


def test_goal_colours_do_not_clash_with_the_balls(saved, tmp_path):
    grid, extent, demos, labels, goals = _imitation(components=6)
    captions = [f"goal {k}" for k in range(len(goals))]
    ip.goals_figure(tmp_path / "goals.png", grid, extent, demos, labels, goals, _frames(len(goals)), captions, "MDN")
    diamonds = [line for line in saved[0].axes[0].lines if line.get_marker() == "D"]
    assert len(diamonds) == len(goals)
    for line in diamonds:
        rgb = np.array(to_rgb(line.get_markerfacecolor()))
        assert min(np.linalg.norm(rgb - ball) for ball in BALLS_RGB) > 0.4, line.get_markerfacecolor()


def test_imitation_table_figures_name_the_model_environment_and_ball_colours(saved, tmp_path):
    import torch

    from newtonian_vae.imitation import table_figures

    grid, extent, demos, labels, goals = _imitation()
    mdn = SimpleNamespace(
        goals_latent=lambda: goals,
        pi=lambda x: np.eye(3)[np.argmin(np.linalg.norm(x[:, None] - goals[None], axis=-1), 1)],
    )
    sp = SimpleNamespace(mdn=mdn, fsm=SimpleNamespace(order=[2, 0, 1]), labels=labels)
    latent = SimpleNamespace(num_demos=len(demos), x=np.stack(demos))
    model = SimpleNamespace(decode=lambda x: torch.zeros(len(x), 3, 8, 8), parameters=lambda: iter([torch.zeros(1)]))
    report = [{"component": k, "ball": (k + 1) % 3, "end_effector_error": 0.01} for k in range(3)]
    episodes = SimpleNamespace(frames=_frames(12)[None])
    table_figures.goal_figures(tmp_path, sp, latent, episodes, model, report, 1, name="newtonian on reacher")
    rollouts = [SimpleNamespace(reward=2, latents=np.cumsum(RNG.normal(size=(10, 2)), 0)) for _ in range(3)]
    data = {"sp": sp, ("switching-p", 1, "clean"): rollouts, ("lstm", 1, "noisy"): rollouts}
    table_figures.rollout_figure(tmp_path, data, 1, name="newtonian on reacher")
    assert_readable(saved, 3)
    for fig in saved:
        assert "newtonian on reacher" in fig.get_suptitle() + " ".join(ax.get_title() for ax in fig.axes)
    captions = [ax.get_title() for ax in saved[0].axes[1:]]
    assert [c.split("\n")[0] for c in captions] == [
        "goal 0: ball 1 (green)",
        "goal 1: ball 2 (blue)",
        "goal 2: ball 0 (red)",
    ]
    named = [table_figures.BALL_NAMES[int(np.argmax(rgb))] for rgb in BALLS_RGB]  # the name of each ball's main channel
    assert named == ["red", "green", "blue"]


def test_standin_figure_reads_without_the_docs(saved, tmp_path):
    import torch

    model = SimpleNamespace(decode=lambda x: torch.zeros(len(x), 3, 8, 8), parameters=lambda: iter([torch.zeros(1)]))
    true = RNG.integers(0, 6, 19)
    predicted = np.where(RNG.uniform(size=19) < 0.8, true, (true + 1) % 6)
    standin._figure(
        tmp_path / "seg.png", model, np.zeros((6, 3)), {k: (k + 2) % 6 for k in range(6)}, predicted, true, _frames(19)
    )
    assert_readable(saved, 1)


@pytest.mark.slow
def test_evaluation_and_control_figures_of_a_run_read_without_the_docs(saved, tiny_pm_run):
    from newtonian_vae import workflow
    from newtonian_vae.control.pid import PIDGains

    workflow.evaluate_run(tiny_pm_run, episodes=2, steps=10, seed=0)
    result = workflow.control_run(tiny_pm_run, [PIDGains()], episodes=2, steps=3, seed=0)
    assert len(result["figures"]) == 2 and len(saved) >= 5  # latent, latent vs true, reconstructions, control
    assert_readable(saved, len(saved))
    for fig in saved:  # each names the model and the environment
        title = " ".join([fig.get_suptitle(), *(ax.get_title() for ax in fig.axes)])
        assert "newtonian on point_mass" in title, title
    assert "(m)" in saved[-2].axes[0].get_ylabel()  # the convergence plot's unit
