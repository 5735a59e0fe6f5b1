"""Which damping the NewtonianVAE's prior prefers for a latent of a given scale (docs/reliability.md §3).

The diagonal transition with ``A = 0`` (eq. nvae_trans) predicts, per axis,

    x_{t+1} - x_t = b (x_t - x_{t-1}) + g u_t,     b = 1 + dt B,  g = dt^2 C,

and the 2-step ELBO (Appendix B) predicts again from that prediction, so that
``x_{t+2} - x_t = (1 + b) (b d_t + g u_t) + g u_{t+1}`` with ``d_t = x_t - x_{t-1}``. With the
KL to a fixed-sigma prior, the prior's mean error is a squared error. :func:`best_transition`
fits ``(b, g)`` to a latent ``x = k * q + noise`` of true coordinates ``q`` by least squares over
both predictions, with ``g`` held at or above a floor. A floor far above the per-step motion of
the latent forces a step that the latent does not make; ``b -> -1`` (``dt B -> -2``) makes
``1 + b -> 0`` and cancels the first action's step, which is how a collapsed run escapes.
"""

from __future__ import annotations

import numpy as np


def _errors(b: float, g: float, d_t, u_t, u_n, d_n1, d_n2):
    """Errors of the first and the 2-step prediction (arrays of the same shape)."""
    e1 = d_n1 - (b * d_t + g * u_t)
    e2 = (d_n1 + d_n2) - ((1 + b) * (b * d_t + g * u_t) + g * u_n)
    return e1, e2


def best_transition(
    x: np.ndarray, u: np.ndarray, dt: float, gain_min: float = 0.0, b_grid: np.ndarray | None = None
) -> dict:
    """Least-squares ``dt B`` and ``dt^2 C`` of one latent axis, with ``dt^2 C >= gain_min``.

    ``x (E, T+1)`` latent of one axis over episodes, ``u (E, T)`` its action (``u_t`` takes frame
    ``t`` to ``t+1``). Returns ``dt_B``, ``gain`` (``dt^2 C``), ``rms`` (of both predictions'
    errors) and ``floor_active`` (the floor binds). ``dt`` only labels the result: the fit is
    in per-step units.
    """
    d = np.diff(x, axis=1)  # d[:, t] = x_{t+1} - x_t
    d_t, d_n1, d_n2 = d[:, :-2].ravel(), d[:, 1:-1].ravel(), d[:, 2:].ravel()
    u_t, u_n = u[:, 1:-1].ravel(), u[:, 2:].ravel()
    grid = np.linspace(-1.2, 1.2, 481) if b_grid is None else b_grid
    best = None
    for b in grid:
        # Both errors are linear in g: e = r - g * s, so the best g solves one linear equation.
        r1, r2 = _errors(b, 0.0, d_t, u_t, u_n, d_n1, d_n2)
        s1, s2 = u_t, (1 + b) * u_t + u_n
        den = (s1 @ s1) + (s2 @ s2)
        free = ((r1 @ s1) + (r2 @ s2)) / den if den > 0 else 0.0
        g = max(free, gain_min)
        e1, e2 = _errors(b, g, d_t, u_t, u_n, d_n1, d_n2)
        sse = (e1 @ e1) + (e2 @ e2)
        if best is None or sse < best[0]:
            best = (sse, b, g, free < gain_min)
    sse, b, g, binds = best
    n = 2 * len(d_t)
    return {"dt_B": float(b - 1.0), "gain": float(g), "rms": float(np.sqrt(sse / n)), "floor_active": bool(binds)}


def damping_by_scale(
    q: np.ndarray, u: np.ndarray, dt: float, scales, noise: float = 0.05, gain_min: float = 0.0, seed: int = 0
) -> list[dict]:
    """:func:`best_transition` for latents ``x = k q + N(0, noise^2)`` at each scale ``k``
    (``q (E, T+1)`` true coordinate, ``u (E, T)``), with the floor ``gain_min``. ``k = 0`` is a
    collapsed (constant) latent carrying only the posterior's noise."""
    rng = np.random.default_rng(seed)
    out = []
    for k in scales:
        x = k * q + noise * rng.standard_normal(q.shape)
        out.append({"scale": float(k), **best_transition(x, u, dt, gain_min)})
    return out
