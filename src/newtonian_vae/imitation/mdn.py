"""A mixture of P-controllers fitted to latent demonstrations (paper, eq. mdn):

    P(u_t | x_t) = sum_n pi_n(x_t) N(u_t | K_n (x_n^goal - x_t), sigma_n^2)

``K_n``, ``x_n^goal`` and ``sigma_n`` are learnable per component, ``pi(x)`` is a linear
softmax (the paper's choice for the reacher) or an MLP. Fitted by maximum likelihood with
restarts; the batch-wise entropy term of Appendix B (PR2),

    L^ENT = -(1/J) sum_j log((1/T) sum_t pi_{j,t}),

is an option that pushes every component to be used. The model works in normalised latent
coordinates ``z = (x - center) / scale`` (see :class:`~newtonian_vae.imitation.demos.LatentDemos`);
:meth:`FittedMDN.goals_latent` gives the goals back in the latent's own units; the fit (EM from
k-means++ or time-ordered starts, then joint maximum likelihood) is :mod:`.mdn_fit`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

#: Weight of the ridge on the off-diagonal gains of ``gain="coupled"``.
COUPLING_RIDGE = 1e-3


@dataclass
class MDNConfig:
    """Settings of the mixture and its fit."""

    #: Number of mixture components ``N`` (``0``: choose automatically, see :func:`~.mdn_fit.choose_components`).
    components: int = 3
    #: ``linear``: ``pi(x) = softmax(W x + b)`` (paper); ``mlp``: two hidden layers of ``hidden`` units.
    gate: str = "linear"
    hidden: int = 32
    #: ``coupled``: a diagonal of gains of at least ``min_gain`` plus off-diagonal couplings
    #: under a small ridge (needs ``du == D``); ``diagonal``: the diagonal alone, as the
    #: NewtonianVAE's diagonal ``C`` suggests; ``full``: an unconstrained ``du x D`` matrix.
    #: On single reacher demonstrations a full ``K_n`` is near-singular along directions the
    #: demonstration did not move in and puts goals far off; the diagonal alone cannot follow a
    #: latent axis that moves with the other joint; coupled gains put every goal near its ball
    #: (measured: docs/imitation.md, "Departures from the paper, each one setting away").
    gain: str = "coupled"
    #: Actions on the bounds (the demonstrator's saturated torques) as censored observations
    #: (a departure: the paper's Gaussian gives a constant-action component an unbounded density
    #: on them); ``False``: the paper's plain Gaussian.
    censored: bool = True
    #: Floor on every ``sigma_n``.
    min_sigma: float = 0.01
    #: Floor on diagonal gains, in actions per normalised latent unit (1: a full action at an
    #: error of half the latent's training range). Without it, an axis that moves while its
    #: action stays small (the reacher's wrist axis while the shoulder turns) can be fitted with a
    #: gain near 0 and a goal far outside the latent (docs/imitation.md, "Departures from the
    #: paper, each one setting away" and "What was tried on the FSM").
    min_gain: float = 1.0
    #: Unit of ``min_gain`` per action coordinate: ``bound``, the action bound for every coordinate;
    #: ``recorded``, the largest recorded |action| of that coordinate (at most the bound), so a
    #: coordinate the demonstrations never move gets no floor. On the recorded stand-in
    #: (docs/recorded.md) the bound's floor makes every law predict a z action away from its goal
    #: while z never moves, even in the true positions; the stand-in fits with ``recorded``. The
    #: reacher's demonstrations reach the bounds, and there the two agree.
    min_gain_unit: str = "bound"
    #: Goals stay within this many half-ranges of the latent's centre.
    goal_bound: float = 2.0
    #: Weight of ``L^ENT`` (Appendix B); ``0`` leaves it out.
    entropy_weight: float = 0.0
    #: Independent fits from different starts; the one with the best objective is kept.
    restarts: int = 8
    #: Add one start from the demonstrations' time order (:func:`~.mdn_fit.ordered_segments`: each
    #: demonstration cut into ``components`` contiguous runs, one P-law each, the ``k``-th run of
    #: every demonstration to component ``k``). On single reacher demonstrations the k-means++
    #: starts alone often missed a goal's basin (docs/imitation.md, "One demonstration, many
    #: different ones"); ``False``: k-means++ starts only.
    ordered_start: bool = True
    #: L-BFGS iterations of the joint refinement per restart (full batch).
    iterations: int = 200
    seed: int = 0

    def __post_init__(self):
        if self.components < 0:
            raise ValueError(f"components must be >= 0 (0: automatic), got {self.components}")
        if self.gate not in ("linear", "mlp"):
            raise ValueError(f"gate must be linear or mlp, got {self.gate!r}")
        if self.min_gain_unit not in ("recorded", "bound"):
            raise ValueError(f"min_gain_unit must be recorded or bound, got {self.min_gain_unit!r}")
        if self.gain not in ("full", "diagonal", "coupled"):
            raise ValueError(f"gain must be diagonal, coupled or full, got {self.gain!r}")
        if self.restarts < 1 or self.iterations < 1:
            raise ValueError("restarts and iterations must be at least 1")
        if self.entropy_weight < 0:
            raise ValueError(f"entropy_weight must not be negative, got {self.entropy_weight}")


class MixtureOfPControllers(nn.Module):
    """``N`` P-controllers ``u = K_n (g_n - z)`` and a gate ``pi(z)`` over normalised latents ``z``."""

    def __init__(
        self,
        dim: int,
        action_dim: int,
        components: int,
        gate: str = "linear",
        gain: str = "full",
        hidden: int = 32,
        bounds: tuple | None = (-1.0, 1.0),
        min_sigma: float = 0.01,
        min_gain: float | np.ndarray = 0.0,
        goal_bound: float = float("inf"),
    ):
        """``bounds``: the action bounds at which recorded actions were clipped; an action on a
        bound counts as censored (``P(K_n (g_n - z) + noise beyond the bound)``). ``None``: the
        paper's plain Gaussian for every action. ``min_gain`` floors diagonal gains (one
        floor, or one per latent axis);
        ``goal_bound`` keeps every goal coordinate in ``[-goal_bound, goal_bound]``."""
        super().__init__()
        self.censored = bounds is not None
        low, high = bounds if bounds is not None else (-np.inf, np.inf)
        self.register_buffer("low", torch.full((action_dim,), float(low)))
        self.register_buffer("high", torch.full((action_dim,), float(high)))
        self.log_min_sigma = math.log(min_sigma)
        self.min_gain = np.broadcast_to(np.asarray(min_gain, np.float64), (dim,)).copy()
        self.register_buffer("gain_floor", torch.as_tensor(self.min_gain, dtype=torch.float32))
        self.goal_bound = goal_bound
        if gain in ("diagonal", "coupled") and dim != action_dim:
            raise ValueError(f"diagonal gains need one latent axis per action, got D={dim}, du={action_dim}")
        self.dim, self.action_dim, self.components, self.gain_kind = dim, action_dim, components, gain
        self.raw_goal = nn.Parameter(torch.zeros(components, dim))
        if gain == "full":
            self.K = nn.Parameter(torch.eye(action_dim, dim).repeat(components, 1, 1))
        else:
            self.log_k = nn.Parameter(torch.zeros(components, dim))
        if gain == "coupled":
            self.W = nn.Parameter(torch.zeros(components, dim, dim))
            self.register_buffer("off_diagonal", 1.0 - torch.eye(dim))
        self.log_sigma = nn.Parameter(torch.full((components, action_dim), math.log(0.5)))
        if gate == "linear":
            self.gate = nn.Linear(dim, components)
        else:
            self.gate = nn.Sequential(
                nn.Linear(dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, components)
            )

    def gains(self) -> torch.Tensor:
        """``K (N, du, D)``."""
        if self.gain_kind == "full":
            return self.K
        K = torch.diag_embed(self.gain_floor + self.log_k.exp())
        return K + self.W * self.off_diagonal if self.gain_kind == "coupled" else K

    def penalty(self) -> torch.Tensor:
        """Ridge on the off-diagonal gains of ``coupled`` (``COUPLING_RIDGE * mean W^2``), else 0."""
        if self.gain_kind != "coupled":
            return torch.zeros(())
        return COUPLING_RIDGE * ((self.W * self.off_diagonal) ** 2).mean()

    def goal(self) -> torch.Tensor:
        """``x_goal (N, D)``: ``goal_bound * tanh(raw / goal_bound)`` (the identity when unbounded)."""
        if math.isinf(self.goal_bound):
            return self.raw_goal
        return self.goal_bound * torch.tanh(self.raw_goal / self.goal_bound)

    def set_goal(self, goal: torch.Tensor) -> None:
        if math.isinf(self.goal_bound):
            self.raw_goal.copy_(goal)
        else:
            g = goal.clamp(-0.999 * self.goal_bound, 0.999 * self.goal_bound)
            self.raw_goal.copy_(self.goal_bound * torch.atanh(g / self.goal_bound))

    def means(self, z: torch.Tensor) -> torch.Tensor:
        """``K_n (g_n - z)`` for every component: ``(T, N, du)`` from ``z (T, D)``."""
        e = self.goal()[None] - z[:, None]  # (T, N, D)
        return torch.einsum("nad,tnd->tna", self.gains(), e)

    def log_pi(self, z: torch.Tensor) -> torch.Tensor:
        return torch.log_softmax(self.gate(z), -1)

    def sigma(self) -> torch.Tensor:
        """``sigma (N, du)``, floored at ``min_sigma``."""
        return self.log_sigma.clamp(min=self.log_min_sigma).exp()

    def censored_mask(self, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Actions ``(T, du)`` on the upper and on the lower bound."""
        return u >= self.high - 1e-4, u <= self.low + 1e-4

    def joint_log_prob(self, z: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``log pi_n(z_t) + log N(u_t | K_n (g_n - z_t), sigma_n^2)``, ``(T, N)``; a censored
        action dimension contributes ``log P(beyond its bound)`` instead of the density."""
        sigma = self.sigma()[None]
        mean = self.means(z)
        log_sigma = torch.log(sigma)
        log_p = -0.5 * ((u[:, None] - mean) / sigma) ** 2 - log_sigma - 0.5 * math.log(2 * math.pi)
        if self.censored:
            up, lo = (m[:, None] for m in self.censored_mask(u))
            log_up = torch.special.log_ndtr((mean - self.high) / sigma)
            log_lo = torch.special.log_ndtr((self.low - mean) / sigma)
            log_p = torch.where(up, log_up, torch.where(lo, log_lo, log_p))
        return self.log_pi(z) + log_p.sum(-1)

    def log_likelihood(self, z: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``log P(u_t | z_t)`` per step, ``(T,)``."""
        return torch.logsumexp(self.joint_log_prob(z, u), -1)

    def entropy_term(self, z: torch.Tensor) -> torch.Tensor:
        """``L^ENT`` of Appendix B over the batch ``z (T, D)``."""
        return -torch.log(self.log_pi(z).exp().mean(0) + 1e-12).mean()

    @torch.no_grad()
    def responsibilities(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Posterior of the active component given state and action, ``(T, N)``: the segmentation."""
        lp = self.joint_log_prob(as_tensor(z), as_tensor(u))
        return torch.softmax(lp, -1).numpy()

    @torch.no_grad()
    def pi(self, z: np.ndarray) -> np.ndarray:
        return self.log_pi(as_tensor(z)).exp().numpy()

    @torch.no_grad()
    def action(self, z: np.ndarray, n: int) -> np.ndarray:
        """The P-law of component ``n`` at ``z (D,)``: ``K_n (g_n - z)``."""
        return self.means(as_tensor(z)[None])[0, n].numpy().astype(np.float64)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


def as_tensor(a) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a), dtype=torch.float32)


@dataclass
class FittedMDN:
    """A fitted mixture with the normalisation of its latent and how the fit went."""

    model: MixtureOfPControllers
    config: MDNConfig
    center: np.ndarray
    scale: np.ndarray
    #: Mean log-likelihood per step on the fitted data, of the kept restart and of every restart.
    log_likelihood: float
    restart_log_likelihoods: list[float]

    def normalise(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) - self.center) / self.scale

    def goals_normalised(self) -> np.ndarray:
        return self.model.goal().detach().numpy().astype(np.float64)

    def goals_latent(self) -> np.ndarray:
        """``x_n^goal`` in the latent's own units, ``(N, D)``."""
        return self.center + self.scale * self.goals_normalised()

    def gains_latent(self) -> np.ndarray:
        """``K_n`` acting on the latent's own units, ``(N, du, D)``."""
        return self.model.gains().detach().numpy().astype(np.float64) / self.scale[None, None]

    def action(self, x: np.ndarray, n: int) -> np.ndarray:
        return self.model.action(self.normalise(x), n)

    def responsibilities(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.model.responsibilities(self.normalise(x), u)

    def pi(self, x: np.ndarray) -> np.ndarray:
        return self.model.pi(self.normalise(x))

    def summary(self) -> dict:
        return {
            "config": asdict(self.config),
            "components": self.model.components,
            "goals": self.goals_latent().tolist(),
            "gains": self.gains_latent().tolist(),
            "sigma": self.model.sigma().detach().numpy().tolist(),
            "log_likelihood": self.log_likelihood,
            "restart_log_likelihoods": self.restart_log_likelihoods,
        }
