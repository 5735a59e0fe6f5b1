"""The typed settings of a run's sections: the encoder and decoder (:class:`CodecConfig`), each
model's (:class:`NewtonianConfig`, :class:`E2CConfig`, :class:`VAEConfig`), training's
(:class:`TrainConfig`) and MPC's (:class:`CEMConfig`), with the model names. Plain dataclasses that
import no PyTorch, so that reading or checking settings (``nvae COMMAND --help``, ``nvae config``)
loads no network code; the models, the trainer and the controllers import them from here."""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import UserError

#: The NewtonianVAE and the baselines of section 6 (what ``nvae compare`` trains by default).
MODELS = ("newtonian", "full-newtonian", "e2c", "vae")
#: Every ``--model`` name: also the NewtonianVAE with the fixed transition ``A = 0, B = 0, C``
#: constant (Appendix B's small-data setting).
ALL_MODELS = (*MODELS, "fixed-newtonian")
#: Where ``nvae segment`` fits its P-laws: ``latent``, the latent itself (the paper); ``action``, the
#: latent's action-aligned chart (imitation/chart.py).
CHARTS = ("latent", "action")


def setting(default, help: str | None = None, *, bound: str | None = None, choices: tuple[str, ...] = ()):
    """A settings field and its ``nvae train`` flag (``--NAME`` with dashes), declared in one place:
    ``help`` (``None``: no flag, the setting is reached with ``--set SECTION.NAME=VALUE``), the
    ``bound`` a flag's value is checked against when parsed (``positive``, ``nonneg``, ``at_least_N``,
    ``fraction``: in [0, 1)) and the ``choices`` of a word."""
    return field(default=default, metadata={"help": help, "bound": bound, "choices": choices})


def grid_error(image_size: int, grid: int) -> str | None:
    """Why a broadcast grid cannot be doubled up to ``image_size`` (``None`` if it can)."""
    ratio = image_size // grid
    if image_size % grid == 0 and ratio & (ratio - 1) == 0:
        return None
    return (
        f"codec.broadcast_grid {grid}: {image_size} x {image_size} frames need a grid that is the image size "
        f"over a power of 2 (e.g. --set codec.broadcast_grid={image_size // 8})"
    )


@dataclass
class CodecConfig:
    """Encoder/decoder settings shared by all models."""

    #: Encoder/decoder width (channels of the first convolution).
    channels: int = 32
    #: ``conv`` (strided convolutions and a dense head) or ``keypoints`` (feature points by a
    #: spatial soft-argmax, then a dense head).
    encoder: str = setting("conv", "encoder network", choices=("conv", "keypoints"))
    #: ``broadcast`` (spatial broadcast, as the paper for the point mass) or ``deconv``.
    decoder: str = setting("broadcast", "decoder network", choices=("broadcast", "deconv"))
    #: Side of the spatial-broadcast grid before upsampling (64 = full-resolution original).
    broadcast_grid: int = 8
    #: Fixed standard deviation of the Gaussian decoder ``p(I | x)`` (pixels in [0, 1]).
    decoder_std: float = setting(0.1, "std of p(I | x)", bound="positive")
    #: ``mean``: encoder input is ``(I - mean image) / scale`` of the training frames and the
    #: decoder draws ``mean + decoder(x)``; ``none``: pixels in [0, 1] minus 0.5 (the paper).
    input_norm: str = "mean"

    def __post_init__(self):
        if self.encoder not in ("conv", "keypoints"):
            raise ValueError(f"model.encoder must be 'conv' or 'keypoints', got {self.encoder!r}")
        if self.decoder not in ("broadcast", "deconv"):
            raise ValueError(f"model.decoder must be 'broadcast' or 'deconv', got {self.decoder!r}")
        if self.input_norm not in ("mean", "none"):
            raise ValueError(f"model.input_norm must be 'mean' or 'none', got {self.input_norm!r}")
        if not self.decoder_std > 0:
            raise ValueError(f"model.decoder_std must be positive, got {self.decoder_std}")
        if not 4 <= self.broadcast_grid <= 128:
            raise ValueError(f"model.broadcast_grid must be in [4, 128], got {self.broadcast_grid}")


