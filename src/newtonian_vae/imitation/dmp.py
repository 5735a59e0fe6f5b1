"""Dynamic movement primitives in the latent space (paper, section 5.2, eq. dmp).

A DMP is a PD law towards ``x_goal`` plus a learned forcing term ``f`` of a decaying phase
``z``; in ``movement_primitives``' form (which this module fits with):

    tau^2 x'' = alpha (beta (x_goal - x) - tau x') + f(z)

with ``tau`` the demonstration's duration. Fitted to a latent trajectory and run in closed
loop, the acceleration is evaluated each step at the *inferred* ``x_t`` and ``v_t`` (the
encoder's posterior mean and its finite difference, as in the model), so the PD part corrects
deviations and a new start is handled by the same law (the DMP's generalisation).

The acceleration becomes an action in one of two ways (``action``):

* ``raw``: fed as the action, clipped to the bounds (the paper: "we feed the acceleration
  output by the DMP as the action");
* ``model`` (default): the action whose one-step prediction by the run's learned transition
  (:meth:`LatentModel.imagine`) lands where the acceleration would take the latent,
  ``x_t + dt v_t + dt^2 a_t``; this puts the acceleration into the action's units, which
  the latent's arbitrary scale otherwise leaves unmatched (a departure, docs/dmp.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..models.base import LatentModel


@dataclass
class DMPConfig:
    #: Radial basis functions of the forcing term per latent coordinate.
    weights_per_dim: int = 50
    #: Stiffness of the PD part as its natural frequency times the control step, ``omega dt``,
    #: critically damped (``beta = alpha / 4``, so ``omega = alpha / (2 tau)``, ``alpha = 2 omega_dt T``
    #: for ``T`` steps). ``movement_primitives``' default ``alpha = 25`` is ``omega dt = 0.125`` on 100
    #: steps: too weak to correct the robot's lag (the point mass cut the G's corners), while a much
    #: stiffer one saturates the actions (measured: docs/dmp.md, "What was tried").
    omega_dt: float = 0.5
    #: Explicit gains of the PD part; ``None``: from ``omega_dt``.
    alpha: float | None = None
    beta: float | None = None
    #: Ridge coefficient of the forcing term's regression.
    regularization: float = 1e-6
    #: Latent coordinates the forcing term shapes (``None``: all); the others are held at their
    #: demonstrated start by the PD part alone.
    dims: tuple[int, ...] | None = None
    #: ``model`` or ``raw`` (see the module docstring).
    action: str = "model"

    def __post_init__(self):
        if self.weights_per_dim < 2:
            raise ValueError(f"weights_per_dim must be at least 2, got {self.weights_per_dim}")
        if not self.omega_dt > 0 or any(g is not None and not g > 0 for g in (self.alpha, self.beta)):
            raise ValueError("the DMP's gains (omega_dt, alpha, beta) must be positive")
        if self.action not in ("model", "raw"):
            raise ValueError(f"--action must be model or raw, got {self.action!r}")


class LatentDMP:
    """A DMP fitted to one latent trajectory ``x (T+1, D)`` sampled every ``dt`` seconds."""

    def __init__(self, x: np.ndarray, dt: float, cfg: DMPConfig | None = None):
        from movement_primitives.dmp import DMP

        self.cfg = cfg or DMPConfig()
        x = np.asarray(x, float)
        if x.ndim != 2 or len(x) < 3:
            raise ValueError(f"a DMP needs a trajectory of at least 3 frames, got shape {x.shape}")
        d = x.shape[1]
        dims = list(range(d)) if self.cfg.dims is None else list(self.cfg.dims)
        if not dims or min(dims) < 0 or max(dims) >= d:
            raise ValueError(f"--dims must name latent coordinates 0..{d - 1}, got {self.cfg.dims}")
        self.dt, self.duration = float(dt), dt * (len(x) - 1)
        self.demo = x
        c = self.cfg
        self.alpha = c.alpha if c.alpha is not None else 2 * c.omega_dt * (len(x) - 1)
        self.beta = c.beta if c.beta is not None else self.alpha / 4
        self._dmp = DMP(
            d,
            execution_time=self.duration,
            dt=dt,
            n_weights_per_dim=c.weights_per_dim,
            alpha_y=self.alpha,
            beta_y=self.beta,
        )
        self.goal = x[-1].copy()
        held = [i for i in range(d) if i not in dims]
        self.goal[held] = x[0, held]
        self._dmp.configure(start_y=x[0], goal_y=self.goal)
        self._dmp.forcing_term.weights_[:] = self._fit_forcing(x)
        self._dmp.forcing_term.weights_[held] = 0.0

    def _fit_forcing(self, x: np.ndarray) -> np.ndarray:
        """Weights ``(D, W)`` of the forcing term by ridge regression on the library's basis, with
        targets from the same discrete update the DMP runs with (``v_t = (x_t - x_{t-1}) / dt``,
        ``v_{t+1} = v_t + dt a_t``) rather than ``imitate``'s central differences: this halves the
        open-loop error (measured: docs/dmp.md, "Departures (each a switch)")."""
        tau, dt = self.duration, self.dt
        v = np.zeros_like(x)
        v[1:] = np.diff(x, axis=0) / dt
        a = np.zeros_like(x)
        a[:-1] = np.diff(v, axis=0) / dt
        target = tau**2 * a - self.alpha * (self.beta * (self.goal - x) - tau * v)
        basis = self._dmp.forcing_term.design_matrix(np.arange(len(x)) * dt)  # (W, T+1)
        gram = basis @ basis.T + self.cfg.regularization * np.eye(len(basis))
        return np.linalg.solve(gram, basis @ target).T

    def forcing(self, t: float) -> np.ndarray:
        """``f(z(t)) (D,)``; zero once the phase has decayed (``t`` well past the duration)."""
        return self._dmp.forcing_term(min(t, 3 * self.duration))[:, 0]

    def acceleration(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``x''`` of eq. (dmp) at time ``t`` for the inferred ``x`` and ``v``."""
        tau = self.duration
        return (self.alpha * (self.beta * (self.goal - x) - tau * v) + self.forcing(t)) / tau**2

    def open_loop(self, start: np.ndarray | None = None, steps: int | None = None) -> np.ndarray:
        """The DMP integrated on its own (no robot) from ``start`` at rest, ``(steps + 1, D)``,
        with the same per-step semi-implicit Euler update as the model's transition."""
        steps = len(self.demo) - 1 if steps is None else steps
        x = np.asarray(self.demo[0] if start is None else start, float).copy()
        v, out = np.zeros_like(x), [x.copy()]
        for k in range(steps):
            v = v + self.dt * self.acceleration(k * self.dt, x, v)
            x = x + self.dt * v
            out.append(x.copy())
        return np.asarray(out)


