"""``nvae sweep ENV --seed-count K``: K training runs that differ only in the training seed.

All runs share one data set, one held-out evaluation set and one set of control episodes,
so the spread of the table is the spread due to training alone.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .errors import UserError
from .io import claim_folder, recorded_in, write_json, write_text
from .jobs import Launcher, map_runs
from .pipeline import (
    check_overrides,
    collect_or_reuse,
    folded_percent,
    get_preset,
    run_config,
    task_cell,
    train_eval_control,
)
from .protocol import EVAL_SEED, SWEEP_DATA_SEED, VALIDATION_CONTROL_SEED, goals_label, goals_role_error
from .provenance import stamped
from .train.state import attempt_seed

DATA_SEED, CONTROL_SEED = SWEEP_DATA_SEED, VALIDATION_CONTROL_SEED


def run_sweep(
    env: str,
    seeds: int,
    out: Path,
    preset: str = "default",
    overrides: dict | None = None,
    device: str = "cpu",
    first_seed: int = 0,
    log=print,
    data_seed: int = DATA_SEED,
    control_seed: int = CONTROL_SEED,
    model: str = "newtonian",
    jobs: int = 1,
    eval_seed: int = EVAL_SEED,
    goals_role: str | None = None,
    launcher: Launcher | None = None,
) -> dict:
    """Seeds ``first_seed ..`` trained on one data set, ``jobs`` at a time (``jobs.map_runs``) or one
    job each through ``launcher``'s engine (its folder by default ``out/jobs``); ``goals_role``
    (validation or test) labels the goals in the table."""
    if error := goals_role_error(control_seed, env, goals_role):
        raise UserError(error)
    p = get_preset(env, preset)
    check_overrides(p, overrides, device, env)
    out = Path(out)
    # what the data and the trained runs depend on; other goals or held-out rollouts reuse the runs
    key = {"env": env, "preset": preset, "model": model, "overrides": overrides or {}, "data_seed": data_seed}
    claim_folder(out, "sweep", key, legacy=recorded_in("sweep.json", *key))
    data_path = out / "data" / "episodes.npz"
    episodes = collect_or_reuse(env, data_path, p, data_seed, log)
    if episodes.seed != data_seed:
        raise UserError(f"{data_path}: collected with seed {episodes.seed}, not --data-seed {data_seed}")
    t0 = time.time()
    tasks = [
        (
            f"seed {seed}",
            (out / f"seed_{seed}",),
            {
                "cfg": run_config(episodes, data_path, p, seed, device, overrides, model=model),
                "preset": p,
                "eval_seed": eval_seed,
                "control_seed": control_seed,
            },
        )
        for seed in range(first_seed, first_seed + seeds)
    ]
    rows = map_runs(_seed_run, tasks, episodes, data_path, jobs, log, launcher and launcher.under(out))
    result = {
        "env": env,
        "preset": preset,
        "model": model,
        "seeds": seeds,
        "overrides": overrides or {},
        "data_seed": data_seed,
        "control_seed": control_seed,
        "eval_seed": eval_seed,
        "goals_role": goals_role,
        "threshold": rows[0]["threshold"],
        "wall_seconds": time.time() - t0,
        "runs": rows,
        "spread": spread(rows),
    }
    write_json(out / "sweep.json", stamped(result))
    write_text(out / "sweep.md", markdown_table(result))
    return result


def _seed_run(run: Path, episodes, cfg, preset, eval_seed: int, control_seed: int, log=print) -> dict:
    log(f"seed {cfg.train.seed}: training")
    return train_eval_control(run, episodes, cfg, preset, eval_seed, control_seed, log)


def spread(rows: list[dict]) -> dict:
    def stats(values):
        v = np.asarray(values, float)
        return {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()), "max": float(v.max())}

    return {
        "min_abs_correlation": stats([r["min_abs_correlation"] for r in rows]),
        "P_success": stats([r["success"]["P"] for r in rows]),
        "PID_success": stats([r["success"]["PID"] for r in rows]),
        "PID_mean_final_distance": stats([r["mean_final_distance"]["PID"] for r in rows]),
        "train_seconds": stats([r["train_seconds"] for r in rows]),
    }


def _fmt(values) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


def _response(r: dict) -> str:
    """Diagonal of the measured action response; a flipped axis is marked."""
    m, flipped = r.get("action_response"), r.get("axes_against_action", [])
    if not m or len(m) != len(m[0]):
        return ""
    return ", ".join(f"{m[i][i]:+.3f}" + (" (flipped)" if i in flipped else "") for i in range(len(m)))


def _seed(r: dict) -> str:
    """The seed, with what the early check did: restarted attempts and mirrored axes."""
    notes = []
    restarts = r.get("restarts", [])
    if restarts:
        failed = ", ".join(f"{x['seed']} at epoch {x['epoch']}" for x in restarts)
        notes.append(f"restarted: {failed} failed")
    starts = r.get("starts", [])
    if starts:
        gains = ", ".join(f"{c['seed']} {c['recon_gain']:.0f}" for c in starts)
        kept = next(c["seed"] for c in starts if c["start"] == r.get("selected"))
        notes.append(f"starts by recon gain: {gains}; kept {kept}")
    elif restarts:
        notes.append(f"kept {attempt_seed(r['seed'], len(restarts))}")
    for m in r.get("reflected", []):
        notes.append(f"axis {m['axis']} of {m['seed']} mirrored at epoch {m['epoch']}")
    return str(r["seed"]) + (f" ({'; '.join(notes)})" if notes else "")


def _fmt4(values) -> str:
    return ", ".join(f"{v:.4f}" for v in values)


def markdown_table(result: dict) -> str:
    lines = [
        f"Sweep of `{result.get('model', 'newtonian')}` on `{result['env']}` ({result['preset']} preset), "
        f"{result['seeds']} training seeds, data seed "
        f"{result.get('data_seed', DATA_SEED)}, scored on "
        f"{goals_label(result.get('control_seed', CONTROL_SEED), result['env'], result.get('goals_role'))}"
        + (f", settings {result['overrides']}" if result["overrides"] else ", default settings"),
        "",
        "| seed | correlation (axis: coordinate) | cubic-fit R^2 | folded | latent std | A | B | C | action response "
        "| P success | PID success | PID mean final distance | PID task precision | train s | warnings |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["runs"]:
        corr = "; ".join(f"{m['axis']}: {m['coordinate']} {m['correlation']:+.4f}" for m in r["correlations"])
        tr = {"A": [], "B": [], "C": [], **(r["transition"] or {})}
        lines.append(
            f"| {_seed(r)} | {corr} | {_fmt4(r.get('cubic_fit_r2', []))} | {folded_percent(r)} "
            f"| {_fmt(r['latent_std'])} | {_fmt(tr['A'])} | {_fmt(tr['B'])} | {_fmt(tr['C'])} "
            f"| {_response(r)} "
            f"| {100 * r['success']['P']:.0f}% | {100 * r['success']['PID']:.0f}% "
            f"| {r['mean_final_distance']['PID']:.4f} | {task_cell(r)} | {r['train_seconds']:.0f} "
            f"| {len(r['warnings'])} |"
        )
    s = result["spread"]
    lines += [
        "",
        f"min |correlation| over the goal's coordinates: mean {s['min_abs_correlation']['mean']:.4f}, "
        f"worst seed {s['min_abs_correlation']['min']:.4f}; "
        f"PID success: mean {100 * s['PID_success']['mean']:.0f}%, worst seed {100 * s['PID_success']['min']:.0f}%; "
        f"P success: mean {100 * s['P_success']['mean']:.0f}%, worst seed {100 * s['P_success']['min']:.0f}% "
        f"(success: final true distance < {result['threshold']:g}). Folded: share of a grid of true positions "
        "where the latent's orientation reverses (`eval/fold_map.png` of each run). Task precision (reacher): mean "
        "final finger error to the goal's finger position and the share of episodes ending within the imitation "
        "task's reward condition (0.015 and joint speed < 0.2).",
        "",
    ]
    return "\n".join(lines)