@dataclass
class NewtonianConfig(CodecConfig):
    """Architecture and ELBO settings of the NewtonianVAE (and its Full- ablation)."""

    #: Standard deviation ``sigma`` of the transition prior.
    transition_std: float = setting(0.1, "std of the transition prior", bound="positive")
    #: Steps of prediction in the ELBO: 1 is eq. (nvae_elbo), 2 is Appendix B. More steps
    #: predict further open loop from the action (a departure; windows need ``2 + horizon`` frames).
    horizon: int = setting(
        2, "prediction steps in the ELBO (Appendix B: 2; needs --window >= 2 + horizon)", bound="positive"
    )
    #: Weight of ``KL(q(x | I) || N(0, 1))``; 0 in the paper's simulated experiments.
    standard_normal_kl: float = setting(0.0, "weight of KL(q||N(0,1))", bound="nonneg")
    #: Hidden units of the MLP ``f`` giving A, B, C.
    transition_hidden: int = 16
    #: ``diagonal``: the NewtonianVAE (diagonal A, B < 0 < C); ``full``: the Full-NewtonianVAE
    #: ablation of section 6, with A, B, C unbounded full matrices; ``fixed``: ``A = 0, B = 0``
    #: and a constant ``C`` (the paper's small-data setting for the PR2, Appendix B), with
    #: ``dt^2 C = action_gain_init`` (the paper's ``C = 1``: ``--action-gain-init`` set to ``dt^2``).
    transition: str = "diagonal"
    #: Initial ``dt^2 C``: the latent displacement per unit action in one step at the start of
    #: training (set through the bias of ``log C``). With PyTorch's default init (``0`` here,
    #: C about 1) point-mass seeds learned flipped or mixed axes whose C then decayed; starting
    #: the action's effect at 1 latent unit per step orients the latent by the action before
    #: reconstruction fixes it (measured: ``docs/reliability.md``, section 2).
    action_gain_init: float = setting(
        1.0, "initial dt^2 C, latent units per unit action per step (0: PyTorch's default init)", bound="nonneg"
    )
    #: Floor on ``dt^2 C`` (``0``: none, the paper). C decaying towards 0 is how a run stops
    #: explaining the frames' motion by the action (``train/collapse.py``); with a floor the
    #: encoder has to scale and orient the latent so that the action moves it.
    action_gain_min: float = setting(0.0, "floor on dt^2 C (0: none)", bound="nonneg")
    #: Epochs at the start of training during which ``f`` is frozen at a constant output, ``A = 0,
    #: B = -1, dt^2 C = action_gain_init`` (its last layer starts at zero weights): the encoder has to
    #: grow and orient the latent so that the action moves it before ``B`` can cancel the action's
    #: step (``dt B -> -2``, ``eval/dynamics.py``). ``0``: none, the paper (a departure, docs/reliability.md §3).
    #: The Full-NewtonianVAE's ``f`` is held at its start the same way (``A = 0, B = -I, C = c I``).
    transition_warmup: int = setting(
        0,
        "epochs at the start during which A, B, C stay at 0, -1 and --action-gain-init / dt^2 (0: none)",
        bound="nonneg",
    )
    #: Known time step ``dt`` (set from the data, not by the user).
    dt: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        if self.transition not in ("diagonal", "full", "fixed"):
            raise ValueError(f"model.transition must be 'diagonal', 'full' or 'fixed', got {self.transition!r}")
        if self.transition_warmup < 0:
            raise ValueError(f"model.transition_warmup must not be negative, got {self.transition_warmup}")
        if self.horizon < 1:
            raise ValueError(f"model.horizon must be at least 1, got {self.horizon}")
        if self.action_gain_init < 0:
            raise ValueError(f"model.action_gain_init must not be negative, got {self.action_gain_init}")
        if self.action_gain_min < 0:
            raise ValueError(f"model.action_gain_min must not be negative, got {self.action_gain_min}")
        for name in ("transition_std", "dt"):
            if not getattr(self, name) > 0:
                raise ValueError(f"model.{name} must be positive, got {getattr(self, name)}")


@dataclass
class E2CConfig(CodecConfig):
    latent_per_action: int = 2
    #: Hidden units of the transition network ``h`` (Appendix B: two layers of 16 for every model).
    transition_hidden: int = 16
    #: Steps of prediction in the loss: 1 is Watter et al.'s; 2 is Appendix B's setting for every
    #: temporal model (the second step starts from the first one's sample, its ``Q^`` covariance
    #: propagated through both transitions).
    horizon: int = 2
    #: ``lambda``: weight of the transition KL.
    transition_kl: float = 1.0
    #: Transition noise ``sigma_w``.
    transition_std: float = 0.05

    def __post_init__(self):
        super().__post_init__()
        if self.latent_per_action < 1:
            raise ValueError(f"model.latent_per_action must be at least 1, got {self.latent_per_action}")
        if self.horizon < 1:
            raise ValueError(f"model.horizon must be at least 1, got {self.horizon}")
        if not self.transition_std > 0:
            raise ValueError(f"model.transition_std must be positive, got {self.transition_std}")


@dataclass
class VAEConfig(CodecConfig):
    """A latent of ``latent_per_action`` coordinates per action dimension (2: like E2C's 4-D
    point-mass latent of position and velocity, section 4)."""

    latent_per_action: int = 2

    def __post_init__(self):
        super().__post_init__()
        if self.latent_per_action < 1:
            raise ValueError(f"model.latent_per_action must be at least 1, got {self.latent_per_action}")


