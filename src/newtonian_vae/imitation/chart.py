"""An action-aligned chart of the latent: coordinates in which a velocity-commanded robot's actions
add up (an extension beside the paper's mixture fitted in the latent itself).

The mixture of P-controllers (eq. mdn) assumes every demonstrated law ``u = K (g - x)`` is linear in
the latent. The small-data preset's latent (Appendix B: A = 0, B = 0, C = 1) is a smooth but
nonlinear image of the robot's position, so a law linear in the position is not linear in it. When
the actions command a velocity (the PR2 setting; Fetch's gripper target), the displacement over
``k`` steps is about the sum of the ``k`` actions; the chart

    phi(x) = W^T f(x),   f: the monomials of the normalised latent up to ``degree``,

is fitted by ridge least squares to ``phi(x_{t+k}) - phi(x_t) = sum_{s=t}^{t+k-1} u_s`` for
``k = 1 .. horizon`` from frames, actions and their order only (differences over several steps keep
the robot's lag behind its command from biasing the map). A law linear in the position is then
linear in ``phi``; a coordinate the actions never move gets a constant ``phi``. The premise is a
robot that follows its command within about a step: where the position closes only half its gap to
the command per step, the chart is no straighter than the latent (a synthetic test pins both).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

#: Chosen among degree 2 and 3 and horizon 1, 4 and 12 on the stand-in's validation seeds
#: (docs/recorded.md, "Why the paper's fit misses, measured"; the seeds' roles: docs/seeds.md).
DEGREE, HORIZON, RIDGE = 3, 12, 1e-3


def monomials(z: np.ndarray, degree: int) -> np.ndarray:
    """``(T, F)``: 1 and every product of up to ``degree`` coordinates of ``z (T, D)``."""
    cols = [np.ones(len(z))]
    for d in range(1, degree + 1):
        for idx in itertools.combinations_with_replacement(range(z.shape[1]), d):
            cols.append(np.prod(z[:, list(idx)], 1))
    return np.stack(cols, 1)


@dataclass
class ActionChart:
    """``phi``, normalised to zero mean and unit spread per coordinate over the frames it was fitted on."""

    degree: int
    #: ``(F, du)``: the chart's weights on the monomials.
    weights: np.ndarray
    center: np.ndarray
    scale: np.ndarray

    def raw(self, z: np.ndarray) -> np.ndarray:
        """``phi(z)`` in action units (one unit: the displacement of one step of unit action)."""
        return monomials(np.asarray(z, np.float64), self.degree) @ self.weights

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """Normalised chart coordinates ``(T, du)`` of normalised latents ``z (T, D)``."""
        return (self.raw(z) - self.center) / self.scale

    def step_residual(self, z: np.ndarray, u: np.ndarray) -> float:
        """How far one step of the chart is from its action: the RMS of ``phi(z_{t+1}) - phi(z_t) - u_t``
        over the RMS of ``u_t`` (0: the premise holds exactly; about 1 or more: the actions do not add up
        in this latent, as for a force-driven robot), for frames ``z (T, D)`` and actions ``u (T - 1, du)``."""
        return self.pooled_step_residual([(z, u)])

    def pooled_step_residual(self, sequences: list[tuple[np.ndarray, np.ndarray]]) -> float | None:
        """:meth:`step_residual` over the steps of every ``(z, u)`` sequence together (``None`` if none has a step)."""
        parts = [(z, np.asarray(u, np.float64)) for z, u in sequences if len(u)]
        if not parts:
            return None
        error = np.concatenate([np.diff(self.raw(z), axis=0) - u for z, u in parts])
        actions = np.concatenate([u for _, u in parts])
        return float(np.sqrt(np.mean(error**2)) / max(np.sqrt(np.mean(actions**2)), 1e-12))


def fit_action_chart(
    sequences: list[tuple[np.ndarray, np.ndarray]],
    degree: int = DEGREE,
    horizon: int = HORIZON,
    ridge: float = RIDGE,
) -> ActionChart:
    """Fit the chart to ``sequences`` of ``(z (T, D) normalised latents, u (T - 1, du) actions)``,
    each in time order (differences never cross from one sequence to the next)."""
    if degree < 1 or horizon < 1 or ridge < 0:
        raise ValueError(f"degree and horizon must be >= 1 and ridge >= 0, got {degree}, {horizon}, {ridge}")
    d_f, d_u = [], []
    for z, u in sequences:
        if len(u) != len(z) - 1:
            raise ValueError(f"a sequence of {len(z)} frames needs {len(z) - 1} actions, got {len(u)}")
        f = monomials(np.asarray(z, np.float64), degree)
        s = np.concatenate([np.zeros((1, u.shape[1])), np.cumsum(np.asarray(u, np.float64), 0)])  # s[t] = sum_{<t} u
        for k in range(1, min(horizon, len(z) - 1) + 1):
            d_f.append(f[k:] - f[:-k])
            d_u.append(s[k:] - s[:-k])
    if not d_f:
        raise ValueError("the chart needs at least one sequence of two or more frames")
    df, du = np.concatenate(d_f), np.concatenate(d_u)
    if ridge > 0:
        weights = np.linalg.solve(df.T @ df + ridge * np.eye(df.shape[1]), df.T @ du)
    else:  # least squares; the constant monomial, whose differences vanish, gets weight 0
        weights = np.linalg.lstsq(df, du, rcond=None)[0]
    phi = np.concatenate([monomials(np.asarray(z, np.float64), degree) for z, _ in sequences]) @ weights
    return ActionChart(degree, weights, phi.mean(0), phi.std(0) + 1e-6)
