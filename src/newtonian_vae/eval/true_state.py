"""The latent against the true state, read each epoch and kept in the checkpoint: its range (which
controllers use), the axes matched to the true coordinates for models without designated
positions, the correlations and the fold share. Logged; no training decision reads the true state."""

from __future__ import annotations

import numpy as np
import torch

from ..control.axes import cross_correlation, select_axes
from ..models.base import LatentModel
from .latent import scattered_fold_fraction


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
        "low": q[0].tolist(),
        "high": q[1].tolist(),
        "mean": x.mean(0).tolist(),
        "std": x.std(0).tolist(),
        "axes": axes,
        "signs": signs,
        "folded": folded,
        "corr": corr,
    }
