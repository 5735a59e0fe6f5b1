"""What a training run carries: the current attempt (model, optimiser, collapse monitor), the
records its checkpoint keeps (restarts, mirrored axes, starts), and what stays fixed over the run."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..data.episodes import Episodes
from ..eval.true_state import latent_stats
from ..models import build_model
from ..models.base import LatentModel
from . import run_files as files
from .collapse import CollapseMonitor
from .config import RunConfig, TrainConfig
from .distributed import loss_fn


def attempt_seed(seed: int, attempt: int, start: int = 0) -> int:
    """Seed of attempt ``attempt`` (0 is the first) of start ``start`` of a run with seed ``seed``."""
    return seed + 10_000 * attempt + 1_000_000 * start


def attempts(restarts: list[dict], start: int) -> int:
    """Restarts so far within start ``start`` (entries without a start are start 0's)."""
    return sum(1 for r in restarts if r.get("start", 0) == start)


@dataclass
class Starts:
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
        return attempt_seed(t_cfg.seed, attempts(restarts, self.start), self.start)


def fresh(cfg: RunConfig, seed: int, device):
    torch.manual_seed(seed)
    model = build_model(cfg).to(device)
    return model, torch.optim.Adam(model.parameters(), lr=cfg.train.lr), CollapseMonitor(model.latent_dim)


@dataclass
class State:
    """What one training run carries from epoch to epoch: the current attempt (model, optimiser,
    monitor) and the records the checkpoint keeps (restarts, mirrored axes, starts)."""

    model: LatentModel
    opt: torch.optim.Optimizer
    monitor: CollapseMonitor
    restarts: list[dict]
    reflected: list[dict]
    starts: Starts
    epoch: int = 0

    def save(self, path: Path, cfg: RunConfig, epoch: int, stats: dict) -> None:
        files.save_checkpoint(
            path, self.model, self.opt, epoch, cfg, self.monitor, stats, self.restarts, self.reflected, self.starts
        )


@dataclass
class Context:
    """What stays fixed over a run: its folder, config, data and process."""

    run: Path
    cfg: RunConfig
    device: torch.device
    rank: int
    world: int
    episodes: Episodes
    val_episodes: Episodes | None
    all_frames: torch.Tensor
    positions: np.ndarray
    log: object

    @property
    def ckpt(self) -> Path:
        return self.run / "checkpoint.pt"

    def begin(self, st: State):
        """A fresh attempt of the current start, checkpointed at epoch 0; returns its loss."""
        st.model, st.opt, st.monitor = fresh(self.cfg, st.starts.seed(self.cfg.train, st.restarts), self.device)
        st.model.prepare(self.all_frames)
        if self.rank == 0:
            st.save(self.ckpt, self.cfg, 0, latent_stats(st.model, self.all_frames, self.positions))
        return loss_fn(st.model, self.world)
