"""``nvae compare ENV``: the controllability contrast of section 6 (Figs. 2 and 4).

Trains (or reuses) every model on the same data with the same budget and seed, evaluates
each with the same code, runs P, PID and (for models with latent dynamics) MPC with CEM from
the same starts and goals, and writes a report directory::

    OUT/data/episodes.npz
    OUT/MODEL/...                   one run directory per model
    OUT/latent_spaces.png           Fig. 2: every model's latent, coloured by true position
    OUT/convergence_PID.png         Fig. 4: PID (K_p 8, K_i 2, K_d 0.5) per model, plus MPC
    OUT/convergence_P.png           P-only per model
    OUT/report.md, OUT/report.json  the table and the command lines
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import workflow
from .control.cem import CEMConfig
from .control.pid import PIDGains
from .errors import UserError  # noqa: E402
from .eval import plots
from .io import claim_folder, read_keyed, recorded_in, write_keyed, write_text  # noqa: E402
from .jobs import Launcher, map_runs  # noqa: E402
from .pipeline import collect_or_reuse, get_preset, run_config  # noqa: E402
from .protocol import (  # noqa: E402
    EVAL_SEED,
    P_GAINS,
    PID_GAINS,
    VALIDATION_CONTROL_SEED,
    goals_label,
    goals_role_error,
    run_dir,
)
from .provenance import code_version
from .reports import CompareReport, ModelResult, SeedResult, Stat
from .workflow import make_env

CONTROL_SEED = VALIDATION_CONTROL_SEED
#: Models that get MPC: those with latent dynamics (the paper applied MPC to E2C).
MPC_MODELS = ("newtonian", "e2c")


def _train_and_score(
    name: str, run: Path, episodes, data_path, p, seed, control_seed, device, log, eval_seed: int = EVAL_SEED
) -> tuple[SeedResult, dict]:
    """Train (or resume) model ``name`` in ``run``, evaluate its latent and run P, PID and (where it has
    latent dynamics) MPC from the goals of ``control_seed``: its row of the report and the control
    results per controller (for the convergence figures)."""
    log(f"{name} seed {seed}: training {p.epochs} epochs")
    _, summary = workflow.run_training(
        run, episodes, run_config(episodes, data_path, p, seed, device, model=name), log=log
    )
    ev = workflow.evaluate_run(run, p.eval_episodes, p.steps, eval_seed, device)
    gains, mpc = [PIDGains(8.0, 0.0, 0.0), PIDGains()], CEMConfig() if name in MPC_MODELS else None
    key = {
        "version": 1,
        "epochs": summary["epochs"],
        "episodes": p.control_episodes,
        "steps": p.control_steps,
        "seed": control_seed,
        "gains": [g.label() for g in gains],
        "mpc": None if mpc is None else vars(mpc),
    }
    ctl = _cached_control(run, key)
    if ctl is None:
        log(f"{name} seed {seed}: P, PID{' and MPC' if mpc else ''} control, {p.control_episodes} episodes")
        ctl = workflow.control_run(
            run, gains, p.control_episodes, p.control_steps, control_seed, device=device, mpc=mpc
        )
        _cache_control(run, key, ctl)
    else:
        log(f"{name} seed {seed}: reusing its control results ({run / 'control' / CONTROL_CACHE})")
    first = next(iter(ctl["controllers"].values()))
    row = SeedResult(
        seed=seed,
        correlations=ev["axes"],
        min_abs_correlation=ev["min_abs_correlation"],
        fold=ev.get("fold"),
        control_axes=first["axes"],
        control_signs=first["signs"],
        success={k: v["success_rate"] for k, v in ctl["controllers"].items()},
        mean_final_distance={k: v["mean_final_distance"] for k, v in ctl["controllers"].items()},
        task_precision={k: v.get("task_precision") for k, v in ctl["controllers"].items()},
        ms_per_step={k: 1e3 * v["seconds_per_step"] for k, v in ctl["controllers"].items()},
        train_seconds=summary["run_seconds"],
        epochs=summary["epochs"],
        warnings=summary["warnings"],
        threshold=ctl["threshold"],
        commands=[
            f"nvae train {data_path} --out {run} --model {name} --epochs {p.epochs} --kl-start {p.kl_start:g} "
            f"--kl-end {p.kl_end:g} --seed {seed}",
            f"nvae eval {run} --episodes {p.eval_episodes} --steps {p.steps} --seed {eval_seed}",
            f"nvae control {run} --episodes {p.control_episodes} --steps {p.control_steps} --seed {control_seed}"
            f" --gains {P_GAINS} --gains {PID_GAINS}" + (" --mpc" if name in MPC_MODELS else ""),
        ],
    )
    return row, ctl["controllers"]


#: P/PID/MPC results of a trained run, keyed by its epochs and the control settings: a second
#: ``nvae compare`` over finished runs (a resumed multi-seed contrast) does not run control again.
CONTROL_CACHE = "compare_control.json"


def _cached_control(run: Path, key: dict) -> dict | None:
    return read_keyed(run / "control" / CONTROL_CACHE, key)


def _cache_control(run: Path, key: dict, ctl: dict) -> None:
    write_keyed(run / "control" / CONTROL_CACHE, key, ctl)  # what ``nvae control --json`` writes


def _earlier_compare(folder: Path) -> dict | None:
    """The key an earlier release's compare folder recorded: its report's, or none for a folder that
    holds only the episodes its data step collected (or a user put there to share them)."""
    recorded = recorded_in("report.json", "env", "preset", "seed")(folder)
    if recorded is None and [p.name for p in folder.iterdir()] == ["data"]:
        return {} if [p.name for p in (folder / "data").iterdir()] == ["episodes.npz"] else None
    return recorded


def run_compare(
    env: str,
    out: Path,
    preset: str,
    seed: int,
    models,
    device: str = "cpu",
    log=print,
    seeds: int = 1,
    control_seed: int = CONTROL_SEED,
    epochs: int | None = None,
    episodes: int | None = None,
    jobs: int = 1,
    eval_seed: int = EVAL_SEED,
    goals_role: str | None = None,
    launcher: Launcher | None = None,
) -> CompareReport:
    """Every model in ``models`` trained on seeds ``seed .. seed + seeds - 1`` on the same data
    (collected with ``seed``), with the same budget and codec, scored on the same held-out rollouts
    (``eval_seed``) and goals (``control_seed``); ``jobs`` runs at a time (``jobs.map_runs``), or one job
    each through ``launcher``'s engine (its folder by default ``out/jobs``).
    ``goals_role`` (validation or test) labels the goals in the report; without it the report states
    the recorded role or none."""
    if error := goals_role_error(control_seed, env, goals_role):
        raise UserError(error)
    goals = goals_label(control_seed, env, goals_role)
    p = get_preset(env, preset, epochs, episodes)
    budget = (f" --epochs {epochs}" if epochs else "") + (f" --train-episodes {episodes}" if episodes else "")
    out = Path(out)
    # what the data and the trained runs depend on; other goals or held-out rollouts reuse the runs
    key = {"env": env, "preset": preset, "seed": seed, "epochs": epochs, "episodes": episodes}
    claim_folder(out, "compare", key, legacy=_earlier_compare)
    data_path = out / "data" / "episodes.npz"
    episodes = collect_or_reuse(env, data_path, p, seed, log)
    train_seeds = [seed + k for k in range(seeds)]
    tasks = [
        (
            f"{name} seed {s}",
            (name, run_dir(out, name, s)),
            {
                "data_path": data_path,
                "p": p,
                "seed": s,
                "control_seed": control_seed,
                "device": device,
                "eval_seed": eval_seed,
            },
        )
        for name in models
        for s in train_seeds
    ]
    results = iter(map_runs(_train_and_score, tasks, episodes, data_path, jobs, log, launcher and launcher.under(out)))
    rows, controls = {}, {}
    for name in models:
        per_seed = []
        for _ in train_seeds:
            row, ctl = next(results)
            per_seed.append(row)
            controls.setdefault(name, []).append(ctl)
        rows[name] = ModelResult.of(per_seed)
    threshold = rows[models[0]].per_seed[0].threshold
    _convergence_figures(
        out,
        controls,
        threshold,
        env,
        _distance_unit(env),
        train_seeds,
        goals,
        data_seed=seed,
        control_seed=control_seed,
    )
    first_runs = [run_dir(out, m, seed) for m in models]
    _latent_spaces(
        first_runs,
        list(models),
        out / "latent_spaces.png",
        f"{env}: every model's latent ({plots.seed_text(training=seed, data=seed, held_out=eval_seed)}), "
        "coloured by the true position",
    )
    result = CompareReport(
        env=env,
        preset=preset,
        seed=seed,
        seeds=train_seeds,
        control_seed=control_seed,
        goals=goals,
        threshold=threshold,
        models=rows,
        command=f"nvae compare {env} --preset {preset}{budget} --models {' '.join(models)} --seed {seed}"
        f" --seed-count {seeds} --control-seed {control_seed}"
        + (f" --goals-role {goals_role}" if goals_role else "")
        + f" --out {out}",
        code_version=code_version(),
    )
    result.write(out / "report.json")
    write_text(out / "report.md", markdown(result))
    return result


def _distance_unit(env: str) -> str:
    """Unit of ``env``'s true goal distance (metres, or a fraction of the joint range)."""
    e = make_env(env)
    try:
        return e.distance_unit
    finally:
        e.close()


