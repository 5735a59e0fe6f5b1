"""How well a latent recovers the true configuration (paper, Fig. 2)."""

from __future__ import annotations

import itertools

import numpy as np


def match_axes(x: np.ndarray, positions: np.ndarray, names: tuple[str, ...]) -> list[dict]:
    """Match every latent axis to the true coordinate it correlates with best.

    ``x (N, D)``, ``positions (N, K)`` with ``K >= D``. The assignment maximises the summed
    |correlation| over one-to-one matchings; each entry gives the axis, the coordinate, the
    signed correlation and its sign.
    """
    d, k = x.shape[1], positions.shape[1]
    corr = np.nan_to_num(np.corrcoef(np.concatenate([x, positions], 1).T)[:d, d:])
    best = max(itertools.permutations(range(k), d), key=lambda p: sum(abs(corr[i, j]) for i, j in enumerate(p)))
    return [
        {"axis": i, "coordinate": names[j], "correlation": float(corr[i, j]), "sign": int(np.sign(corr[i, j]) or 1)}
        for i, j in enumerate(best)
    ]


def linear_fit_error(x: np.ndarray, positions: np.ndarray) -> float:
    """RMS error of the best affine map from ``x`` to ``positions`` (in the state's units)."""
    design = np.concatenate([x, np.ones((len(x), 1))], 1)
    coef, *_ = np.linalg.lstsq(design, positions, rcond=None)
    return float(np.sqrt(((design @ coef - positions) ** 2).sum(-1).mean()))


def latent_summary(x: np.ndarray, positions: np.ndarray, names: tuple[str, ...]) -> dict:
    matches = match_axes(x, positions, names)
    return {
        "axes": matches,
        "min_abs_correlation": float(min(abs(m["correlation"]) for m in matches)),
        "latent_std": x.std(0).tolist(),
        "latent_range": [x.min(0).tolist(), x.max(0).tolist()],
        "linear_fit_rmse": linear_fit_error(x, positions),
    }
