"""The NewtonianVAE's transition prior ``f`` (eq. nvae_trans): the diagonal ``[A, log(-B), log C] =
diag(f(x_t, v_t, u_t))`` of the paper, the full-matrix ablation (Full-NewtonianVAE) and the fixed
``A = 0, B = 0``, constant ``C`` of the small-data variant (Appendix B)."""

from __future__ import annotations

import math

import torch
from torch import nn


class Transition(nn.Module):
    """``f(x, v, u) -> (A, B, C)``, each ``(N, D)`` (the diagonals), with B < 0 < C.

    ``f`` gives ``[A, log(-B), log(C - c_min)]``.
    """

    def __init__(
        self,
        dim: int,
        hidden: int = 16,
        c_init: float = 0.0,
        c_min: float = 0.0,
        constant_start: bool = False,
    ):
        super().__init__()
        self.c_min = c_min
        self.f = nn.Sequential(
            nn.Linear(3 * dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 3 * dim)
        )
        with torch.no_grad():
            if constant_start:  # f's output starts constant: A = 0, log(-B) = 0, log C from its bias
                self.f[-1].weight.zero_()
                self.f[-1].bias[: 2 * dim] = 0.0
            if c_init > 0:  # start with C close to c_init on every axis
                self.f[-1].bias[2 * dim :] = math.log(max(c_init - c_min, 1e-3 * c_init))

    #: Bound on log(-B) and log(C), so the signs stay strict in floating point.
    LOG_LIMIT = 8.0

    def matrices(self, x, v, u) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        a, log_neg_b, log_c = self.f(torch.cat([x, v, u], -1)).chunk(3, dim=-1)
        lim = self.LOG_LIMIT
        c = self.c_min + log_c.clamp(-lim, lim).exp()
        return a, -log_neg_b.clamp(-lim, lim).exp(), c

    def forward(self, x, v, u, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
        """One step of eq. (nvae_trans): returns the prior mean of ``x_{t+1}`` and ``v_{t+1}``."""
        a, b, c = self.matrices(x, v, u)
        v_next = v + dt * (a * x + b * v + c * u)
        return x + dt * v_next, v_next


class FullTransition(nn.Module):
    """Full-NewtonianVAE: ``f(x, v, u) -> (A, B, C)``, each ``(N, D, D)``, unconstrained."""

    def __init__(self, dim: int, hidden: int = 16, c_init: float = 1.0, constant_start: bool = False):
        super().__init__()
        self.dim = dim
        out = 3 * dim * dim
        self.f = nn.Sequential(
            nn.Linear(3 * dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, out)
        )
        with torch.no_grad():  # start where the diagonal model starts: C = c_init I, B = -I
            eye = torch.eye(dim).flatten()
            self.f[-1].bias.copy_(torch.cat([torch.zeros(dim * dim), -eye, c_init * eye]))
            if constant_start:  # exactly that start, whatever the input (``transition_warmup``)
                self.f[-1].weight.zero_()

    def matrices(self, x, v, u) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        d = self.dim
        a, b, c = self.f(torch.cat([x, v, u], -1)).view(*x.shape[:-1], 3, d, d).unbind(-3)
        return a, b, c

    def forward(self, x, v, u, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
        a, b, c = self.matrices(x, v, u)
        mv = lambda m, y: (m @ y.unsqueeze(-1)).squeeze(-1)  # noqa: E731
        v_next = v + dt * (mv(a, x) + mv(b, v) + mv(c, u))
        return x + dt * v_next, v_next


class FixedTransition(nn.Module):
    """``A = 0, B = 0, C = c``: every latent axis a double integrator of its own action."""

    def __init__(self, dim: int, c: float):
        super().__init__()
        self.register_buffer("c", torch.full((dim,), float(c)))

    def matrices(self, x, v, u) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        zero = torch.zeros_like(x)
        return zero, zero, self.c.expand_as(x)

    def forward(self, x, v, u, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
        v_next = v + dt * self.c * u  # eq. (nvae_trans) with A = B = 0
        return x + dt * v_next, v_next


def diagonal(m: torch.Tensor) -> torch.Tensor:
    """The diagonal ``(..., D)`` of full matrices ``(..., D, D)``; diagonals pass through."""
    return torch.diagonal(m, dim1=-2, dim2=-1) if m.dim() >= 3 else m
