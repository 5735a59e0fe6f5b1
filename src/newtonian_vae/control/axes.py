"""Which latent coordinates a controller acts on."""

from __future__ import annotations

import itertools

import numpy as np


def cross_correlation(x: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Correlation ``(D, K)`` of each latent axis of ``x (N, D)`` with each coordinate of
    ``positions (N, K)``; 0 where either is constant."""
    d = x.shape[1]
    return np.nan_to_num(np.corrcoef(np.concatenate([x, positions], 1).T)[:d, d:])


def select_axes(x: np.ndarray, positions: np.ndarray) -> tuple[list[int], list[int]]:
    """For models without designated position coordinates (E2C, VAE): the latent axis for each
    true coordinate, maximising the summed |correlation| over one-to-one choices, and the sign
    of each correlation. ``x (N, D)``, ``positions (N, K)`` with ``D >= K``.

    This uses the true state, as the paper did by inspecting every coordinate pair (section 4);
    the NewtonianVAE needs no such step.
    """
    d, k = x.shape[1], positions.shape[1]
    corr = cross_correlation(x, positions)
    best = max(itertools.permutations(range(d), k), key=lambda p: sum(abs(corr[a, j]) for j, a in enumerate(p)))
    return list(best), [int(np.sign(corr[a, j]) or 1) for j, a in enumerate(best)]
