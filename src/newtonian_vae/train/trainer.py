"""Training loop with atomic checkpoints and exact resumption.

A run directory holds::

    RUN/config.json       resolved run config (data and its digest, environment, dt, model and training settings)
    RUN/checkpoint.pt     model + optimizer + epoch + config, written atomically after every epoch
    RUN/metrics.jsonl     one JSON line per epoch (means over its batches), rewritten atomically
    RUN/metrics_attempt{k}.jsonl, RUN/metrics_start{j}.jsonl
                          the epochs of restarted attempts and of starts not selected
    RUN/tensorboard/      the same metrics for TensorBoard

A restart or a start selection changes several files: the checkpoint that records it is the
commit, and a resume completes the file steps after it (``_finish_file_steps``).

Every epoch re-seeds its random numbers from ``(seed, epoch)``, so a run stopped after any
epoch and started again reaches the same state as one that never stopped.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..control.axes import cross_correlation, select_axes
from ..data.episodes import Episodes
from ..errors import UserError
from ..eval.latent import action_response, local_action_response, scattered_fold_fraction, weak_response_fraction
from ..io import atomic_path, write_json
from ..models import E2CConfig, VAEConfig, build_model
from ..models.base import Batch, LatentModel
from ..models.codec import to_float_images
from ..models.newtonian import NewtonianConfig, NewtonianVAE
from ..progress import bar as progress_bar
from .collapse import CollapseMonitor, early_failures, flipped_axes
from .schedule import kl_weight
from .windows import WindowSampler

RUN_MARKER = "newtonian_vae.run"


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

    def __post_init__(self):
        need = 2 + self.newtonian.horizon
        if self.model in ("newtonian", "full-newtonian", "fixed-newtonian") and self.train.window < need:
            raise UserError(f"--window must be at least 2 + --horizon = {need} frames, got {self.train.window}")
        if self.model == "e2c" and self.train.window < 1 + self.e2c.horizon:
            raise UserError(f"--window must be at least 1 + e2c.horizon = {1 + self.e2c.horizon} frames, "
                            f"got {self.train.window}")  # fmt: skip

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RunConfig:
        d = dict(d)
        d["newtonian"] = NewtonianConfig(**d["newtonian"])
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
    except (TypeError, KeyError, ValueError) as e:
        raise UserError(f"{run}/config.json: invalid run config ({e})") from None


def data_digest(episodes: Episodes) -> str:
    """sha256 of what a run trains on: the environment, ``dt`` and the arrays ``frames``,
    ``actions`` and ``states`` (dtype, shape and bytes), read one episode at a time (memory-mapped
    frames stay on disk). The same episodes saved twice give the same digest."""
    h = hashlib.sha256(f"{episodes.env}|{float(episodes.dt)!r}".encode())
    for a in (episodes.frames, episodes.actions, episodes.states):
        h.update(f"|{a.dtype.str}{a.shape}".encode())
        for episode in a:
            h.update(np.ascontiguousarray(episode).data)
    return h.hexdigest()


def check_same_data(run: Path, run_data: str, run_digest: str | None, data: str, digest: str) -> None:
    """Refuse to resume ``run`` (trained on ``run_data``, digest ``run_digest``) on ``data``
    (digest ``digest``) unless they are the same episodes; a run without a digest (made before it
    was recorded) passes."""
    if run_digest is None or run_digest == digest:
        return
    if run_data == data:
        raise UserError(f"--out {run}: {data} has changed since this run trained on it (sha256 {run_digest[:12]} "
                        f"then, {digest[:12]} now); give a new --out to train on it")  # fmt: skip
    raise UserError(f"--out {run}: this run was trained on {run_data} (sha256 {run_digest[:12]}), not on {data} "
                    f"(sha256 {digest[:12]}); resume it on its own data or give a new --out")  # fmt: skip


def load_model(run: Path, device: str = "cpu") -> tuple[LatentModel, RunConfig, dict]:
    """The model of the last checkpoint of ``run``, in eval mode, with its config and state."""
    cfg = load_run_config(run)
    path = Path(run) / "checkpoint.pt"
    if not path.exists():
        raise UserError(f"{path}: no checkpoint (train this run first)")
    try:
        state = read_checkpoint(path, device)
        model = build_model(cfg).to(device)
        model.load_state_dict(state["model"])
    except (RuntimeError, KeyError, EOFError, OSError) as e:
        raise UserError(f"{path}: unreadable checkpoint ({type(e).__name__})") from None
    model.eval()
    return model, cfg, state


def read_checkpoint(path: Path, device="cpu") -> dict:
    """A checkpoint's tensors and plain data, loaded with ``weights_only=True``. A file that is not
    a PyTorch checkpoint is named for what it is; one that holds anything else (a pickled object,
    which could run code when loaded) is refused."""
    import pickle
    import re

    kind = _not_a_checkpoint(path)
    if kind:
        raise UserError(f"{path}: not a PyTorch checkpoint ({kind}; torch.save writes a zip archive)")
    try:
        return torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as e:
        found = re.search(r"Unsupported global: GLOBAL ([\w.]+)", str(e))
        what = f" ({found.group(1)})" if found else ""
        raise UserError(
            f"{path}: refused: holds objects other than tensors and plain data{what}, which could run code when "
            "loaded; save state_dict tensors only"
        ) from None
    except (RuntimeError, EOFError, OSError, ValueError, KeyError, IndexError) as e:
        raise UserError(f"{path}: unreadable checkpoint, damaged or cut short ({type(e).__name__})") from None


def _not_a_checkpoint(path: Path) -> str:
    """What ``path`` is when it is plainly not a checkpoint (``""`` when it may be one): torch.save
    writes a zip archive, and before PyTorch 1.6 a pickle (first byte 0x80)."""
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError as e:
        return f"cannot be read: {e.strerror}"
    if not head:
        return "an empty file"
    if head[:4] == b"PK\x03\x04" or head[:1] == b"\x80":
        return ""  # a zip archive (maybe cut short: torch.load says so) or a legacy pickle
    if head.startswith(b"\x93NUMPY"):
        return "a NumPy .npy array"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return "a binary file of another kind"
    return "a text file"


def check_data_size(episodes, t_cfg: TrainConfig, data="the data") -> None:
    """Refuse, before any work, episodes too short for one training window once the validation
    and test frames are held out (the smallest data set that trains: one episode of
    ``window - 1 + val_frames + test_frames`` steps)."""
    held, t1, w = t_cfg.val_frames + t_cfg.test_frames, episodes.frames.shape[1], t_cfg.window
    if t1 - held >= w:
        return
    if held:
        short = (f"leave {t1 - held} to train on after --val-frames {t_cfg.val_frames} and --test-frames "
                 f"{t_cfg.test_frames}, fewer than")  # fmt: skip
    else:
        short = "are shorter than"
    raise UserError(f"{data}: episodes of {t1} frames {short} one training window (--window {w}); record at least "
                    f"{w - 1 + held} steps per episode or lower --window")  # fmt: skip


def split_frames(episodes, val_frames: int, test_frames: int):
    """``(train, validation)`` parts of every episode in time: the first frames train, the next
    ``val_frames`` validate, the last ``test_frames`` are left out (``validation`` is ``None``
    without ``val_frames``)."""
    held = val_frames + test_frames
    if held == 0:
        return episodes, None
    t1 = episodes.frames.shape[1]
    if t1 - held < 4:
        raise UserError(f"--val-frames {val_frames} and --test-frames {test_frames} leave {t1 - held} of the "
                        f"episodes' {t1} frames to train on")  # fmt: skip

    def part(a: int, b: int):
        return replace(episodes, frames=episodes.frames[:, a:b], actions=episodes.actions[:, a : b - 1],
                       states=episodes.states[:, a:b])  # fmt: skip

    train_end = t1 - held
    return part(0, train_end), (part(train_end, train_end + val_frames) if val_frames else None)


@torch.no_grad()
def validation_loss(model: LatentModel, episodes, t_cfg: TrainConfig, device) -> dict[str, float]:
    """The ELBO terms at full KL weight over every window of the held-out frames (fixed noise)."""
    state = torch.random.get_rng_state()
    torch.manual_seed(0)
    length = min(t_cfg.window, episodes.frames.shape[1])
    sampler = WindowSampler(episodes, length, t_cfg.batch_size, device)
    sums, n = {}, 0
    for batch in sampler.epoch(np.random.default_rng(0)):
        _, metrics = model.loss(batch, 1.0)
        for k in ("loss", "recon", "kl"):
            sums[k] = sums.get(k, 0.0) + metrics[k]
        n += 1
    torch.random.set_rng_state(state)
    return {f"val_{k}": v / max(n, 1) for k, v in sums.items()}


def attempt_seed(seed: int, attempt: int, start: int = 0) -> int:
    """Seed of attempt ``attempt`` (0 is the first) of start ``start`` of a run with seed ``seed``."""
    return seed + 10_000 * attempt + 1_000_000 * start


def _attempts(restarts: list[dict], start: int) -> int:
    """Restarts so far within start ``start`` (entries without a start are start 0's)."""
    return sum(1 for r in restarts if r.get("start", 0) == start)


def _seed_epoch(seed: int, epoch: int) -> np.random.Generator:
    torch.manual_seed(seed * 100_003 + epoch)
    return np.random.default_rng([seed, epoch])


def latent_stats(model: LatentModel, frames: torch.Tensor, positions: np.ndarray, max_frames: int = 4096) -> dict:
    """Range of the posterior means over (a fixed subsample of) the training frames.

    ``low``/``high`` are the 1st and 99th percentiles per axis; controllers use them to
    express ``x`` in units of the latent's own range (see :mod:`newtonian_vae.control.pid`).
    ``axes``/``signs`` say which coordinates a controller acts on: all of ``x`` for a model
    with designated positions, else those matched to the true ``positions (N, K)``.
    ``folded`` is the share of those frames where the latent folds over the true coordinates
    (:func:`scattered_fold_fraction`) and ``corr`` the correlation of each controlled axis with
    its coordinate, both logged per epoch.
    """
    idx = torch.linspace(0, len(frames) - 1, min(max_frames, len(frames))).long()
    x = model.encode_mean(frames[idx]).cpu()
    q = torch.quantile(x, torch.tensor([0.01, 0.99]), dim=0)
    if model.designated_position or positions.shape[1] == 0:  # no true state (recorded data): every axis
        axes, signs = list(range(model.latent_dim)), [1] * model.latent_dim
    else:
        axes, signs = select_axes(x.numpy(), positions[idx.numpy()])
    folded, corr = None, None
    if len(axes) == positions.shape[1]:
        xa, p = x.numpy()[:, axes], positions[idx.numpy()]
        corr = np.diag(cross_correlation(xa, p)).tolist()
        if len(axes) > 1:
            folded = scattered_fold_fraction(xa, p)
    return {
        "low": q[0].tolist(), "high": q[1].tolist(), "mean": x.mean(0).tolist(), "std": x.std(0).tolist(),
        "axes": axes, "signs": signs, "folded": folded, "corr": corr,
    }  # fmt: skip


def response_row(model: LatentModel, episodes: Episodes, device, n: int = 8, n_local: int = 32) -> dict:
    """Diagonal of the latent's measured action response (:func:`action_response`) on the first
    ``n`` training episodes, as ``response_i``, and the share of frames of the first ``n_local``
    where it is weak or reversed in a latent neighbourhood (:func:`local_action_response`,
    below a quarter of the global response), as ``weak_response_i``: an unsupervised reading
    of a flat or folded axis. Empty for models without designated positions or with more
    latent axes than actions."""
    if not model.designated_position or model.latent_dim != episodes.action_dim:
        return {}
    m = min(max(n, n_local), episodes.num_episodes)
    x = np.concatenate([
        model.encode_mean(torch.from_numpy(episodes.frames[i : min(i + 8, m)]).to(device).flatten(0, 1)).cpu().numpy()
        for i in range(0, m, 8)
    ]).reshape(m, episodes.num_steps + 1, -1)  # fmt: skip
    r = action_response(x[:n], episodes.actions[:n])
    weak = weak_response_fraction(local_action_response(x[:n_local], episodes.actions[:n_local]))
    return {
        **{f"response_{i}": float(r[i, i]) for i in range(model.latent_dim)},
        **{f"weak_response_{i}": w for i, w in enumerate(weak)},
    }


def _signed_axes(model: LatentModel) -> bool:
    """Whether action ``i`` must push latent axis ``i`` its own way: the NewtonianVAE's positive
    diagonal ``C``. The unconstrained Full-NewtonianVAE (any ``C``) and the models without a
    designated position are only checked for a decoder that ignores the latent."""
    return isinstance(model, NewtonianVAE) and model.config.transition in ("diagonal", "fixed")


@torch.no_grad()
def recon_gain(model: LatentModel, frames: torch.Tensor, n: int = 256) -> float:
    """How much the decoder uses the latent: mean ``log p(I | x(I)) - log p(I | x(I'))`` in nats
    per frame over ``n`` training frames, ``x`` the posterior mean and ``I'`` another frame of
    the set (a fixed shuffle). 0 when the decoder draws the same image whatever ``x`` is."""
    idx = torch.linspace(0, len(frames) - 1, min(n, len(frames))).long()
    images = to_float_images(frames[idx])
    x, _ = model.encode(frames[idx])
    perm = torch.randperm(len(x), generator=torch.Generator().manual_seed(0)).to(x.device)
    return (model.log_likelihood(x, images) - model.log_likelihood(x[perm], images)).mean().item()


@dataclass
class _Starts:
    """Where a run with several starts stands: the current start, the finished candidates and,
    once chosen, the selected start."""

    start: int = 0
    candidates: list[dict] = field(default_factory=list)
    selected: int | None = None

    @property
    def current(self) -> int:
        """The start being trained: the selected one once chosen."""
        return self.start if self.selected is None else self.selected

    def seed(self, t_cfg: TrainConfig, restarts: list[dict]) -> int:
        """The seed of the current attempt. After the selection, the selected start's seed, then for
        each restart after the selection (entries marked ``after_selection``) its next attempt seed:
        never a seed tried before."""
        if self.selected is not None:
            chosen = next(c["seed"] for c in self.candidates if c["start"] == self.selected)
            return chosen + attempt_seed(0, sum(1 for r in restarts if r.get("after_selection")))
        return attempt_seed(t_cfg.seed, _attempts(restarts, self.start), self.start)


def _save_checkpoint(
    path: Path, model, opt, epoch: int, cfg: RunConfig, monitor: CollapseMonitor, stats, restarts: list[dict],
    reflected: list[dict], starts: _Starts,
) -> None:  # fmt: skip
    with atomic_path(path) as tmp:
        torch.save(
            {"model": model.state_dict(), "optimizer": opt.state_dict(), "epoch": epoch,
             "config": cfg.to_dict(), "warnings": monitor.warnings, "monitor": monitor.state_dict(),
             "latent_stats": stats, "attempt": len(restarts), "restarts": restarts,
             "reflected": reflected, "starts": asdict(starts)},
            tmp,
        )  # fmt: skip


def _copy_text(src: Path, dst: Path) -> None:
    with atomic_path(dst) as tmp:
        tmp.write_text(src.read_text() if src.exists() else "")


def _move(src: Path, dst: Path) -> None:
    src.replace(dst)


def _remove(path: Path) -> None:
    path.unlink(missing_ok=True)


def _finish_file_steps(run: Path, state: dict, log=print) -> None:
    """Complete the file steps that follow a checkpoint which recorded a restart or a start
    selection, if the run stopped between them. The checkpoint is the commit: every step after it
    is repeatable, so a run stopped anywhere resumes with the files of one that never stopped."""
    restarts = state.get("restarts", [])
    attempt = run / f"metrics_attempt{len(restarts) - 1}.jsonl"
    if restarts and not attempt.exists() and (run / "metrics.jsonl").exists():
        log(f"{run}: completing restart {len(restarts)}: the failed attempt's rows go to {attempt.name}")
        _move(run / "metrics.jsonl", attempt)
    selected = state.get("starts", {}).get("selected")
    if selected is None:
        return
    kept = run / f"metrics_start{selected}.jsonl"
    if kept.exists():
        log(f"{run}: completing the selection of start {selected + 1}: its rows go to metrics.jsonl")
        _copy_text(kept, run / "metrics.jsonl")
        _remove(kept)
    for path in sorted(run.glob("start*.pt")):
        _remove(path)


def _world() -> tuple[int, int]:
    """``(rank, world size)`` under ``torchrun`` (``torch.distributed`` initialised), else ``(0, 1)``."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def _broadcast(value):
    import torch.distributed as dist

    shared = [value]
    dist.broadcast_object_list(shared, src=0)
    return shared[0]


def _finite_on_every_rank(loss: torch.Tensor, world: int) -> bool:
    """Whether ``loss`` is finite on every process: all stop together, where one rank raising
    alone would leave the others waiting for its gradient in the all-reduce."""
    finite = torch.isfinite(loss.detach()).to(torch.float32).reshape(1)
    if world > 1:
        import torch.distributed as dist

        dist.all_reduce(finite, op=dist.ReduceOp.MIN)
    return bool(finite.item() > 0)


class _Loss(nn.Module):
    """The model's loss as ``forward``, so that DistributedDataParallel averages its gradients."""

    def __init__(self, model: LatentModel):
        super().__init__()
        self.model = model

    def forward(self, frames: torch.Tensor, actions: torch.Tensor, beta: float):
        return self.model.loss(Batch(frames, actions), beta)


def _loss_fn(model: LatentModel, world: int):
    if world == 1:
        return lambda batch, beta: model.loss(batch, beta)
    from torch.nn.parallel import DistributedDataParallel

    ddp = DistributedDataParallel(_Loss(model))
    return lambda batch, beta: ddp(batch.frames, batch.actions, beta)


def _freeze_transition(model: LatentModel, epoch: int) -> None:
    """Hold the NewtonianVAE's ``f`` (A, B, C) fixed during its ``transition_warmup`` epochs:
    its parameters get no gradient, so Adam leaves them and their state untouched."""
    if isinstance(model, NewtonianVAE) and model.config.transition_warmup > 0:
        for p in model.transition.parameters():
            p.requires_grad_(epoch >= model.config.transition_warmup)


def _fresh(cfg: RunConfig, seed: int, device):
    torch.manual_seed(seed)
    model = build_model(cfg).to(device)
    return model, torch.optim.Adam(model.parameters(), lr=cfg.train.lr), CollapseMonitor(model.latent_dim)


def train(run: Path, episodes: Episodes, cfg: RunConfig, progress: bool = True, log=print) -> tuple[LatentModel, dict]:
    """Train (or resume) the run in ``run``; return the model and a summary dict.

    ``cfg`` must already be the resolved config (see :func:`prepare_run`).
    """
    t_cfg = cfg.train
    device = torch.device(t_cfg.device)
    rank, world = _world()
    if rank != 0:  # one writer: rank 0 logs, writes metrics and checkpoints; every rank trains the same model
        log, progress = (lambda *_: None), False
    ckpt = run / "checkpoint.pt"
    state = read_checkpoint(ckpt, device) if ckpt.exists() else None
    if world > 1:  # every rank has read the run before rank 0 writes to it
        import torch.distributed as dist

        dist.barrier()
    cfg = replace(cfg, data_digest=cfg.data_digest or data_digest(episodes))
    if state is not None:
        recorded = state.get("config", {})
        check_same_data(run, recorded.get("data"), recorded.get("data_digest"), cfg.data, cfg.data_digest)
    restarts = list(state.get("restarts", [])) if state else []
    reflected = list(state.get("reflected", [])) if state else []
    starts = _Starts(**state["starts"]) if state and "starts" in state else _Starts()
    model, opt, monitor = _fresh(cfg, starts.seed(t_cfg, restarts), device)
    start_epoch = 0
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        for group in opt.param_groups:  # the run's config is the source of truth, as for every other setting
            group["lr"] = t_cfg.lr
        start_epoch = state["epoch"]
        monitor.load_state_dict(state.get("monitor", {"warnings": state.get("warnings", [])}))
        if rank == 0:
            _finish_file_steps(run, state, log)
            _truncate_jsonl(run / "metrics.jsonl", start_epoch, log)
        if start_epoch >= t_cfg.epochs:  # finished: reuse it as it is (no config rewrite, no new log files)
            log(f"reusing {run}: trained to epoch {start_epoch} of {t_cfg.epochs}")
            rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines() if x]
            model.eval()
            return model, {
                "epochs": start_epoch, "frames_per_s": rows[-1]["frames_per_s"] if rows else None,
                "last": rows[-1] if rows else None, "seconds": 0.0, "run_seconds": run_train_seconds(run),
                "warnings": list(monitor.warnings), "restarts": restarts, "reflected": reflected,
                "starts": starts.candidates, "selected": starts.selected, "reused": True,
            }  # fmt: skip
        log(f"resuming {run} from epoch {start_epoch}")
    episodes, val_episodes = split_frames(episodes, t_cfg.val_frames, t_cfg.test_frames)
    all_frames = torch.from_numpy(episodes.frames.reshape(-1, *episodes.frames.shape[2:])).to(device)
    positions = episodes.states[..., : episodes.action_dim].reshape(len(all_frames), -1)  # (M, 0): no true state
    if start_epoch == 0:
        model.prepare(all_frames)
    if rank == 0:
        if state is None:  # rows of a run stopped before its first checkpoint
            _truncate_jsonl(run / "metrics.jsonl", 0, log)
        write_json(run / "config.json", cfg.to_dict())

    sampler = WindowSampler(episodes, t_cfg.window, t_cfg.batch_size, device)
    writer = _tensorboard(run) if rank == 0 else None
    loss_fn = _loss_fn(model, world)

    def begin():
        """A fresh attempt of the current start, checkpointed at epoch 0."""
        fresh, fresh_opt, fresh_monitor = _fresh(cfg, starts.seed(t_cfg, restarts), device)
        fresh.prepare(all_frames)
        if rank == 0:
            stats0 = latent_stats(fresh, all_frames, positions)
            _save_checkpoint(ckpt, fresh, fresh_opt, 0, cfg, fresh_monitor, stats0, restarts, reflected, starts)
        return fresh, fresh_opt, fresh_monitor, _loss_fn(fresh, world)

    t0 = time.time()
    summary = {"epochs": start_epoch, "frames_per_s": None}
    epoch = start_epoch
    while epoch < t_cfg.epochs:
        seed = starts.seed(t_cfg, restarts)
        rng = _seed_epoch(seed, epoch)
        sums: dict[str, float] = {}
        n_batches = sampler.batches_per_epoch()
        frames, t_epoch = 0, time.time()
        bar = progress_bar(total=n_batches, desc=f"epoch {epoch + 1}/{t_cfg.epochs}", progress=progress, leave=False)
        model.train()
        _freeze_transition(model, epoch)
        for i, batch in enumerate(sampler.epoch(rng)):
            beta = kl_weight(epoch + i / n_batches, t_cfg.kl_start, t_cfg.kl_end, t_cfg.kl_low, t_cfg.kl_high)
            if world > 1:  # this rank's share of the batch: the averaged gradient is the whole batch's
                batch = Batch(batch.frames[rank::world], batch.actions[rank::world])
            loss, metrics = loss_fn(batch, beta)
            if not _finite_on_every_rank(loss, world):
                raise _non_finite("loss", epoch, i, ckpt, t_cfg.lr)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if t_cfg.grad_clip > 0:
                norm = torch.nn.utils.clip_grad_norm_(model.parameters(), t_cfg.grad_clip)
                if not torch.isfinite(norm):  # the step would write NaN into every parameter it clips
                    raise _non_finite("gradient", epoch, i, ckpt, t_cfg.lr)
            opt.step()
            for k, v in metrics.items():
                sums[k] = sums.get(k, 0.0) + v
            frames += batch.frames.shape[0] * batch.frames.shape[1]
            fps = frames / max(time.time() - t_epoch, 1e-9)
            bar.set_postfix(loss=f"{metrics['loss']:.1f}", kl=f"{metrics['kl']:.2f}", fps=f"{fps:.0f}")
            bar.update()
        bar.close()
        if world > 1:  # the epoch's metrics over every rank's share of the batches
            import torch.distributed as dist

            keys = sorted(sums)
            total = torch.tensor([sums[k] for k in keys], dtype=torch.float64)
            dist.all_reduce(total)
            sums = {k: float(v) / world for k, v in zip(keys, total, strict=True)}
        row = {k: v / n_batches for k, v in sums.items()}
        row.update(epoch=epoch + 1, frames_per_s=fps, seconds=time.time() - t_epoch)
        model.eval()
        row.update(response_row(model, episodes, device), recon_gain=recon_gain(model, all_frames))
        if val_episodes is not None:
            row.update(validation_loss(model, val_episodes, t_cfg, device))
        if world > 1:  # rank 0's row (its share of the batches) drives every rank's decisions
            row = _broadcast(row)
        row["attempt"] = len(restarts)
        check = epoch + 1 == t_cfg.restart_epoch
        if check and t_cfg.reflect_flipped and _signed_axes(model):
            for i in flipped_axes(row):
                r_i = row[f"response_{i}"]
                model.reflect_axis(i, opt)
                row[f"response_{i}"] = -r_i  # x_i -> -x_i negates its measured response exactly
                reflected.append({"seed": seed, "epoch": epoch + 1, "axis": i, "response": r_i})
                log(f"epoch {epoch + 1}: mirrored latent axis {i}, which action {i} moved the wrong way ({r_i:+.3g})")
        stats = latent_stats(model, all_frames, positions)
        if stats["folded"] is not None:
            row["folded"] = stats["folded"]
        for i, c in enumerate(stats["corr"] or []):
            row[f"corr_{i}"] = c
        # a start still being compared says whose warning it is (it is dropped if the start is)
        tag = f"start {starts.start + 1}/{t_cfg.starts}: " if t_cfg.starts > 1 and starts.selected is None else ""
        for w in monitor.update(row):
            log(f"{tag}warning: {w}")
        row["warnings"] = len(monitor.warnings)
        if rank == 0:
            _append_jsonl(run / "metrics.jsonl", row)
        if writer is not None:
            for k, v in row.items():
                writer.add_scalar(f"train/{k}", v, epoch + 1)
            writer.flush()
        dt = model.config.dt if isinstance(model, NewtonianVAE) else None
        reasons = (
            early_failures(row, flips=_signed_axes(model), dt=dt, weak_ratio=t_cfg.restart_weak_ratio)
            if check and t_cfg.restarts > 0
            else []
        )
        if reasons and _attempts(restarts, starts.current) == t_cfg.restarts:
            monitor.warnings.append(
                f"epoch {epoch + 1}: failed the early check ({'; '.join(reasons)}); no restarts left"
            )
            log(f"{tag}warning: {monitor.warnings[-1]}")
        elif reasons:
            restarts.append({"seed": seed, "epoch": epoch + 1, "reasons": reasons, "start": starts.current})
            if starts.selected is not None:  # the selected start fails a later check: its next seed, not its own
                restarts[-1]["after_selection"] = True
            log(
                f"restart {_attempts(restarts, starts.current)}/{t_cfg.restarts}: seed {seed} failed the check after "
                f"epoch {epoch + 1} ({'; '.join(reasons)}); starting again with seed {starts.seed(t_cfg, restarts)}"
            )
            model, opt, monitor, loss_fn = begin()  # its checkpoint records the restart: the commit
            if rank == 0:
                _move(run / "metrics.jsonl", run / f"metrics_attempt{len(restarts) - 1}.jsonl")
            epoch = 0
            continue
        if t_cfg.starts > 1 and starts.selected is None and epoch + 1 == min(t_cfg.select_epoch, t_cfg.epochs):
            starts.candidates.append({"start": starts.start, "seed": seed, "recon_gain": row["recon_gain"]})
            log(f"start {starts.start + 1}/{t_cfg.starts} (seed {seed}): recon gain {row['recon_gain']:.1f} "
                f"nats/frame at epoch {epoch + 1}")  # fmt: skip
            if len(starts.candidates) < t_cfg.starts:  # keep this start aside and begin the next
                if rank == 0:
                    _save_checkpoint(
                        run / f"start{starts.start}.pt", model, opt, epoch + 1, cfg, monitor, stats, restarts,
                        reflected, starts,
                    )  # fmt: skip
                    _copy_text(run / "metrics.jsonl", run / f"metrics_start{starts.start}.jsonl")
                starts.start += 1
                model, opt, monitor, loss_fn = begin()  # the commit: a resume truncates metrics.jsonl
                epoch = 0
                if rank == 0:
                    _remove(run / "metrics.jsonl")
                continue
            best = max(starts.candidates, key=lambda c: c["recon_gain"])
            starts.selected = best["start"]
            log(f"selected start {best['start'] + 1} (seed {best['seed']}, recon gain {best['recon_gain']:.1f})")
            if best["start"] != starts.start:
                if world > 1:
                    import torch.distributed as dist

                    dist.barrier()
                kept = read_checkpoint(run / f"start{best['start']}.pt", device)
                model.load_state_dict(kept["model"])
                opt.load_state_dict(kept["optimizer"])
                monitor.load_state_dict(kept["monitor"])
                stats = kept["latent_stats"]
                rows = (run / f"metrics_start{best['start']}.jsonl").read_text().splitlines()
                row = json.loads(rows[-1])
                if world > 1:  # every rank has read the kept start before rank 0 removes its files
                    dist.barrier()
                if rank == 0:
                    _copy_text(run / "metrics.jsonl", run / f"metrics_start{starts.start}.jsonl")
            if rank == 0:  # the checkpoint records the selection: the commit; the steps after it repeat on resume
                _save_checkpoint(ckpt, model, opt, epoch + 1, cfg, monitor, stats, restarts, reflected, starts)
                _finish_file_steps(run, {"starts": asdict(starts)}, log=lambda *_: None)
        if rank == 0:
            _save_checkpoint(ckpt, model, opt, epoch + 1, cfg, monitor, stats, restarts, reflected, starts)
        summary.update(epochs=epoch + 1, frames_per_s=fps, last=row)
        log(  # one line per epoch, with or without a bar: what a log file keeps
            f"epoch {epoch + 1}/{t_cfg.epochs}  loss {row['loss']:.1f}  recon {row['recon']:.1f}  "
            f"kl {row['kl']:.3f} (w {row['kl_weight']:.3f})  spread "
            + " ".join(f"{row[f'spread_{j}']:.3f}" for j in range(model.latent_dim))
            + f"  {fps:.0f} frames/s"
        )
        out_of_time = t_cfg.minutes is not None and time.time() - t0 > 60 * t_cfg.minutes
        if world > 1:
            out_of_time = _broadcast(out_of_time)
        if out_of_time:
            log(f"stopping after epoch {epoch + 1}: the {t_cfg.minutes} minute budget is spent")
            break
        epoch += 1
    if writer is not None:
        writer.close()
    summary.update(
        seconds=time.time() - t0, run_seconds=run_train_seconds(run), warnings=list(monitor.warnings),
        restarts=restarts, reflected=reflected, starts=starts.candidates, selected=starts.selected,
    )  # fmt: skip
    model.eval()
    return model, summary


