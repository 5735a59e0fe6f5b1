"""How well a latent recovers the true configuration (paper, Fig. 2)."""

from __future__ import annotations

import itertools

import numpy as np

from ..control.axes import cross_correlation


def match_axes(x: np.ndarray, positions: np.ndarray, names: tuple[str, ...]) -> list[dict]:
    """Match latent axes and true coordinates one to one, maximising the summed |correlation|.

    ``x (N, D)``, ``positions (N, K)``: with ``D <= K`` every latent axis gets a coordinate,
    with ``D > K`` (E2C, VAE) every coordinate gets an axis. Each entry gives the axis, the
    coordinate, the signed correlation and its sign, in axis order.
    """
    d, k = x.shape[1], positions.shape[1]
    corr = cross_correlation(x, positions)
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


def action_response(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Latent acceleration per unit action on recorded episodes, ``(action_dim, latent_dim)``.

    ``x (E, T+1, D)`` encodes frames ``I_0..I_T`` and ``u (E, T, K)`` the actions, ``u_t``
    taking ``I_t`` to ``I_{t+1}``. The second difference ``x_{t+1} - 2 x_t + x_{t-1}`` is
    regressed on ``u_t`` (with an intercept). For the NewtonianVAE the diagonal must be
    positive, as its ``C`` is: a negative entry is an axis that the true action moves against
    the model's belief, and P-control along it diverges.
    """
    a = (x[:, 2:] - 2 * x[:, 1:-1] + x[:, :-2]).reshape(-1, x.shape[-1])
    uu = u[:, 1:].reshape(-1, u.shape[-1])
    design = np.concatenate([uu, np.ones((len(uu), 1))], 1)
    coef, *_ = np.linalg.lstsq(design, a, rcond=None)
    return coef[:-1]


def axes_against_action(response: np.ndarray) -> list[int]:
    """Latent axes ``i`` that action ``i`` accelerates the wrong way (``response[i, i] <= 0``);
    empty when latent and action dimensions differ."""
    if response.shape[0] != response.shape[1]:
        return []
    return [i for i in range(len(response)) if response[i, i] <= 0]


def latent_summary(
    x: np.ndarray, positions: np.ndarray, names: tuple[str, ...], goal_names: tuple[str, ...] | None = None
) -> dict:
    """``min_abs_correlation`` is over the coordinates in ``goal_names`` (default: all), those the
    task's goal distance counts: Fetch's gripper opening is matched and reported but not in it."""
    matches = match_axes(x, positions, names)
    counted = [m for m in matches if goal_names is None or m["coordinate"] in goal_names]
    return {
        "axes": matches,
        "min_abs_correlation": float(min(abs(m["correlation"]) for m in counted)),
        "latent_std": x.std(0).tolist(),
        "latent_range": [x.min(0).tolist(), x.max(0).tolist()],
        "linear_fit_rmse": linear_fit_error(x, positions),
        "cubic_fit_r2": cubic_fit_r2(x, positions),
    }


def fold_map(x: np.ndarray, g0: np.ndarray, g1: np.ndarray) -> np.ndarray:
    """Orientation of the latent over a grid of two true coordinates.

    ``x (N0, N1, 2)`` holds the latent axes matched to coordinates 0 and 1, encoded from frames
    rendered at ``(g0[i], g1[j])``. Returns ``det(dx/dp)`` at the interior grid points by central
    differences, divided by the median ``|det|`` and signed so that the median is positive:
    about 1 where the map is regular, near 0 where it flattens and negative where it folds
    (two configurations nearby then share a latent, and a goal image there is ambiguous for
    any controller acting on ``x``).
    """
    d0 = (x[2:, 1:-1] - x[:-2, 1:-1]) / (g0[2:] - g0[:-2])[:, None, None]
    d1 = (x[1:-1, 2:] - x[1:-1, :-2]) / (g1[2:] - g1[:-2])[None, :, None]
    det = d0[..., 0] * d1[..., 1] - d0[..., 1] * d1[..., 0]
    med = np.median(det)
    return det * np.sign(med or 1.0) / max(float(np.median(np.abs(det))), 1e-300)


def fold_summary(rel: np.ndarray, weak: float = 0.2) -> dict:
    """Fractions of the grid of :func:`fold_map` that fold (``< 0``) or nearly flatten (``< weak``)."""
    return {"folded_fraction": float((rel < 0).mean()), "weak_fraction": float((rel < weak).mean())}


def scattered_fold_fraction(x: np.ndarray, positions: np.ndarray, k: int = 24, max_points: int = 2048) -> float:
    """Share of scattered samples where the latent folds, without rendering a grid.

    ``x (N, K)`` are the latent axes matched to the true coordinates ``positions (N, K)`` (e.g.
    training frames and their recorded states). At each of (up to) ``max_points`` samples the
    Jacobian ``dx/dp`` is fitted by least squares over its ``k`` nearest neighbours in ``p``
    (each coordinate in units of its standard deviation); the result is the fraction where the
    determinant of its block for the first two coordinates (those of :func:`fold_map`'s grid;
    the others are regressed out) has the opposite sign to the median one.
    """
    idx = np.linspace(0, len(x) - 1, min(max_points, len(x))).astype(int)
    x, p = np.asarray(x, float)[idx], np.asarray(positions, float)[idx]
    k = min(k, len(p) - 1)  # a small data set has fewer neighbours
    if k < p.shape[1]:
        return float("nan")  # too few samples to fit a Jacobian
    p = (p - p.mean(0)) / np.maximum(p.std(0), 1e-12)
    sq = (p**2).sum(1)
    d2 = sq[:, None] + sq[None, :] - 2 * p @ p.T  # (N, N) without an (N, N, K) difference array
    nn = np.argpartition(d2, k, axis=1)[:, : k + 1]
    dp = p[nn] - p[:, None, :]
    dx = x[nn] - x[:, None, :]
    gram = dp.transpose(0, 2, 1) @ dp + 1e-9 * np.eye(p.shape[1])
    jac = np.linalg.solve(gram, dp.transpose(0, 2, 1) @ dx)  # (N, K, K): dx = dp @ jac
    det = np.linalg.det(jac[:, :2, :2])
    return float((det * np.sign(np.median(det) or 1.0) < 0).mean())


def local_action_response(x: np.ndarray, u: np.ndarray, k: int = 64, max_points: int = 2048) -> np.ndarray:
    """Action response of each latent axis in latent neighbourhoods, relative to the global one.

    ``x (E, T+1, D)`` encodes frames ``I_0..I_T`` of recorded episodes and ``u (E, T, D)`` their
    actions. At (up to) ``max_points`` frames ``t`` the second difference
    ``x_{t+1,i} - 2 x_{t,i} + x_{t-1,i}`` is regressed on ``u_{t,i}`` (with an intercept,
    ``x_{t,i} - x_{t-1,i}`` and ``x_{t,i}``, eq. (nvae_trans) locally linearised) over the ``k``
    frames nearest in the latent (each axis in units of its spread), and the slope divided
    by the same regression's slope over all frames. Returns ``(M, D)``: about 1 where the
    latent is regular, near 0 where an axis is flat (frames in different states share a
    latent), negative where it is reversed; a neighbourhood across a fold mixes both sheets
    and reads low. Unlike :func:`fold_map` it needs no true state, only frames and actions.
    """
    acc = (x[:, 2:] - 2 * x[:, 1:-1] + x[:, :-2]).reshape(-1, x.shape[-1])
    vel = (x[:, 1:-1] - x[:, :-2]).reshape(-1, x.shape[-1])
    pos = x[:, 1:-1].reshape(-1, x.shape[-1])
    act = u[:, 1:].reshape(-1, u.shape[-1])[:, : x.shape[-1]]
    z = (pos - pos.mean(0)) / np.maximum(pos.std(0), 1e-12)
    query = np.linspace(0, len(z) - 1, min(max_points, len(z))).astype(int)
    k = min(k, len(z) - 1)
    nn = np.concatenate(
        [
            np.argpartition(((z[q, None, :] - z[None]) ** 2).sum(-1), k, axis=1)[:, :k]
            for q in np.array_split(query, max(1, len(query) // 256))
        ]
    )
    out = np.empty((len(query), x.shape[-1]))
    for i in range(x.shape[-1]):
        design = np.stack([np.ones(len(z)), vel[:, i], pos[:, i], act[:, i]], -1)
        whole, *_ = np.linalg.lstsq(design, acc[:, i], rcond=None)
        d, a = design[nn], acc[nn, i]  # (M, k, 4), (M, k)
        gram = d.transpose(0, 2, 1) @ d + 1e-9 * np.eye(4)
        coef = np.linalg.solve(gram, (d.transpose(0, 2, 1) @ a[..., None]))[..., 0]
        out[:, i] = coef[:, 3] / (whole[3] if abs(whole[3]) > 1e-12 else 1e-12)
    return out


def weak_response_fraction(rel: np.ndarray, weak: float = 0.25) -> list[float]:
    """Per axis, the share of :func:`local_action_response` below ``weak`` of the global response."""
    return (np.asarray(rel) < weak).mean(0).tolist()