@dataclass
class TrainConfig:
    """Optimisation settings."""

    #: Passes over the data set (an epoch cuts every episode into windows once).
    epochs: int = setting(16, "passes over the data", bound="positive")
    #: Wall-clock cap in minutes, checked after each epoch (``None``: no cap).
    minutes: float | None = setting(None, "wall-clock cap, checked after each epoch", bound="positive")
    #: Sequences (windows) per batch. The paper's batch of 1 is far slower on CPU.
    batch_size: int = setting(32, "windows per batch", bound="positive")
    #: Frames per window: 2 conditioning frames plus the prediction horizon, plus extra steps.
    window: int = setting(6, "frames per window", bound="at_least_4")
    #: Adam learning rate (paper: 3e-4).
    lr: float = setting(3e-4, "Adam learning rate", bound="positive")
    #: KL weight held at ``kl_low`` until this epoch, then raised linearly ...
    kl_start: float = setting(3.0, "epoch where KL annealing starts", bound="nonneg")
    #: ... to ``kl_high`` by this epoch (paper: epochs 30 and 60 of 300).
    kl_end: float = setting(6.0, "epoch where the KL weight reaches 1", bound="nonneg")
    kl_low: float = setting(0.001, "KL weight before --kl-start", bound="nonneg")
    kl_high: float = 1.0
    #: Gradient-norm clip (``0``: none).
    grad_clip: float = 100.0
    #: Start again, at most this many times, when a run fails the early check
    #: (:func:`~newtonian_vae.train.collapse.early_failures`) after epoch ``restart_epoch``.
    #: Attempt ``k`` is the run of seed ``seed + 10000 k``; every attempt's epochs count
    #: in the training time.
    restarts: int = setting(
        0, "start again with a new seed, at most this many times, when the run fails the early check", bound="nonneg"
    )
    restart_epoch: int = setting(3, "epoch after which the early check runs", bound="positive")
    #: At the early check, mirror each latent axis that the action moves the wrong way
    #: (``NewtonianVAE.reflect_axis``: reconstructions unchanged, the action's direction
    #: repaired) instead of counting it as a reason to restart.
    reflect_flipped: bool = setting(
        False, "at the early check, mirror a latent axis that the action moves the wrong way"
    )
    #: At the early check, also restart when the action moves an axis less than this fraction of
    #: its strongest axis (``0``: off; see :func:`~newtonian_vae.train.collapse.early_failures`).
    restart_weak_ratio: float = setting(
        0.0,
        "at the early check, restart when the action moves an axis less than this fraction of the strongest axis "
        "(0: off)",
        bound="fraction",
    )
    #: Train this many starts (start ``j`` has seed ``seed + 1,000,000 j``, each with its own early
    #: check) to epoch ``select_epoch``, then continue the one whose decoder uses its latent most
    #: (``recon_gain``, read without the true state). ``1``: the paper's single run.
    starts: int = setting(
        1,
        "train this many starts to --select-epoch and continue the one whose decoder uses its latent most "
        "(no true state needed; 1: one run)",
        bound="positive",
    )
    select_epoch: int = setting(6, "epoch at which one of the --starts is chosen", bound="positive")
    #: Take the epoch's readings (the action response, the decoder's use of the latent, the latent's
    #: statistics and its match to the true state) every this many epochs, and always at the early
    #: check, at the start selection and at the last epoch: the readings decide nothing elsewhere,
    #: and the trainer reseeds every epoch, so the weights are those of a run read every epoch.
    measure_every: int = setting(
        1,
        "take the per-epoch readings (action response, decoder use, latent statistics) every this many epochs; "
        "the early check's, the start selection's and the last epoch's are always taken",
        bound="positive",
    )
    #: Frames at the end of every episode held out from training: ``val_frames`` for a
    #: validation ELBO logged each epoch (``val_loss``), then ``test_frames`` left for scoring
    #: (the PR2 setting of Appendix B: 636 / 100 / 100 frames).
    val_frames: int = setting(
        0, "frames at the end of every episode held out for a validation ELBO each epoch", bound="nonneg"
    )
    test_frames: int = setting(0, "frames after the validation frames left out of training for scoring", bound="nonneg")
    seed: int = 0
    device: str = "cpu"
    #: Keep the convolutions' weights and activations in channels-last memory format (oneDNN's
    #: native layout on CPU: no reorders around each convolution; ``benchmarks/profile_step.py``).
    #: The sums run in another order, so a run matches the default layout's to float rounding only:
    #: off by default, so that fixed-seed runs stay bit-identical to the runs made before it.
    channels_last: bool = setting(
        False,
        "run the convolutions in channels-last memory format: faster on CPU, the same run to float rounding only, "
        "not bit for bit",
    )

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
        if self.measure_every < 1:
            raise UserError(f"--measure-every must be at least 1, got {self.measure_every}")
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
        if self.device.startswith("cuda"):
            import torch  # only here: the settings themselves need no PyTorch

            if not torch.cuda.is_available():
                raise UserError("--device cuda: no CUDA device is available")


@dataclass
class CEMConfig:
    """MPC with the cross-entropy method (control/cem.py): the plan's horizon and the search."""

    horizon: int = 10
    population: int = 500
    elites: int = 50
    iterations: int = 5
    #: Initial standard deviation of the actions, relative to the half-range of the bounds.
    init_std: float = 0.5

    def __post_init__(self):
        for name in ("horizon", "population", "elites", "iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"cem.{name} must be at least 1, got {getattr(self, name)}")
        if self.elites > self.population:
            raise ValueError("cem.elites must not exceed cem.population")