def _non_finite(what: str, epoch: int, batch: int, ckpt: Path, lr: float) -> UserError:
    """The one-line error for a non-finite loss or gradient in batch ``batch`` of epoch ``epoch``
    (both from 0). The checkpoint on disk is the one of the last finished epoch, ``epoch`` (a
    resume replays the same batches, so only another learning rate gets past them)."""
    lower = lr / 3 if f"{lr / 3:.2g}" != f"{TrainConfig.lr:.2g}" else lr / 4  # the default --lr is not taken
    way_out = f"a lower --lr than the run's {lr:g} (e.g. --lr {lower:.2g})"
    where = f"non-finite {what} at epoch {epoch + 1}, batch {batch + 1}"
    if not ckpt.exists():
        return UserError(f"{where}, before the first checkpoint (nothing is kept): train again with {way_out}")
    return UserError(f"{where}: stopped; the last good checkpoint is epoch {epoch} ({ckpt}); run the same command "
                     f"again with {way_out}: the run resumes from it at that rate")  # fmt: skip


def run_train_seconds(run: Path) -> float:
    """Training time of ``run`` over all its epochs, resumed sessions, restarted attempts and
    starts not selected included (from ``metrics*.jsonl``)."""
    paths = [*sorted(Path(run).glob("metrics_attempt*.jsonl")), *sorted(Path(run).glob("metrics_start*.jsonl"))]
    paths.append(Path(run) / "metrics.jsonl")
    return float(
        sum(json.loads(line)["seconds"] for p in paths if p.exists() for line in p.read_text().splitlines() if line)
    )


def _truncate_jsonl(path: Path, epoch: int, log=print) -> None:
    """Drop rows past ``epoch`` (an epoch logged but interrupted before its checkpoint) and a torn
    last line (a row cut off as it was written, by a run that appended rows in place: its epoch
    was never checkpointed, since a row is written before its checkpoint)."""
    if not path.exists():
        return
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    rows = []
    for n, line in enumerate(lines, 1):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if n < len(lines):
                raise UserError(f"{path}: line {n} is not a JSON row (only a torn last line is repaired)") from None
            log(f"{path}: dropped a torn last line ({len(line)} characters of a row cut off as it was written)")
            continue
        if row["epoch"] <= epoch:
            rows.append(line)
    with atomic_path(path) as tmp:
        tmp.write_text("".join(r + "\n" for r in rows))


def _append_jsonl(path: Path, row: dict) -> None:
    """Add ``row`` as the last line, atomically: a run stopped as it writes leaves the file with or
    without the row, never part of it."""
    old = path.read_text() if path.exists() else ""
    with atomic_path(path) as tmp:
        tmp.write_text(old + json.dumps(row) + "\n")


def _tensorboard(run: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(run / "tensorboard"))