def _convergence_figures(
    out: Path,
    controls: dict[str, list[dict]],
    threshold: float,
    env: str,
    unit: str,
    seeds: list[int],
    goals: str,
    *,
    data_seed: int | None = None,
    control_seed: int | None = None,
) -> None:
    """``convergence_PID.png`` (PID and, where run, MPC) and ``convergence_P.png``: one panel per
    model, over all training seeds; ``controls``: per model, one control result per seed."""
    for label in ("PID", "P"):
        shown = ("PID", "MPC") if label == "PID" else ("P",)
        panels = {
            m: {c: [ctl[c] for ctl in per_seed] for c in shown if c in per_seed[0]} for m, per_seed in controls.items()
        }
        panels = {m: curves for m, curves in panels.items() if curves}
        if panels:
            named = plots.seed_text(training=list(seeds), data=data_seed, goals=control_seed)
            title = f"{env}: {' and '.join(shown)} control per model ({named}); {goals}"
            plots.convergence_panels(
                panels,
                threshold,
                out / f"convergence_{label}.png",
                f"true distance to goal ({unit})",
                title,
                seeds=seeds,
            )


def _latent_spaces(runs: list[Path], labels: list[str], path: Path, title: str) -> None:
    """Every run's latent on shared colour scales (:func:`plots.latent_grid`), from the points each
    run's evaluation kept; runs evaluated before those were kept: their ``latent_space.png`` tiled."""
    points = [r / "eval" / plots.LATENT_POINTS for r in runs]
    if all(p.is_file() for p in points):
        drawn = {}
        for label, p in zip(labels, points, strict=True):
            with np.load(p, allow_pickle=False) as z:
                drawn[label] = {k: z[k] for k in ("x", "positions", "axes", "names")}
        plots.latent_grid(drawn, path, title)
    else:
        _tile([r / "eval" / "latent_space.png" for r in runs], labels, path, title=title)


