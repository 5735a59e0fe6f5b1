"""PID control in the latent space (paper, eq. 1).

    u_t = K_p e_t + K_i sum_{t' <= t} e_{t'} + K_d (e_t - e_{t-1}) / dt,   e = x_goal - x

The paper writes the D term as ``K_d (x_t - x_{t-1}) / dt``. For a fixed goal
``(e_t - e_{t-1}) / dt = -(x_t - x_{t-1}) / dt = -v_t``, so the damping form used here is
``-K_d v_t``: with the paper's literal sign a positive ``K_d`` pushes *with* the velocity
and undamps the system.

Units of ``x``. The ELBO fixes no scale for the latent: a run may end with ``x`` spanning
+-1 or +-10 for the same workspace, and the same ``K_p`` then acts ten times harder. By
default the error is expressed in units of the latent's own range, ``e = (x_goal - x) / h``
with ``h`` half the 1st-99th percentile range of the posterior means over the training
frames (recorded in the checkpoint; no ground truth is used). Like the actions, the latent
then spans about [-1, 1], and ``K_p = 8`` gives a full-scale action at an error of 1/8 of the
workspace half-width. This is a positive diagonal rescaling of the gains, so it does not
change what P-controllability means; ``scale=None`` uses the raw latent as the paper does.

Anti-windup (on by default): the integral is not accumulated on a step whose command is
saturated by the action bounds and whose error has the sign of the command (conditional
integration). ``anti_windup=False`` gives the paper's plain sum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PIDGains:
    """Gains; the defaults are the paper's (Fig. 4). ``K_i = K_d = 0`` is P-control."""

    K_p: float = 8.0
    K_i: float = 2.0
    K_d: float = 0.5

    @classmethod
    def parse(cls, text: str) -> PIDGains:
        """``"8,2,0.5"`` -> PID; ``"8"`` -> P-only."""
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            raise ValueError(f"--gains must be K_p[,K_i,K_d] numbers, got {text!r}") from None
        if not 1 <= len(values) <= 3 or not all(np.isfinite(values)):
            raise ValueError(f"--gains must be K_p[,K_i,K_d] numbers, got {text!r}")
        if min(values) < 0:  # a negative gain pushes away from the goal
            raise ValueError(f"--gains must be K_p[,K_i,K_d] numbers, each at least 0, got {text!r}")
        return cls(*(values + [0.0] * (3 - len(values))))

    def label(self) -> str:
        return "P" if self.K_i == 0 and self.K_d == 0 else "PID"


class PID:
    """A PID controller over ``D`` latent coordinates with actions clipped to ``[low, high]``."""

    def __init__(
        self,
        gains: PIDGains,
        dt: float,
        low: np.ndarray,
        high: np.ndarray,
        anti_windup: bool = True,
        scale: np.ndarray | None = None,
    ):
        self.gains, self.dt = gains, dt
        self.scale = None if scale is None else np.asarray(scale, float)
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)
        self.anti_windup = anti_windup
        self.reset()

    def reset(self) -> None:
        self.integral = None
        self.prev_error = None

    def __call__(self, x: np.ndarray, x_goal: np.ndarray) -> np.ndarray:
        """The action for latent ``x (D,)`` and goal ``x_goal (D,)``."""
        g = self.gains
        e = np.asarray(x_goal, float) - np.asarray(x, float)
        if self.scale is not None:
            e = e / self.scale
        if self.integral is None:
            self.integral, self.prev_error = np.zeros_like(e), e
        derivative = (e - self.prev_error) / self.dt
        integral = self.integral + e
        u = g.K_p * e + g.K_i * integral + g.K_d * derivative
        u_clipped = np.clip(u, self.low, self.high)
        if self.anti_windup:
            saturated = (u != u_clipped) & (np.sign(e) == np.sign(u))
            integral = np.where(saturated, self.integral, integral)
            u_clipped = np.clip(g.K_p * e + g.K_i * integral + g.K_d * derivative, self.low, self.high)
        self.integral, self.prev_error = integral, e
        return u_clipped
