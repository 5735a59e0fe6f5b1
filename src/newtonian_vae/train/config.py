"""A run's configuration: the training settings, the whole run's config, and how a run folder is
recognised and its config read."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..configs import E2CConfig, NewtonianConfig, TrainConfig, VAEConfig
from ..errors import UserError

RUN_MARKER = "newtonian_vae.run"

#: NewtonianConfig switches removed after screening (docs/model.md, "What was tried"), each with the
#: value this code behaves as: a saved run config that holds it loads without the key.
REMOVED_NEWTONIAN = {
    "action_gain_per": "unit",
    "action_gain_min_spread": 0.0,
    "transition_std_per": "unit",
    "latent_scale_init": False,
    "damping_max": 0.0,
    "spread_momentum": 0.95,
    "velocity_from": "samples",
}
#: The last commit whose code has the switches of :data:`REMOVED_NEWTONIAN`.
REMOVED_AFTER = "a28bd6f"


def drop_removed_settings(newtonian: dict) -> dict:
    """A saved ``newtonian`` section without the removed switches (migration of configs saved before
    their removal). A switch saved at another value than its default is refused: this code cannot
    rebuild that run."""
    for key, default in REMOVED_NEWTONIAN.items():
        if key in newtonian and newtonian[key] != default:
            raise UserError(
                f'newtonian.{key} = {newtonian[key]!r}: a removed setting (docs/model.md, "What was tried"); '
                f"only the code of commit {REMOVED_AFTER} or earlier rebuilds this run"
            )
    return {k: v for k, v in newtonian.items() if k not in REMOVED_NEWTONIAN}


@dataclass
class RunConfig:
    """Everything needed to rebuild a run: data, environment, model and training."""

    data: str
    env: str
    dt: float
    action_dim: int
    image_size: int
    #: ``newtonian``, ``full-newtonian`` (both use ``newtonian``), ``e2c`` or ``vae``.
    model: str = "newtonian"
    newtonian: NewtonianConfig = field(default_factory=NewtonianConfig)
    e2c: E2CConfig = field(default_factory=E2CConfig)
    vae: VAEConfig = field(default_factory=VAEConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    kind: str = RUN_MARKER
    #: sha256 of the training episodes (:func:`data_digest`); a run resumes only on the same data.
    #: ``None`` in runs made before it was recorded (they resume and record it).
    data_digest: str | None = None
    #: ``SECTION.NAME`` -> the layer that set it (:func:`newtonian_vae.settings.resolve`); the rest
    #: are the defaults. ``None`` in runs made before it was recorded.
    sources: dict | None = None
    #: The data's ``env_revision`` (:attr:`~..envs.base.Env.revision` when they were collected); ``None`` for
    #: recorded data and runs on data that predate the record.
    env_revision: int | None = None

    def __post_init__(self):
        need = 2 + self.newtonian.horizon
        if self.model in ("newtonian", "full-newtonian", "fixed-newtonian") and self.train.window < need:
            raise UserError(f"--window must be at least 2 + --horizon = {need} frames, got {self.train.window}")
        if self.model == "e2c" and self.train.window < 1 + self.e2c.horizon:
            raise UserError(
                f"--window must be at least 1 + e2c.horizon = {1 + self.e2c.horizon} frames, got {self.train.window}"
            )

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RunConfig:
        d = dict(d)
        d["newtonian"] = NewtonianConfig(**drop_removed_settings(d["newtonian"]))
        d["e2c"] = E2CConfig(**d.get("e2c", {}))
        d["vae"] = VAEConfig(**d.get("vae", {}))
        d["train"] = TrainConfig(**d["train"])
        return cls(**d)


def is_run(path: Path) -> bool:
    cfg = path / "config.json"
    if not cfg.exists():
        return False
    try:
        return json.loads(cfg.read_text()).get("kind") == RUN_MARKER
    except (json.JSONDecodeError, AttributeError):
        return False


def load_run_config(run: Path) -> RunConfig:
    run = Path(run)
    if not run.is_dir():
        raise UserError(f"{run}: no such run directory")
    if not is_run(run):
        raise UserError(f"{run}: not a run directory (no valid config.json)")
    try:
        return RunConfig.from_dict(json.loads((run / "config.json").read_text()))
    except UserError as e:
        raise UserError(f"{run}/config.json: {e}") from None
    except (TypeError, KeyError, ValueError) as e:
        raise UserError(f"{run}/config.json: invalid run config ({e})") from None