def _tile(paths: list[Path], titles: list[str], path: Path, cols: int = 3, *, title: str | None = None) -> None:
    """The figures ``paths`` side by side (``cols`` a row), each under its title."""
    cols = min(cols, len(paths))
    rows = -(-len(paths) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(plots.PAGE_IN, 2.2 * rows + 0.5), squeeze=False)
    for ax, p, t in zip(axes.flat, paths, titles, strict=False):
        ax.imshow(mpimg.imread(p))
        ax.set_title(t)
    for ax in axes.flat:
        ax.axis("off")
    text = title or "latent spaces, coloured by the true position (colour bars in each)"
    fig.suptitle(plots.wrap(text, plots.PAGE_IN))
    fig.tight_layout()
    plots.save_figure(fig, path)


def _pm(stat: Stat | None, fmt: str = "{:.2f}", scale: float = 1.0) -> str:
    if not stat:
        return "n/a"
    return (fmt + " ± " + fmt).format(scale * stat.mean, scale * stat.sd)


def _row_cells(r: SeedResult) -> list[str]:
    corr = "; ".join(f"{m.axis}: {m.coordinate} {m.correlation:+.3f}" for m in r.correlations)
    pairs = zip(r.control_axes, r.control_signs, strict=True)
    axes = ", ".join(f"{a} ({'+' if sign > 0 else '-'})" for a, sign in pairs)
    success, d = r.success, r.mean_final_distance
    pct = {k: f"{100 * success[k]:.0f}%" if k in success else "n/a" for k in ("P", "PID", "MPC")}
    dist = " / ".join(f"{d[k]:.3f}" if k in d else "n/a" for k in ("P", "PID", "MPC"))
    mpc_ms = f"{r.ms_per_step['MPC']:.0f}" if "MPC" in r.ms_per_step else "n/a"
    folded = "n/a" if not r.fold else f"{100 * r.fold.folded_fraction:.1f}%"
    task = r.task_precision.get("PID")
    task_txt = (
        "n/a" if not task else f"{100 * task.mean_end_effector_error:.1f} cm, {100 * task.reward_condition_share:.0f}%"
    )
    return [corr, folded, axes, pct["P"], pct["PID"], pct["MPC"], dist, task_txt, mpc_ms, f"{r.train_seconds:.0f}"]


