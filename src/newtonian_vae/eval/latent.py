"""How well a latent recovers the true configuration (paper, Fig. 2)."""

from __future__ import annotations

import itertools

import numpy as np


def match_axes(x: np.ndarray, positions: np.ndarray, names: tuple[str, ...]) -> list[dict]:
    """Match latent axes and true coordinates one to one, maximising the summed |correlation|.

    ``x (N, D)``, ``positions (N, K)``: with ``D <= K`` every latent axis gets a coordinate,
    with ``D > K`` (E2C, VAE) every coordinate gets an axis. Each entry gives the axis, the
    coordinate, the signed correlation and its sign, in axis order.
    """
    d, k = x.shape[1], positions.shape[1]
    corr = np.nan_to_num(np.corrcoef(np.concatenate([x, positions], 1).T)[:d, d:])
    if d <= k:
        best = max(itertools.permutations(range(k), d), key=lambda p: sum(abs(corr[i, j]) for i, j in enumerate(p)))
        pairs = list(enumerate(best))
    else:
        best = max(itertools.permutations(range(d), k), key=lambda p: sum(abs(corr[a, j]) for j, a in enumerate(p)))
        pairs = sorted((a, j) for j, a in enumerate(best))
    return [
        {"axis": i, "coordinate": names[j], "correlation": float(corr[i, j]), "sign": int(np.sign(corr[i, j]) or 1)}
        for i, j in pairs
    ]


def linear_fit_error(x: np.ndarray, positions: np.ndarray) -> float:
    """RMS error of the best affine map from ``x`` to ``positions`` (in the state's units)."""
    design = np.concatenate([x, np.ones((len(x), 1))], 1)
    coef, *_ = np.linalg.lstsq(design, positions, rcond=None)
    return float(np.sqrt(((design @ coef - positions) ** 2).sum(-1).mean()))


def cubic_fit_r2(x: np.ndarray, positions: np.ndarray) -> list[float]:
    """R^2 of each latent axis regressed on a cubic polynomial of the true coordinates.

    Near 1 while the correlation is lower: the axis is a smooth function of the state, but a
    bent or mixed one (the reacher's diagonal transition on coupled joints gives such axes).
    """
    p = (positions - positions.mean(0)) / (positions.std(0) + 1e-12)
    k = p.shape[1]
    powers = [e for e in itertools.product(range(4), repeat=k) if 0 < sum(e) <= 3]
    design = np.concatenate([np.ones((len(p), 1)), np.stack([np.prod(p**e, 1) for e in powers], 1)], 1)
    coef, *_ = np.linalg.lstsq(design, x, rcond=None)
    res = x - design @ coef
    return (1 - res.var(0) / np.maximum(x.var(0), 1e-300)).tolist()


def latent_summary(x: np.ndarray, positions: np.ndarray, names: tuple[str, ...]) -> dict:
    matches = match_axes(x, positions, names)
    return {
        "axes": matches,
        "min_abs_correlation": float(min(abs(m["correlation"]) for m in matches)),
        "latent_std": x.std(0).tolist(),
        "latent_range": [x.min(0).tolist(), x.max(0).tolist()],
        "linear_fit_rmse": linear_fit_error(x, positions),
        "cubic_fit_r2": cubic_fit_r2(x, positions),
    }
