"""Demonstrations in latent space: ``D_x = {(x_1, u_1), ..., (x_T, u_T)}`` (paper, section 5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.evaluate import encode_frames
from ..data.episodes import Episodes
from ..models.base import LatentModel


@dataclass
class LatentDemos:
    """Encoded demonstrations.

    ``x (N, T+1, D)``: posterior means of the frames; ``u (N, T, du)``: the recorded actions,
    ``u[:, t]`` applied after frame ``t``; ``v (N, T+1, D)``: finite-difference velocities
    ``(x_t - x_{t-1}) / dt`` as in the model (``v[:, 0] = 0``); ``states (N, T+1, ds)``: the
    recorded true states (for scoring only); ``scale`` and ``center (D,)``: the latent's
    half-range and mid-point over the run's training frames, so that ``(x - center) / scale``
    spans about [-1, 1].
    """

    x: np.ndarray
    u: np.ndarray
    v: np.ndarray
    states: np.ndarray
    dt: float
    scale: np.ndarray
    center: np.ndarray

    @property
    def num_demos(self) -> int:
        return self.x.shape[0]

    def first(self, n: int) -> LatentDemos:
        return LatentDemos(self.x[:n], self.u[:n], self.v[:n], self.states[:n], self.dt, self.scale, self.center)

    def normalise(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) - self.center) / self.scale

    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Normalised ``x_t`` and ``u_t`` for every step of every demonstration, ``(N*T, D)``, ``(N*T, du)``."""
        x = self.normalise(self.x[:, :-1]).reshape(-1, self.x.shape[-1])
        return x, self.u.reshape(-1, self.u.shape[-1])


def latent_frame(latent_stats: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(center, scale)`` of the latent from a checkpoint's ``latent_stats``."""
    low, high = np.asarray(latent_stats["low"], float), np.asarray(latent_stats["high"], float)
    return (low + high) / 2, np.maximum((high - low) / 2, 1e-8)


def encode_demos(model: LatentModel, episodes: Episodes, latent_stats: dict) -> LatentDemos:
    """Encode every frame of ``episodes`` with ``q(x | I)`` (posterior means)."""
    n, t1 = episodes.frames.shape[:2]
    x = encode_frames(model, episodes.frames.reshape(-1, *episodes.frames.shape[2:])).reshape(n, t1, -1)
    v = np.zeros_like(x)
    v[:, 1:] = np.diff(x, axis=1) / episodes.dt
    center, scale = latent_frame(latent_stats)
    return LatentDemos(x, episodes.actions.astype(np.float64), v, episodes.states, episodes.dt, scale, center)
