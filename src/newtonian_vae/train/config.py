"""A run's configuration: the training settings, the whole run's config, and how a run folder is
recognised and its config read."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

from ..errors import UserError
from ..models import E2CConfig, VAEConfig
from ..models.newtonian import NewtonianConfig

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
class TrainConfig:
    """Optimisation settings."""

    #: Passes over the data set (an epoch cuts every episode into windows once).
    epochs: int = 16
    #: Wall-clock cap in minutes, checked after each epoch (``None``: no cap).
    minutes: float | None = None
    #: Sequences (windows) per batch. The paper's batch of 1 is far slower on CPU.
    batch_size: int = 32
    #: Frames per window: 2 conditioning frames plus the prediction horizon, plus extra steps.
    window: int = 6
    #: Adam learning rate (paper: 3e-4).
    lr: float = 3e-4
    #: KL weight held at ``kl_low`` until this epoch, then raised linearly ...
    kl_start: float = 3.0
    #: ... to ``kl_high`` by this epoch (paper: epochs 30 and 60 of 300).
    kl_end: float = 6.0
    kl_low: float = 0.001
    kl_high: float = 1.0
    #: Gradient-norm clip (``0``: none).
    grad_clip: float = 100.0
    #: Start again, at most this many times, when a run fails the early check
    #: (:func:`~newtonian_vae.train.collapse.early_failures`) after epoch ``restart_epoch``.
    #: Attempt ``k`` is the run of seed ``seed + 10000 k``; every attempt's epochs count
    #: in the training time.
    restarts: int = 0
    restart_epoch: int = 3
    #: At the early check, mirror each latent axis that the action moves the wrong way
    #: (``NewtonianVAE.reflect_axis``: reconstructions unchanged, the action's direction
    #: repaired) instead of counting it as a reason to restart.
    reflect_flipped: bool = False
    #: At the early check, also restart when the action moves an axis less than this fraction of
    #: its strongest axis (``0``: off; see :func:`~newtonian_vae.train.collapse.early_failures`).
    restart_weak_ratio: float = 0.0
    #: Train this many starts (start ``j`` has seed ``seed + 1,000,000 j``, each with its own early
    #: check) to epoch ``select_epoch``, then continue the one whose decoder uses its latent most
    #: (``recon_gain``, read without the true state). ``1``: the paper's single run.
    starts: int = 1
    select_epoch: int = 6
    #: Frames at the end of every episode held out from training: ``val_frames`` for a
    #: validation ELBO logged each epoch (``val_loss``), then ``test_frames`` left for scoring
    #: (the PR2 setting of Appendix B: 636 / 100 / 100 frames).
    val_frames: int = 0
    test_frames: int = 0
    seed: int = 0
    device: str = "cpu"
    #: Keep the convolutions' weights and activations in channels-last memory format (oneDNN's
    #: native layout on CPU: no reorders around each convolution; ``benchmarks/profile_step.py``).
    #: The sums run in another order, so a run matches the default layout's to float rounding only:
    #: off by default, so that fixed-seed runs stay bit-identical to the runs made before it.
    channels_last: bool = False

    def __post_init__(self):
        if self.epochs < 1:
            raise UserError(f"--epochs must be at least 1, got {self.epochs}")
        if self.minutes is not None and not self.minutes > 0:
            raise UserError(f"--minutes must be positive, got {self.minutes}")
        if self.batch_size < 1:
            raise UserError(f"--batch-size must be at least 1, got {self.batch_size}")
        if self.window < 4:
            raise UserError(f"--window must be at least 4 frames, got {self.window}")
        if not self.lr > 0:
            raise UserError(f"--lr must be positive, got {self.lr}")
        if self.restarts < 0:
            raise UserError(f"--restarts must not be negative, got {self.restarts}")
        if not 0 <= self.restart_weak_ratio < 1:
            raise UserError(f"--restart-weak-ratio must be in [0, 1), got {self.restart_weak_ratio}")
        if self.val_frames < 0 or self.test_frames < 0:
            raise UserError("--val-frames and --test-frames must not be negative")
        if self.starts < 1:
            raise UserError(f"--starts must be at least 1, got {self.starts}")
        if self.select_epoch < 1:
            raise UserError(f"--select-epoch must be at least 1, got {self.select_epoch}")
        if self.restart_epoch < 1:
            raise UserError(f"--restart-epoch must be at least 1, got {self.restart_epoch}")
        if not 0 <= self.seed < 2**32:  # --set train.seed=...; the flag is checked when parsed
            raise UserError(f"--seed must be a whole number in [0, 2^32), got {self.seed}")
        if self.kl_end < self.kl_start:
            raise UserError(f"--kl-end ({self.kl_end}) must not be before --kl-start ({self.kl_start})")
        if self.device not in ("cpu", "cuda") and not self.device.startswith("cuda:"):
            raise UserError(f"--device must be cpu or cuda, got {self.device!r}")
        if self.device.startswith("cuda") and not torch.cuda.is_available():
            raise UserError("--device cuda: no CUDA device is available")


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