def action_for(
    model: LatentModel,
    x_prev: np.ndarray,
    x: np.ndarray,
    a: np.ndarray,
    dt: float,
    low: np.ndarray,
    high: np.ndarray,
    iterations: int = 5,
) -> np.ndarray:
    """The action in ``[low, high]`` whose predicted next latent is closest to ``x + dt v + dt^2 a``
    (``v = (x - x_prev) / dt``): projected Gauss-Newton steps on the model's own transition."""
    kw = {"dtype": torch.float32, "device": next(model.parameters()).device}
    target = torch.as_tensor(x + (x - x_prev) + dt**2 * np.asarray(a), **kw)
    xp, xc = torch.as_tensor(x_prev, **kw)[None], torch.as_tensor(x, **kw)[None]
    lo, hi = torch.as_tensor(low, **kw), torch.as_tensor(high, **kw)
    u = torch.zeros(len(low), **kw)

    def predict(u_):
        return model.imagine(xp, xc, u_[None, None])[0, 0]

    for _ in range(iterations):
        jac = torch.autograd.functional.jacobian(predict, u)  # (D, du)
        r = target - predict(u).detach()
        step = torch.linalg.lstsq(jac, r[:, None]).solution[:, 0]
        u = torch.clamp(u + step, lo, hi).detach()
    return u.cpu().numpy().astype(np.float64)


class DMPPolicy:
    """The closed-loop DMP from pixels: ``reset`` with the first inferred latent, then one action
    per inferred latent."""

    def __init__(self, dmp: LatentDMP, model: LatentModel, low: np.ndarray, high: np.ndarray):
        self.dmp, self.model = dmp, model
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)
        if dmp.cfg.action == "model":
            try:
                device = next(model.parameters()).device
                z = torch.zeros(1, model.latent_dim, device=device)
                model.imagine(z, z, torch.zeros(1, 1, len(self.low), device=device))
            except NotImplementedError:
                raise ValueError(
                    f"{type(model).__name__} has no latent dynamics to turn accelerations into actions; "
                    "use --action raw"
                ) from None
        elif model.latent_dim != len(self.low):
            raise ValueError(
                f"--action raw feeds the latent acceleration as the action: needs {len(self.low)} latent "
                f"coordinates, the model has {model.latent_dim}"
            )

    def reset(self, x0: np.ndarray) -> None:
        self.t, self.x_prev = 0, np.asarray(x0, float)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        dt = self.dmp.dt
        v = (x - self.x_prev) / dt
        a = self.dmp.acceleration(self.t * dt, x, v)
        if self.dmp.cfg.action == "raw":
            u = np.clip(a, self.low, self.high)
        else:
            u = action_for(self.model, self.x_prev, x, a, dt, self.low, self.high)
        self.t, self.x_prev = self.t + 1, np.asarray(x, float)
        return u
