"""collect -> train -> eval -> control, shared by ``nvae demo`` and ``nvae sweep``."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

from .errors import UserError


@dataclass(frozen=True)
class Preset:
    """Budget of one pipeline run."""

    #: Random-action episodes and actions per episode for training.
    episodes: int
    steps: int
    epochs: int
    #: KL annealing window, in epochs (see :class:`TrainConfig`).
    kl_start: float
    kl_end: float
    #: Held-out episodes for ``eval`` (same length as training episodes).
    eval_episodes: int
    control_episodes: int
    control_steps: int
    #: Steps each random training action is held for (``nvae collect --action-hold``).
    action_hold: int = 1


#: ``default`` fits the 15-minute CPU budget of a 2-core machine; ``tiny`` is for tests.
#: 200 x 100 steps (not the paper's 1000 x 100): 20,000 frames collect in ~15 s and an
#: epoch over them takes ~22 s here, so 16 epochs leave room for eval and control.
#: Reacher: 100-step episodes at dt = 0.1 s, 100 control steps (the arm turns at most ~1 rad/s),
#: 60 epochs (an idle `nvae demo reacher`: 23.4 min in all, 1,226 s of training): its latent keeps improving long
#: after the point mass's (docs/reacher.md: PID 50% after 16 epochs, 78% after 40, 88% after 60).
#: A new random action every step: holding each for 3 steps gave the best run yet (seed 0 on one
#: thread: PID 94%, correlations 0.985 / 0.987) but 2 of 3 held-action runs folded, the same seed
#: on two threads among them (docs/reacher.md).
#: Fetch: 30-step episodes as in the paper, 60 control steps, 70 epochs (docs/reacher.md):
#: fresh `nvae demo fetch` runs on two idle threads gave P/PID 80/78% after 60 epochs, 92/90%
#: after 70 (collect + train 26.4 min) and 92/92% after 80 (33.3 min, over the 30-minute target).
PRESETS = {
    "point_mass": {
        "default": Preset(200, 100, 16, 3.0, 6.0, 20, 50, 50),
        "tiny": Preset(6, 12, 1, 0.0, 1.0, 2, 2, 4),
    },
    "reacher": {
        "default": Preset(200, 100, 60, 3.0, 6.0, 20, 50, 100),
        "tiny": Preset(6, 12, 1, 0.0, 1.0, 2, 2, 4),
    },
    "fetch": {
        "default": Preset(660, 30, 70, 3.0, 6.0, 60, 50, 60),
        "tiny": Preset(6, 12, 1, 0.0, 1.0, 2, 2, 4),
    },
}


#: Model and training settings that differ from the defaults (the point-mass ones) for an
#: environment, as ``SECTION.NAME`` overrides. ``nvae demo``, ``sweep`` and ``compare`` apply
#: them before any ``--set``; ``nvae train`` uses them for the flags it is not given.
#: Reacher (docs/reacher.md): decoder std 0.3, the KL at full weight from the start and
#: a floor of 0.5 on dt^2 C; with the point-mass settings C decayed on both axes and the
#: latent traced the shoulder angle as an arc (theta2 |corr| 0.06-0.55, PID 0-30%).
#: Fetch uses the same settings: with the point-mass ones x, y, z matched at 0.51-0.74 and PID
#: reached 4% after 16 epochs; with these, 6% after 16 epochs and 78-84% after 60.
#: ``codec.*`` settings go to every model's encoder and decoder, so that ``nvae compare`` gives the
#: baselines the same codec as the NewtonianVAE.
_ACTION_DRIVEN = {"codec.decoder_std": "0.3", "newtonian.action_gain_min": "0.5", "train.kl_low": "1.0"}
#: The reacher also goes through an early check after epoch 3: a latent axis that the action
#: moves the wrong way is mirrored (``train.reflect_flipped``) and a run whose decoder ignores
#: the latent starts again with a new seed, at most 3 times (``train.restarts``); with these
#: settings alone 2 of 3 seeds fell into one of the two dead ends by epoch 3 and never left
#: it. A 10x smaller action scale (``dt^2 C`` from 0.1, floor 0.05) learned faster at first
#: but traced the shoulder as an arc at epoch 20 (docs/reliability.md).
#: The reacher holds ``A, B, C`` at ``0, -1`` and ``dt^2 C = 1`` for its first 3 epochs
#: (``newtonian.transition_warmup``): with the floor and a learned ``B`` from the start, ``dt B``
#: went to about -2 by epoch 3 on every seed of data 31 (it cancels the forced step of a latent far
#: smaller than the floor asks for, ``eval/dynamics.py``) and the decoder ignored the latent; held,
#: the forced step makes the encoder grow and orient the latent first (docs/reliability.md, section 8).
#: The point mass restarts (without mirroring) when the early check finds an axis the action
#: moves the wrong way: on data of seed 1999 the first attempt had axis 0 at -0.21 after epoch 3
#: and, trained on, ended at x +0.61 with PID 28%; mirroring it instead ended mixed (x +0.61, or
#: +0.78 / PID 86% with a floor on C); the restarted run (seed 11999) reached x +0.996, y +0.999,
#: PID 100% (docs/reliability.md, section 4). Runs that pass that check can still fold later
#: (4 of 13 on three data sets); at epoch 6 each of them had a decoder gaining 737-864 nats per
#: frame from its latent (``recon_gain``), every good run 1,302-1,911, so the point mass trains
#: 3 starts to epoch 6 and continues the one with the largest gain (``train.starts``;
#: docs/reliability.md, section 5).
ENV_SETTINGS: dict[str, dict[str, str]] = {
    "point_mass": {"train.restarts": "3", "train.restart_weak_ratio": "0.25", "train.starts": "3"},
    "reacher": {
        **_ACTION_DRIVEN,
        "train.restarts": "3",
        "train.reflect_flipped": "true",
        "newtonian.transition_warmup": "3",
        # the prior's cost of a latent axis that mixes the joints grows as 1 / sigma^2: at 0.1 the
        # wrist axis formed as a mix of theta2 and the shoulder (docs/reliability.md §8)
        "newtonian.transition_std": "0.03",
    },
    "fetch": dict(_ACTION_DRIVEN),
}


def env_settings(env: str) -> dict[str, str]:
    return dict(ENV_SETTINGS.get(env, {}))


def get_preset(env: str, name: str, epochs: int | None = None, episodes: int | None = None) -> Preset:
    """The budget ``name`` of ``env``, with ``epochs`` and ``episodes`` in place of its own where given."""
    from .workflow import make_env as _make_env

    if env not in PRESETS:
        _make_env(env)  # an unknown name gets the registry's message
        raise UserError(f"no preset for environment {env!r} yet; presets exist for: {', '.join(sorted(PRESETS))}")
    if name not in PRESETS[env]:
        raise UserError(f"--preset must be one of {', '.join(PRESETS[env])}, got {name!r}")
    p = PRESETS[env][name]
    for flag, value in (("epochs", epochs), ("episodes", episodes)):
        if value is not None:
            if value < 1:
                raise UserError(f"--{flag} must be positive, got {value}")
            p = replace(p, **{flag: value})
    return p


def collect_or_reuse(env: str, path: Path, preset: Preset, seed: int, log=print):
    from .data.collect import random_rollouts
    from .data.episodes import load
    from .workflow import make_env as _make_env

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


def _sections(dt: float, preset: Preset, seed: int, device: str) -> dict:
    from .models import E2CConfig, VAEConfig
    from .models.newtonian import NewtonianConfig
    from .train.trainer import TrainConfig

    return {
        "newtonian": NewtonianConfig(dt=dt), "e2c": E2CConfig(), "vae": VAEConfig(),
        "train": TrainConfig(
            epochs=preset.epochs, kl_start=preset.kl_start, kl_end=preset.kl_end, seed=seed, device=device
        ),
    }  # fmt: skip


def apply_overrides(sections: dict, overrides: dict | None) -> dict:
    """``overrides`` maps ``SECTION.NAME`` to values given as text; bad ones raise :class:`UserError`."""
    sections = dict(sections)
    expanded = {}
    for key, value in (overrides or {}).items():
        section, _, name = key.partition(".")
        if section == "codec":  # an encoder/decoder setting: every model gets it (a fair contrast)
            from .models.codec import CodecConfig

            if not hasattr(CodecConfig, name):
                raise UserError(f"--set {key}: unknown setting (codec settings: {', '.join(_codec_fields())})")
            for sec, target in sections.items():
                if isinstance(target, CodecConfig):
                    expanded[f"{sec}.{name}"] = value
        else:
            expanded[key] = value
    for key, value in expanded.items():
        section, _, name = key.partition(".")
        if key == "newtonian.transition":  # the model name decides it (models.build_model)
            raise UserError(
                f"--set {key}: the transition is chosen by the model (--model newtonian, full-newtonian or "
                "fixed-newtonian), not by a setting"
            )  # fmt: skip
        target = sections.get(section)
        if target is None or not hasattr(target, name):
            raise UserError(f"--set {key}: unknown setting (use {'|'.join(['codec', *sections])}.NAME)")
        current = getattr(target, name)
        try:
            if isinstance(current, bool):
                value = _boolean(value)
            else:
                value = type(current)(value) if current is not None else float(value)
        except ValueError:
            raise UserError(f"--set {key}={value}: not a valid {type(current).__name__}") from None
        try:
            sections[section] = replace(target, **{name: value})
        except (ValueError, UserError) as e:
            raise UserError(f"--set {key}={value}: {e}") from None
    return sections


def _codec_fields() -> list[str]:
    from dataclasses import fields

    from .models.codec import CodecConfig

    return [f.name for f in fields(CodecConfig)]


def _boolean(text) -> bool:
    if isinstance(text, bool):
        return text
    if str(text).lower() in ("1", "true", "yes", "on"):
        return True
    if str(text).lower() in ("0", "false", "no", "off"):
        return False
    raise ValueError(text)


def check_overrides(preset: Preset, overrides: dict | None, device: str = "cpu") -> None:
    """Fail on a bad ``--set`` before any data is collected or trained."""
    apply_overrides(_sections(0.5, preset, 0, device), overrides)


def run_config(
    episodes, data_path: Path, preset: Preset, seed: int, device: str, overrides: dict | None = None,
    model: str = "newtonian",
):  # fmt: skip
    """The run config of a pipeline run (sections ``newtonian``, ``e2c``, ``vae``, ``train``)."""
    from .train.trainer import RunConfig

    settings = {**env_settings(episodes.env), **(overrides or {})}
    sections = apply_overrides(_sections(episodes.dt, preset, seed, device), settings)
    return RunConfig(
        data=str(data_path.resolve()), env=episodes.env, dt=episodes.dt, action_dim=episodes.action_dim,
        image_size=episodes.image_size, model=model, **sections,
    )  # fmt: skip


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
    import hashlib

    digest = hashlib.sha256((run / "checkpoint.pt").read_bytes()).hexdigest()
    return {
        "version": 1, "checkpoint_sha256": digest, "eval_episodes": preset.eval_episodes, "steps": preset.steps,
        "eval_seed": eval_seed, "control_episodes": preset.control_episodes,
        "control_steps": preset.control_steps, "control_seed": control_seed, "gains": [g.label() for g in gains],
    }  # fmt: skip


def train_eval_control(run: Path, episodes, cfg, preset: Preset, eval_seed: int, control_seed: int, log=print):
    """Train ``run`` (or resume it), evaluate it and run P and PID control; return a summary.

    A run already trained to the end with the same settings returns the summary written the
    first time (``RUN/pipeline_row.json``, with ``reused_row`` true) instead of evaluating again."""
    from . import workflow
    from .control.pid import PIDGains
    from .io import read_keyed, write_keyed

    t0 = time.time()
    _, train_summary = workflow.run_training(run, episodes, cfg, log=log)
    t_train = time.time() - t0
    gains = [PIDGains(8.0, 0.0, 0.0), PIDGains()]
    key = _row_key(run, preset, eval_seed, control_seed, gains)
    cached = read_keyed(run / ROW_CACHE, key) if train_summary.get("reused") else None
    if cached is not None:
        log(f"reusing the eval and control results of {run} ({ROW_CACHE})")
        return {**cached, "call_seconds": t_train, "eval_seconds": 0.0, "control_seconds": 0.0,
                "reused_run": True, "reused_row": True}  # fmt: skip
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
        "run": str(run), "seed": cfg.train.seed, "train_seconds": train_summary["run_seconds"],
        "call_seconds": t_train, "eval_seconds": t_eval, "control_seconds": t_control,
        "reused_run": bool(train_summary.get("reused")), "epochs": train_summary["epochs"],
        "train_frames_per_s": train_summary["frames_per_s"], "correlations": ev["axes"],
        "min_abs_correlation": ev["min_abs_correlation"], "latent_std": ev["latent_std"],
        "linear_fit_rmse": ev["linear_fit_rmse"], "cubic_fit_r2": ev["cubic_fit_r2"], "fold": ev.get("fold"),
        "action_response": ev["action_response"], "axes_against_action": ev["axes_against_action"],
        "transition": ev.get("transition"),
        "success": {k: v["success_rate"] for k, v in ctl["controllers"].items()},
        "mean_final_distance": {k: v["mean_final_distance"] for k, v in ctl["controllers"].items()},
        "task_precision": {k: v.get("task_precision") for k, v in ctl["controllers"].items()},
        "threshold": ctl["threshold"], "warnings": train_summary["warnings"],
        "restarts": train_summary.get("restarts", []), "reflected": train_summary.get("reflected", []),
        "starts": train_summary.get("starts", []), "selected": train_summary.get("selected"),
        "figures": ev["figures"] + ctl["figures"],
        "reused_row": False,
    }  # fmt: skip
    write_keyed(run / ROW_CACHE, key, row)
    return row
