"""collect -> train -> eval -> control, shared by ``nvae demo`` and ``nvae sweep``."""

from __future__ import annotations

import hashlib
import time
from dataclasses import replace
from pathlib import Path

from . import workflow
from .control.pid import PIDGains
from .data.collect import random_rollouts
from .data.episodes import load
from .errors import UserError
from .io import read_keyed, write_keyed
from .presets import PRESETS, Preset, profile
from .settings import resolve
from .workflow import make_env as _make_env


def get_preset(env: str, name: str, epochs: int | None = None, episodes: int | None = None) -> Preset:
    """The budget ``name`` of ``env``, with ``epochs`` and ``episodes`` in place of its own where given."""
    if profile(env) not in PRESETS:
        _make_env(env)  # an unknown name gets the registry's message
        raise UserError(f"no preset for environment {env!r} yet; presets exist for: {', '.join(sorted(PRESETS))}")
    presets = PRESETS[profile(env)]
    if name not in presets:
        raise UserError(f"--preset must be one of {', '.join(presets)}, got {name!r}")
    p = presets[name]
    for flag, value in (("epochs", epochs), ("episodes", episodes)):
        if value is not None:
            if value < 1:
                raise UserError(f"--{flag} must be positive, got {value}")
            p = replace(p, **{flag: value})
    return p


def collect_or_reuse(env: str, path: Path, preset: Preset, seed: int, log=print):
    if path.exists():
        log(f"reusing {path}")
        return load(path)
    e = _make_env(env)
    try:
        held = f", each action held {preset.action_hold} steps" if preset.action_hold > 1 else ""
        log(f"collecting {preset.episodes} random episodes x {preset.steps} steps{held}")
        episodes = random_rollouts(e, preset.episodes, preset.steps, seed, hold=preset.action_hold)
    finally:
        e.close()
    episodes.save(path)
    return episodes


def check_overrides(preset: Preset, overrides: dict | None, device: str = "cpu", env: str = "point_mass") -> None:
    """Fail on a bad ``--set`` before any data is collected or trained."""
    resolve(
        env=env,
        dt=0.5,
        action_dim=2,
        image_size=64,
        data="",
        preset=preset,
        flags={"train.seed": 0, "train.device": device},
        overrides=overrides,
    )


def run_config(
    episodes,
    data_path: Path,
    preset: Preset,
    seed: int,
    device: str,
    overrides: dict | None = None,
    model: str = "newtonian",
    measure_every: int = 1,
):
    """The run config of a pipeline run: the environment's settings, the budget ``preset``,
    ``model``, ``seed``, ``device`` and ``measure_every`` (the readings every so many epochs: the
    same weights), then ``overrides`` (``--set``), through :func:`settings.resolve`."""
    flags = {"model": model, "train.seed": seed, "train.device": device}
    if measure_every != 1:
        flags["train.measure_every"] = measure_every
    return resolve(
        env=episodes.env,
        dt=episodes.dt,
        action_dim=episodes.action_dim,
        image_size=episodes.image_size,
        data=str(data_path.resolve()),
        preset=preset,
        flags=flags,
        overrides=overrides,
    ).config


def folded_percent(row: dict) -> str:
    """A result row's share of the fold map's grid where the latent folds (``nvae eval``)."""
    fold = row.get("fold")
    return "n/a" if not fold else f"{100 * fold['folded_fraction']:.1f}%"


def task_cell(row: dict, controller: str = "PID") -> str:
    """A result row's task precision (``Env.task_precision``) for one controller: mean final
    end-effector error and the share of episodes ending within the task's reward condition."""
    t = (row.get("task_precision") or {}).get(controller)
    if not t:
        return "n/a"
    return f"{100 * t['mean_end_effector_error']:.1f} cm, {100 * t['reward_condition_share']:.0f}%"


#: The summary of a finished run's eval and control, keyed by its checkpoint's digest and the
#: eval and control settings: a resumed sweep (or a rerun demo) does not evaluate a finished seed
#: again, and the rows of an interrupted sweep's finished seeds stay readable.
ROW_CACHE = "pipeline_row.json"


def _row_key(run: Path, preset: Preset, eval_seed: int, control_seed: int, gains) -> dict:
    digest = hashlib.sha256((run / "checkpoint.pt").read_bytes()).hexdigest()
    return {
        "version": 1,
        "checkpoint_sha256": digest,
        "eval_episodes": preset.eval_episodes,
        "steps": preset.steps,
        "eval_seed": eval_seed,
        "control_episodes": preset.control_episodes,
        "control_steps": preset.control_steps,
        "control_seed": control_seed,
        "gains": [g.label() for g in gains],
    }


def train_eval_control(run: Path, episodes, cfg, preset: Preset, eval_seed: int, control_seed: int, log=print):
    """Train ``run`` (or resume it), evaluate it and run P and PID control; return a summary.

    A run already trained to the end with the same settings returns the summary written the
    first time (``RUN/pipeline_row.json``, with ``reused_row`` true) instead of evaluating again."""
    t0 = time.time()
    _, train_summary = workflow.run_training(run, episodes, cfg, log=log)
    t_train = time.time() - t0
    gains = [PIDGains(8.0, 0.0, 0.0), PIDGains()]
    key = _row_key(run, preset, eval_seed, control_seed, gains)
    cached = read_keyed(run / ROW_CACHE, key) if train_summary.get("reused") else None
    if cached is not None:
        log(f"reusing the eval and control results of {run} ({ROW_CACHE})")
        return {
            **cached,
            "call_seconds": t_train,
            "eval_seconds": 0.0,
            "control_seconds": 0.0,
            "reused_run": True,
            "reused_row": True,
        }
    log("evaluating the latent space on held-out rollouts")
    t0 = time.time()
    ev = workflow.evaluate_run(run, preset.eval_episodes, preset.steps, eval_seed, cfg.train.device)
    t_eval = time.time() - t0
    log(f"P and PID control, {preset.control_episodes} episodes")
    t0 = time.time()
    ctl = workflow.control_run(
        run, gains, preset.control_episodes, preset.control_steps, control_seed, device=cfg.train.device
    )
    t_control = time.time() - t0
    row = {
        "run": str(run),
        "seed": cfg.train.seed,
        "train_seconds": train_summary["run_seconds"],
        "call_seconds": t_train,
        "eval_seconds": t_eval,
        "control_seconds": t_control,
        "reused_run": bool(train_summary.get("reused")),
        "epochs": train_summary["epochs"],
        "train_frames_per_s": train_summary["frames_per_s"],
        "correlations": ev["axes"],
        "min_abs_correlation": ev["min_abs_correlation"],
        "latent_std": ev["latent_std"],
        "linear_fit_rmse": ev["linear_fit_rmse"],
        "cubic_fit_r2": ev["cubic_fit_r2"],
        "fold": ev.get("fold"),
        "action_response": ev["action_response"],
        "axes_against_action": ev["axes_against_action"],
        "transition": ev.get("transition"),
        "success": {k: v["success_rate"] for k, v in ctl["controllers"].items()},
        "mean_final_distance": {k: v["mean_final_distance"] for k, v in ctl["controllers"].items()},
        "task_precision": {k: v.get("task_precision") for k, v in ctl["controllers"].items()},
        "threshold": ctl["threshold"],
        "warnings": train_summary["warnings"],
        "restarts": train_summary.get("restarts", []),
        "reflected": train_summary.get("reflected", []),
        "starts": train_summary.get("starts", []),
        "selected": train_summary.get("selected"),
        "figures": ev["figures"] + ctl["figures"],
        "reused_row": False,
    }
    write_keyed(run / ROW_CACHE, key, row)
    return row
