"""Batches of fixed-length windows cut from episodes, for sequence training."""

from __future__ import annotations

import numpy as np
import torch

from ..data.episodes import Episodes
from ..models.base import Batch


class WindowSampler:
    """One epoch = every episode cut into non-overlapping windows of ``length`` frames at a
    random offset, shuffled into batches. The data set lives on ``device`` as uint8."""

    def __init__(self, episodes: Episodes, length: int, batch_size: int, device: torch.device | str = "cpu"):
        if episodes.num_steps + 1 < length:
            raise ValueError(f"episodes have {episodes.num_steps + 1} frames, fewer than the window length {length}")
        self.frames = torch.from_numpy(episodes.frames).to(device)
        self.actions = torch.from_numpy(episodes.actions.astype(np.float32)).to(device)
        self.length, self.batch_size = length, batch_size
        self.num_frames = self.frames.shape[1]

    def batches_per_epoch(self) -> int:
        # windows per episode at the worst offset (length - 1), so every epoch is as long
        per_episode = (self.num_frames - 2 * self.length + 1) // self.length + 1
        return max(1, (len(self.frames) * per_episode) // self.batch_size)

    def epoch(self, rng: np.random.Generator):
        """Yield :class:`Batch` es; ``rng`` fixes the offset and the order."""
        n, length = len(self.frames), self.length
        offset = int(rng.integers(0, min(length, self.num_frames - length + 1)))
        starts = np.arange(offset, self.num_frames - length + 1, length)
        pairs = np.stack(np.meshgrid(np.arange(n), starts, indexing="ij"), -1).reshape(-1, 2)
        pairs = pairs[rng.permutation(len(pairs))]
        span = torch.arange(length, device=self.frames.device)
        for i in range(self.batches_per_epoch()):
            chunk = torch.from_numpy(pairs[i * self.batch_size : (i + 1) * self.batch_size]).to(self.frames.device)
            if len(chunk) == 0:
                break
            ep, t0 = chunk[:, :1], chunk[:, 1:]
            yield Batch(self.frames[ep, t0 + span], self.actions[ep, t0 + span[:-1]])
