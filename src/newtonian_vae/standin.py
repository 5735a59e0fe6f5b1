"""A labelled stand-in for the paper's PR2 experiment (Appendix B, Fig. 6), end to end.

Fetch's arm is driven through six reach targets in a hexagon by a scripted P-law, ~836 frames in
one episode; the frames and actions are exported as a Minari dataset **without states**, then
imported (``nvae import --minari``), trained with the small-data preset (``nvae train --preset
small-data``: A = 0, B = 0, C = 1, KL to N(0, 1); the last 100 + 100 frames held out), and
segmented by the mixture of P-controllers with the batch-wise entropy term (6 components), fitted
in the latent's action-aligned chart with the gain floor in recorded units and 32 starts
(:data:`DEFAULT_FIT`; the paper's fit of the same run, :data:`PAPER_FIT`, is reported beside it). The
true gripper positions, targets and segment labels are kept aside for scoring only:

* ``goal_errors_m``: for each goal (matched one to one to the targets), the distance from the
  true gripper position of the training frame whose coordinates are nearest the goal to its target;
* ``segment_accuracy``: the share of the 100 test frames whose most responsible component
  (given the frame's coordinates and action) is the one matched to the target being approached.

    python benchmarks/recorded_standin.py --seed S --json PATH [--epochs E] [--out DIR]

(``benchmarks/recorded_standin.py`` and ``nvae reproduce`` run :func:`main`.)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .data.episodes import load
from .data.importer import import_minari
from .envs import make
from .errors import UserError
from .imitation.demos import latent_frame
from .imitation.mdn import MDNConfig
from .imitation.segment import CHARTS, fit_segmentation
from .io import check_output, check_result_file
from .provenance import stamped
from .reports import StandinReport
from .settings import resolve
from .train.run_files import load_model
from .workflow import run_training

#: The demonstrator is a P-law on the gripper position, ``u = KP (target - p)`` (``KV`` damps with the
#: hidden speed of Fetch's target integrator). With ``KV > 0`` the first actions of every segment
#: are not a P-law in position (the hidden speed term), and the segmentation put them in the
#: previous segment (measured: docs/recorded.md, "Why the paper's fit misses, measured").
RADIUS, FRAMES, KP, KV = 0.10, 836, 4.0, 0.0
#: A target counts as reached within this distance; the arm then dwells there for DWELL steps.
REACHED, DWELL, MAX_SEGMENT = 0.012, 3, 40


def hexagon(center: np.ndarray, phase: float) -> np.ndarray:
    angles = phase + np.arange(6) * np.pi / 3
    return center[None, :3] + RADIUS * np.stack([np.cos(angles), np.sin(angles), np.zeros(6)], 1)


def scripted_episode(seed: int):
    """Frames ``(FRAMES, 64, 64, 3)``, actions ``(FRAMES - 1, 4)``, true gripper positions, the
    label (target being approached) of every action, and the targets."""
    rng = np.random.default_rng(seed)
    env = make("fetch")
    try:
        targets = hexagon(env.center, rng.uniform(0, np.pi / 3))
        start = np.concatenate([targets[0], [0.05]])
        frames, positions = [env.set_state(np.concatenate([start, np.zeros(4)]))], [env.position()]
        actions, labels = [], []
        k, steps_in_segment, dwell = 1, 0, 0
        while len(frames) < FRAMES:
            s = env.state()
            u = np.zeros(4)
            u[:3] = np.clip(KP * (targets[k] - s[:3]) - KV * s[4:7], -1, 1)
            actions.append(u)
            labels.append(k)
            frames.append(env.step(u))
            positions.append(env.position())
            steps_in_segment += 1
            if np.linalg.norm(env.position()[:3] - targets[k]) < REACHED or steps_in_segment >= MAX_SEGMENT:
                dwell += 1
            if dwell > DWELL:
                k, steps_in_segment, dwell = (k + 1) % 6, 0, 0
    finally:
        env.close()
    return np.asarray(frames), np.asarray(actions, np.float32), np.asarray(positions), np.asarray(labels), targets


def export_minari(frames, actions, root: Path, dataset_id: str) -> None:
    import gymnasium as gym
    import minari
    from minari.data_collector.episode_buffer import EpisodeBuffer

    os.environ["MINARI_DATASETS_PATH"] = str(root.resolve())
    n = len(actions)
    buffer = [
        EpisodeBuffer(
            id=0,
            observations=frames,
            actions=actions,
            rewards=np.zeros(n),
            terminations=np.zeros(n, bool),
            truncations=np.zeros(n, bool),
            infos={},
        )
    ]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no environment spec: recorded data
        minari.create_dataset_from_buffers(
            dataset_id,
            buffer,
            observation_space=gym.spaces.Box(0, 255, frames.shape[1:], np.uint8),
            action_space=gym.spaces.Box(-1, 1, actions.shape[1:], np.float32),
            description="Fetch arm moving between six targets in a hexagon (scripted); frames and actions only",
        )


def score(
    run: Path,
    data: Path,
    positions,
    labels,
    targets,
    seed: int,
    entropy_weight: float,
    out: Path,
    min_gain_unit: str,
    chart: str = "latent",
    restarts: int = 8,
) -> dict:
    """Fit the mixture to the training and validation frames and score it on the test frames.
    ``chart``: ``latent``, the P-laws in the latent itself (the paper); ``action``, in the latent's
    action-aligned chart (:mod:`.imitation.chart`, fitted on the same frames)."""
    import torch
    from scipy.optimize import linear_sum_assignment

    model, cfg, state = load_model(run)
    episodes = load(data)
    torch.set_num_threads(1)
    x = model.encode_mean(torch.from_numpy(episodes.frames[0])).numpy().astype(np.float64)
    u = episodes.actions[0].astype(np.float64)
    center, scale = latent_frame(state["latent_stats"])
    n_train = len(x) - cfg.train.val_frames - cfg.train.test_frames
    fit_end = n_train + cfg.train.val_frames  # the MDN is fitted on the frames the model trained and validated on
    if chart not in CHARTS:
        raise UserError(f"--chart must be one of {', '.join(CHARTS)}, got {chart!r}")
    mdn_cfg = MDNConfig(
        components=6, entropy_weight=entropy_weight, seed=seed, min_gain_unit=min_gain_unit, restarts=restarts
    )
    # Each goal stands for the true position of the training frame whose coordinates are nearest to it.
    seg = fit_segmentation([x], [u], [fit_end], center, scale, mdn_cfg, chart, near_frames=[n_train])
    mdn, coords, fit_seconds = seg.mdn, seg.coords[0], seg.fit_seconds
    goals = mdn.goals_latent()
    nearest = [t for _, t in seg.nearest]
    stand_for = positions[nearest, :3]
    cost = np.linalg.norm(stand_for[:, None] - targets[None], axis=-1)
    rows, cols = linear_sum_assignment(cost)
    target_of = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    goal_errors = [float(cost[r, target_of[r]]) for r in range(6)]
    test = np.arange(fit_end, len(x) - 1)
    resp = mdn.responsibilities(coords[test], u[test])
    predicted = np.array([target_of[c] for c in resp.argmax(1)])
    accuracy = float(np.mean(predicted == labels[test]))
    # one figure per fit, so a second fit of the same run does not replace the first's
    suffix = "".join(f"_{v}" for v, paper in ((chart, "latent"), (min_gain_unit, "bound")) if v != paper)
    suffix += f"_r{restarts}" if restarts != MDNConfig.restarts else ""
    figure = _figure(
        out / f"standin_segmentation{suffix}.png",
        model,
        goals if chart == "latent" else x[nearest],  # a chart's goal is drawn as its nearest training frame
        target_of,
        predicted,
        labels[test],
        episodes.frames[0][test],
        "goals decoded" if chart == "latent" else "goals (each one's nearest training frame, decoded)",
        seed=seed,
    )
    return {
        "goal_errors_m": [goal_errors[r] for r in sorted(target_of, key=target_of.get)],
        "segment_accuracy": accuracy,
        "test_frames": len(test),
        "mdn_fit_seconds": fit_seconds,
        "goal_components_by_target": [r for r in sorted(target_of, key=target_of.get)],
        "figure": str(figure),
    }


def _figure(
    path: Path,
    model,
    goals,
    target_of,
    predicted,
    true,
    frames,
    drawn: str = "goals decoded",
    *,
    seed: int | None = None,
) -> Path:
    """The MDN's goals decoded and the held-out frames segmented; ``seed``: the stand-in's (targets,
    training and fit), named in the title."""
    import torch
    from matplotlib.lines import Line2D

    from .eval.plots import OKABE_ITO, PAGE_IN, plt, save_figure, wrap

    colors = OKABE_ITO[:6]
    with torch.no_grad():
        images = model.decode(torch.as_tensor(goals, dtype=torch.float32)).clamp(0, 1).movedim(1, -1).numpy()
    fig = plt.figure(figsize=(PAGE_IN, 3.6))
    for n in range(6):
        ax = fig.add_axes([0.02 + n * 0.163, 0.5, 0.14, 0.3])
        t = target_of[n]
        ax.imshow(images[n])
        ax.set_title(f"component {n}:\ngoal of target {t}", fontsize=7, color=colors[t])
        ax.axis("off")
    ax = fig.add_axes([0.08, 0.12, 0.62, 0.26])
    ax.scatter(np.arange(len(true)), true, c=[colors[t] for t in true], s=18, marker="s")
    ax.scatter(np.arange(len(true)), predicted + 0.25, c=[colors[t] for t in predicted], s=8)
    ax.set_xlabel(f"held-out test frame, {len(true)} in time order (frame index)")
    ax.set_ylabel("target (index)")
    ax.set_yticks(range(6))
    keys = [  # grey keys: the points are coloured by target
        Line2D([], [], color="0.3", marker="s", ms=6, ls="", label="true target"),
        Line2D([], [], color="0.3", marker="o", ms=4, ls="", label="segmented (drawn +0.25)"),
    ]
    ax.legend(handles=keys, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # clear of the points
    ax.set_title(f"segmentation of the test frames: {100 * np.mean(predicted == true):.0f}% agree")
    who = "Fetch stand-in" + (f" (seed {seed}: targets, training and MDN fit)" if seed is not None else "")
    fig.suptitle(
        wrap(
            f"{who}: the MDN's six {drawn} (top) and the held-out frames segmented by the most likely component "
            "(bottom); colour: target",
            PAGE_IN,
        ),
        y=0.99,
    )
    save_figure(fig, path)
    return path


#: The paper's fit: P-laws in the latent, the gain floor in bound units, ``MDNConfig``'s 8 starts.
PAPER_FIT = {"chart": "latent", "min_gain_unit": "bound", "restarts": 8}
#: The stand-in's fit (chosen on validation seeds 1 and 2, docs/recorded.md): the action-aligned
#: chart, the floor in units of the recorded actions, 32 starts.
DEFAULT_FIT = {"chart": "action", "min_gain_unit": "recorded", "restarts": 32}


def run_standin(
    seed: int,
    out: Path,
    epochs: int = 300,
    entropy_weight: float = 1.0,
    min_gain_unit: str = DEFAULT_FIT["min_gain_unit"],
    log=print,
    chart: str = DEFAULT_FIT["chart"],
    restarts: int = DEFAULT_FIT["restarts"],
) -> dict:
    """Record, export, import, train and segment in ``out / f"seed_{seed}"``; each finished phase
    is reused. The import and the training are those of ``nvae import SRC --minari --dt 0.1`` and
    ``nvae train DATA --preset small-data --epochs EPOCHS --seed SEED``, called as library functions."""
    out = Path(out) / f"seed_{seed}"
    out.mkdir(parents=True, exist_ok=True)
    seconds = {}
    t0 = time.time()
    frames, actions, positions, labels, targets = scripted_episode(seed)
    labels = np.concatenate([labels, labels[-1:]])
    np.savez(out / "truth.npz", positions=positions, labels=labels, targets=targets)  # scoring only
    seconds["record"] = time.time() - t0
    t0 = time.time()
    dataset = f"standin/fetch-hexagon-seed{seed}-v0"
    root = out / "minari"
    if not (root / dataset).exists():
        export_minari(frames, actions, root, dataset)
    data = out / "data"
    if not (data / "episodes.npz").exists():
        data.mkdir(parents=True, exist_ok=True)
        import_minari(str(root / dataset), 0.1, None, None).save(data / "episodes.npz")
    seconds["export_import"] = time.time() - t0
    t0 = time.time()
    run = out / "run"
    log(f"training the small-data model for {epochs} epochs on {len(frames)} frames")
    episodes = load(data, mmap=True)
    cfg = resolve(
        env=episodes.env, dt=episodes.dt, action_dim=episodes.action_dim, image_size=episodes.image_size,
        data=str(data.resolve()), preset="small-data",
        flags={"train.epochs": epochs, "train.seed": seed, "train.device": "cpu"},
    ).config  # fmt: skip
    run_training(run, episodes, cfg, progress=False, log=log)
    seconds["train"] = time.time() - t0
    t0 = time.time()
    result = score(run, data, positions, labels, targets, seed, entropy_weight, out, min_gain_unit, chart, restarts)
    fit = {"chart": chart, "min_gain_unit": min_gain_unit, "restarts": restarts}
    paper = None
    if fit != PAPER_FIT:
        p = score(run, data, positions, labels, targets, seed, entropy_weight, out, **PAPER_FIT)
        paper = {k: p[k] for k in ("goal_errors_m", "segment_accuracy", "figure")} | PAPER_FIT
    seconds["segment"] = time.time() - t0
    return {
        "frames": int(len(frames)),
        **result,
        "seed": seed,
        "epochs": epochs,
        "entropy_weight": entropy_weight,
        **fit,
        "paper_fit": paper,
        "seconds": seconds,
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
        },
    }


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    p.add_argument("--seed", type=int, default=0, help="seed of the targets' placement, training and the fit")
    p.add_argument("--json", type=Path, required=True, help="where to write the result")
    p.add_argument("--out", type=Path, default=Path("runs/standin"), help="working directory")
    p.add_argument("--epochs", type=int, default=300, help="training epochs (the paper: 300)")
    p.add_argument("--entropy-weight", type=float, default=1.0, help="weight of L^ENT in the MDN fit")
    p.add_argument(
        "--min-gain-unit",
        choices=("bound", "recorded"),
        default=DEFAULT_FIT["min_gain_unit"],
        help="unit of the MDN's gain floor: the action bound (the paper's fit), or the largest recorded |action| "
        "per coordinate (MDNConfig.min_gain_unit; docs/recorded.md)",
    )
    p.add_argument(
        "--chart",
        choices=("latent", "action"),
        default=DEFAULT_FIT["chart"],
        help="the MDN's coordinates: the latent (the paper), or its action-aligned chart (imitation.chart)",
    )
    p.add_argument(
        "--fit-starts",
        dest="restarts",
        type=int,
        default=DEFAULT_FIT["restarts"],
        help="starts of the MDN fit (MDNConfig: 8)",
    )
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        check_output(args.json, "--json", folder=False)
        check_result_file(args.json, "standin")
        if args.restarts < 1:
            raise UserError(f"--fit-starts must be at least 1, got {args.restarts}")
        result = run_standin(
            args.seed,
            args.out,
            args.epochs,
            args.entropy_weight,
            args.min_gain_unit,
            chart=args.chart,
            restarts=args.restarts,
        )
    except UserError as e:
        print(f"standin: error: {e}", file=sys.stderr)
        return 2
    StandinReport.model_validate(stamped(result)).write(args.json, "standin")
    print(json.dumps({k: result[k] for k in ("frames", "goal_errors_m", "segment_accuracy", "seconds")}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