def markdown(result: CompareReport) -> str:
    seeds = result.seeds
    lines = [
        f"# Controllability contrast on `{result.env}` ({result.preset} preset, data seed {result.seed}, "
        f"training seeds {', '.join(str(s) for s in seeds)})",
        "",
        f"Regenerate: `{result.command}`. Scored on {result.goals}.",
        f"Success: final true distance to the goal < {result.threshold:g}. Every model gets the same data, epochs, "
        "batch, codec settings (encoder, decoder, decoder std) and, where it has one, initial action scale.",
        "PID gains K_p = 8, K_i = 2, K_d = 0.5 (P: K_p = 8), error in units of each latent's training range;",
        "models without designated position coordinates act on the coordinates matched to the true",
        "position (axes and signs in the table). Folded: share of a grid of true positions where the",
        "latent's orientation on the matched axes reverses, so that a goal image there is ambiguous",
        "(`MODEL/eval/fold_map.png`). Task precision (reacher): mean final finger error to the goal's finger",
        "position and the share of episodes ending within the imitation task's reward condition (0.015, speed < 0.2).",
        "",
        "![latent spaces](latent_spaces.png)",
        "",
    ]
    if len(seeds) > 1:
        lines += [
            f"Mean ± sample sd over {len(seeds)} training seeds:",
            "",
            "| model | min abs correlation | folded % | P success % | PID success % | MPC success % "
            "| mean final distance P / PID / MPC | PID task error cm, condition % |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for name, m in result.models.items():
            a = m.aggregate
            succ, dist = a.success, a.mean_final_distance
            task = a.task_precision.get("PID")
            task_txt = (
                "n/a"
                if not task
                else (
                    f"{_pm(task.mean_end_effector_error, '{:.1f}', 100)}, "
                    f"{_pm(task.reward_condition_share, '{:.0f}', 100)}"
                )
            )
            lines.append(
                f"| {name} | {_pm(a.min_abs_correlation, '{:.3f}')} | {_pm(a.folded_fraction, '{:.1f}', 100)} "
                f"| {_pm(succ.get('P'), '{:.0f}', 100)} | {_pm(succ.get('PID'), '{:.0f}', 100)} "
                f"| {_pm(succ.get('MPC'), '{:.0f}', 100)} "
                f"| {' / '.join(_pm(dist.get(k), '{:.3f}') for k in ('P', 'PID', 'MPC'))} | {task_txt} |"
            )
        lines += ["", "Per training seed:", ""]
    lines += [
        "| model | seed | correlation (axis: coordinate) | folded | control axes (signs) | P success | PID success "
        "| MPC success | mean final distance P / PID / MPC | PID task precision | MPC ms/step | train s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in result.models.items():
        for r in m.per_seed:
            lines.append(f"| {name} | {r.seed} | " + " | ".join(_row_cells(r)) + " |")
    lines += ["", "![PID convergence](convergence_PID.png) ![P convergence](convergence_P.png)", "", "Commands:", ""]
    for name, m in result.models.items():
        for r in m.per_seed:
            lines += [f"- {name}, seed {r.seed}:"] + [f"  - `{c}`" for c in r.commands]
    return "\n".join(lines) + "\n"
