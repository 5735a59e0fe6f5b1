"""MPC with cross-entropy-method planning in a learned latent space (as in PlaNet).

Every control step: sample ``population`` action sequences of ``horizon`` steps from a
diagonal Gaussian, roll each out with the model's latent dynamics
(:meth:`~newtonian_vae.models.base.LatentModel.imagine`), keep the ``elites`` with the lowest goal-distance cost, refit
the Gaussian to them, repeat ``iterations`` times, and apply the first action of the mean.
"""

from __future__ import annotations

import numpy as np
import torch

from ..configs import CEMConfig


def cem_plan(cost_fn, low: np.ndarray, high: np.ndarray, cfg: CEMConfig, generator: torch.Generator) -> np.ndarray:
    """Minimise ``cost_fn(actions (P, H, du)) -> (P,)`` over action sequences; return the plan ``(H, du)``."""
    low_t, high_t = torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)
    mean = ((low_t + high_t) / 2).expand(cfg.horizon, -1).clone()
    std = (cfg.init_std * (high_t - low_t) / 2).expand(cfg.horizon, -1).clone()
    for _ in range(cfg.iterations):
        noise = torch.randn(cfg.population, *mean.shape, generator=generator)
        actions = torch.maximum(torch.minimum(mean + std * noise, high_t), low_t)
        cost = cost_fn(actions)
        elite = actions[torch.topk(cost, cfg.elites, largest=False).indices]
        mean, std = elite.mean(0), elite.std(0) + 1e-4
    return mean.numpy()


class MPC:
    """Latent MPC: cost = sum over the horizon of the squared error to the goal in ``axes``,
    in units of ``scale`` (the same units as the PID controller)."""

    def __init__(self, model, low, high, cfg: CEMConfig, axes, scale, seed: int = 0):
        self.model, self.low, self.high, self.cfg = model, np.asarray(low), np.asarray(high), cfg
        self.axes = torch.as_tensor(axes)
        self.scale = torch.as_tensor(scale, dtype=torch.float32)
        self.generator = torch.Generator().manual_seed(seed)
        self.reset()

    def reset(self) -> None:
        self.x_prev = None

    @torch.no_grad()
    def __call__(self, x: np.ndarray, x_goal: np.ndarray) -> np.ndarray:
        xt = torch.as_tensor(x, dtype=torch.float32)[None]
        prev = xt if self.x_prev is None else self.x_prev
        goal = torch.as_tensor(x_goal, dtype=torch.float32)[self.axes]
        p = self.cfg.population

        def cost(actions: torch.Tensor) -> torch.Tensor:
            pred = self.model.imagine(prev.expand(p, -1), xt.expand(p, -1), actions)[..., self.axes]
            return (((pred - goal) / self.scale) ** 2).sum((-1, -2))

        plan = cem_plan(cost, self.low, self.high, self.cfg, self.generator)
        self.x_prev = xt
        return np.clip(plan[0], self.low, self.high)
