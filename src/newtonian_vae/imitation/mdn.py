"""A mixture of P-controllers fitted to latent demonstrations (paper, eq. mdn):

    P(u_t | x_t) = sum_n pi_n(x_t) N(u_t | K_n (x_n^goal - x_t), sigma_n^2)

``K_n``, ``x_n^goal`` and ``sigma_n`` are learnable per component, ``pi(x)`` is a linear
softmax (the paper's choice for the reacher) or an MLP. Fitted by maximum likelihood with
restarts; the batch-wise entropy term of Appendix B (PR2),

    L^ENT = -(1/J) sum_j log((1/T) sum_t pi_{j,t}),

is an option that pushes every component to be used. The model works in normalised latent
coordinates ``z = (x - center) / scale`` (see :class:`~newtonian_vae.imitation.demos.LatentDemos`);
:meth:`MixtureOfPControllers.goals_latent` gives the goals back in the latent's own units.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

#: Weight of the ridge on the off-diagonal gains of ``gain="coupled"``.
COUPLING_RIDGE = 1e-3
#: EM iterations, and L-BFGS iterations of each gate fit in them, before the joint refinement.
EM_ITERATIONS = 15
GATE_ITERATIONS = 25


@dataclass
class MDNConfig:
    """Settings of the mixture and its fit."""

    #: Number of mixture components ``N`` (``0``: choose automatically, see :func:`choose_components`).
    components: int = 3
    #: ``linear``: ``pi(x) = softmax(W x + b)`` (paper); ``mlp``: two hidden layers of ``hidden`` units.
    gate: str = "linear"
    hidden: int = 32
    #: ``coupled``: a diagonal of gains of at least ``min_gain`` plus off-diagonal couplings
    #: under a small ridge (needs ``du == D``); ``diagonal``: the diagonal alone, as the
    #: NewtonianVAE's diagonal ``C`` suggests; ``full``: an unconstrained ``du x D`` matrix.
    #: On single reacher demonstrations (docs/imitation.md) a full ``K_n`` was near-singular
    #: along directions the demonstration did not move in and put the first goal 21 cm off in
    #: 4 of 5 fits; the diagonal alone could not follow a latent axis that moves with the other
    #: joint (goals up to 14 cm off); coupled gains put all 18 goals of 6 fits within 1.2 cm.
    gain: str = "coupled"
    #: Actions on the bounds (the demonstrator's saturated torques) as censored observations
    #: (a departure: the paper's Gaussian gives a constant-action component an unbounded density
    #: on them); ``False``: the paper's plain Gaussian.
    censored: bool = True
    #: Floor on every ``sigma_n``.
    min_sigma: float = 0.01
    #: Floor on diagonal gains, in actions per normalised latent unit (1: a full action at an
    #: error of half the latent's training range). Without it, an axis that moves while its
    #: action stays small (the reacher's wrist axis while the shoulder turns) was fitted with a
    #: gain near 0 and a goal 89 half-ranges away, in 3 of 6 single-demonstration fits.
    min_gain: float = 1.0
    #: Goals stay within this many half-ranges of the latent's centre.
    goal_bound: float = 2.0
    #: Weight of ``L^ENT`` (Appendix B); ``0`` leaves it out.
    entropy_weight: float = 0.0
    #: Independent fits from different starts; the one with the best objective is kept.
    restarts: int = 8
    #: Add one start from the demonstrations' time order (:func:`ordered_segments`: each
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
        min_gain: float = 0.0,
        goal_bound: float = float("inf"),
    ):
        """``bounds``: the action bounds at which recorded actions were clipped; an action on a
        bound counts as censored (``P(K_n (g_n - z) + noise beyond the bound)``). ``None``: the
        paper's plain Gaussian for every action. ``min_gain`` floors diagonal gains;
        ``goal_bound`` keeps every goal coordinate in ``[-goal_bound, goal_bound]``."""
        super().__init__()
        self.censored = bounds is not None
        low, high = bounds if bounds is not None else (-np.inf, np.inf)
        self.register_buffer("low", torch.full((action_dim,), float(low)))
        self.register_buffer("high", torch.full((action_dim,), float(high)))
        self.log_min_sigma = math.log(min_sigma)
        self.min_gain, self.goal_bound = min_gain, goal_bound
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
        K = torch.diag_embed(self.min_gain + self.log_k.exp())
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
        lp = self.joint_log_prob(_t(z), _t(u))
        return torch.softmax(lp, -1).numpy()

    @torch.no_grad()
    def pi(self, z: np.ndarray) -> np.ndarray:
        return self.log_pi(_t(z)).exp().numpy()

    @torch.no_grad()
    def action(self, z: np.ndarray, n: int) -> np.ndarray:
        """The P-law of component ``n`` at ``z (D,)``: ``K_n (g_n - z)``."""
        return self.means(_t(z)[None])[0, n].numpy().astype(np.float64)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


def _t(a) -> torch.Tensor:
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


def _initial_goals(z: np.ndarray, speed: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeding over the slowest half of the frames: demonstrations dwell at their goals."""
    slow = z[speed <= np.median(speed)] if len(z) >= 2 * n else z
    goals = [slow[rng.integers(len(slow))]]
    for _ in range(1, n):
        d2 = np.min(((slow[:, None] - np.array(goals)[None]) ** 2).sum(-1), 1)
        p = d2 / d2.sum() if d2.sum() > 0 else None
        goals.append(slow[rng.choice(len(slow), p=p)])
    return np.array(goals)


def _regressions(
    z: np.ndarray,
    u: np.ndarray,
    r: np.ndarray,
    free: np.ndarray,
    gain: str,
    min_gain: float = 0.0,
    goal_bound: float = float("inf"),
):
    """M-step of a mixture of P-laws: per component, the weighted least-squares fit of
    ``u = K_n (g_n - z)`` (an affine map of ``z``) with weights ``r[:, n]`` over the steps whose
    actions are ``free (T, du)`` (not on a bound); returns goals ``(N, D)``, gains
    ``(N, du, D)`` and residual stds ``(N, du)``."""
    t, d = z.shape
    du, n = u.shape[1], r.shape[1]
    goals, gains, sigma = np.zeros((n, d)), np.zeros((n, du, d)), np.zeros((n, du))
    ridge = 1e-6 * np.eye(d + 1)
    for c in range(n):
        if gain in ("full", "coupled"):
            w = r[:, c] * free.all(1) + 1e-8
            X = np.concatenate([np.ones((t, 1)), z], 1)
            coef = np.linalg.solve(X.T @ (w[:, None] * X) + ridge, X.T @ (w[:, None] * u))  # (1 + D, du)
            a, K = coef[0], -coef[1:].T
            if gain == "coupled":  # floor the diagonal, then the goal that best fits with this K
                K[np.diag_indices(d)] = np.maximum(np.diag(K), min_gain + 1e-4)
                g = (w @ z) / w.sum() + np.linalg.lstsq(K, (w @ u) / w.sum(), rcond=None)[0]
            else:
                g = np.linalg.lstsq(K, a, rcond=None)[0]
        else:
            K, g = np.zeros((du, d)), np.zeros(d)
            for i in range(d):
                w = r[:, c] * free[:, i] + 1e-8
                X = np.stack([np.ones(t), z[:, i]], 1)
                a_i, slope = np.linalg.solve(X.T @ (w[:, None] * X) + ridge[:2, :2], X.T @ (w * u[:, i]))
                K[i, i] = max(-slope, min_gain, 1e-3)
                # the goal that best fits with that gain: u = k (g - z)  ->  g = mean_w(u / k + z)
                g[i] = np.sum(w * (u[:, i] / K[i, i] + z[:, i])) / w.sum()
        w = r[:, c : c + 1] * free + 1e-8
        g = np.clip(g, -goal_bound, goal_bound)
        pred = (K @ (g[None] - z).T).T
        sigma[c] = np.sqrt((w * (u - pred) ** 2).sum(0) / w.sum(0))
        goals[c], gains[c] = g, K
    return goals, gains, sigma


def _set_laws(m: MixtureOfPControllers, goals, gains, sigma) -> None:
    with torch.no_grad():
        m.set_goal(_t(goals))
        if m.gain_kind == "full":
            m.K.copy_(_t(gains))
        else:
            m.log_k.copy_(_t(np.log(np.maximum(np.diagonal(gains, axis1=1, axis2=2) - m.min_gain, 1e-4))))
        if m.gain_kind == "coupled":
            m.W.copy_(_t(gains))
        m.log_sigma.copy_(_t(np.log(np.maximum(sigma, 1e-6))))


def _ordered_cost(z: np.ndarray, u: np.ndarray, free: np.ndarray) -> np.ndarray:
    """``cost[a, b]``: residual sum of squares of one affine law ``u = c + W z`` fitted by
    least squares (ridge 1e-3) to the free steps of ``[a, b)``, for every ``0 <= a < b <= T``."""
    t, d = z.shape
    X = np.concatenate([np.ones((t, 1)), z], 1) * free.all(1, keepdims=True)
    U = u * free.all(1, keepdims=True)
    cxx = np.concatenate([np.zeros((1, d + 1, d + 1)), np.cumsum(X[:, :, None] * X[:, None], 0)])
    cxu = np.concatenate([np.zeros((1, d + 1, u.shape[1])), np.cumsum(X[:, :, None] * U[:, None], 0)])
    cuu = np.concatenate([[0.0], np.cumsum((U**2).sum(1))])
    cost = np.full((t + 1, t + 1), np.inf)
    ridge = 1e-3 * np.eye(d + 1)
    for a in range(t):
        sxx, sxu = cxx[a + 1 :] - cxx[a], cxu[a + 1 :] - cxu[a]
        coef = np.linalg.solve(sxx + ridge, sxu)
        cost[a, a + 1 :] = cuu[a + 1 :] - cuu[a] - np.einsum("bij,bij->b", coef, sxu)
    return cost


def ordered_segments(z: np.ndarray, u: np.ndarray, free: np.ndarray, n: int, min_length: int = 5) -> np.ndarray:
    """Labels ``(T,)`` cutting one demonstration into ``n`` contiguous runs of at least
    ``min_length`` steps, each explained by one affine law of the latent, with the least total
    residual (dynamic programming over the cut points; a change-point fit). Uses only the
    latent, the actions and their order."""
    t = len(z)
    if t < n * min_length:
        return np.minimum(np.arange(t) * n // max(t, 1), n - 1)
    cost = _ordered_cost(z, u, free)
    best = np.full((n + 1, t + 1), np.inf)
    back = np.zeros((n + 1, t + 1), int)
    best[0, 0] = 0.0
    for k in range(1, n + 1):
        for b in range(k * min_length, t - (n - k) * min_length + 1):
            a = np.arange((k - 1) * min_length, b - min_length + 1)
            c = best[k - 1, a] + cost[a, b]
            i = int(np.argmin(c))
            best[k, b], back[k, b] = c[i], a[i]
    labels, b = np.zeros(t, int), t
    for k in range(n, 0, -1):
        a = back[k, b]
        labels[a:b] = k - 1
        b = a
    return labels


def _em(
    m: MixtureOfPControllers, z, u, goals, cfg: MDNConfig, iterations: int, assignment: np.ndarray | None = None
) -> np.ndarray:
    """EM for the mixture of experts from first goals ``(N, D)`` (or from a first hard
    ``assignment (T,)`` of steps to components): closed-form P-laws per component (M-step),
    the gate fitted to the responsibilities by L-BFGS, responsibilities under the model
    (E-step). Leaves the result in ``m``; returns the last responsibilities."""
    n, du, d = m.components, u.shape[1], z.shape[1]
    up, lo = m.censored_mask(_t(u))
    free = ~(up | lo).numpy()
    if assignment is not None:
        return _em_steps(m, z, u, np.eye(n)[assignment], free, cfg, iterations)
    # A common starting gain: the global least-squares scale of u against (g_nearest - z).
    e = goals[np.linalg.norm(z[:, None] - goals[None], axis=-1).argmin(1)] - z
    k0 = max(float((e * u[:, :d]).sum() / max((e * e).sum(), 1e-8)), 0.1) if du == d else 1.0
    _set_laws(m, goals, np.repeat(k0 * np.eye(du, d)[None], n, 0), np.ones((n, du)))
    with torch.no_grad():
        for p in m.gate.parameters():
            p.zero_()
    # The first assignment is hard (each step to the law that predicts its action best): soft
    # responsibilities under a wide initial std would average every component into one fit.
    r = np.eye(n)[m.responsibilities(z, u).argmax(1)]
    return _em_steps(m, z, u, r, free, cfg, iterations)


def _em_steps(m: MixtureOfPControllers, z, u, r: np.ndarray, free: np.ndarray, cfg: MDNConfig, iterations: int):
    zt = _t(z)
    for _ in range(iterations):
        _set_laws(m, *_regressions(z, u, r, free, cfg.gain, m.min_gain, m.goal_bound))
        target = _t(r)
        _lbfgs(list(m.gate.parameters()), lambda: -(target * m.log_pi(zt)).sum(-1).mean(), GATE_ITERATIONS)  # noqa: B023
        r = m.responsibilities(z, u)
    return r


def _objective(m: MixtureOfPControllers, z: torch.Tensor, u: torch.Tensor, entropy_weight: float) -> torch.Tensor:
    """``-mean log P(u | z) + entropy_weight * L^ENT`` (plus the coupling ridge, if any)."""
    obj = -m.log_likelihood(z, u).mean() + m.penalty()
    return obj + entropy_weight * m.entropy_term(z) if entropy_weight > 0 else obj


def _lbfgs(params: list, objective, iterations: int) -> None:
    """Minimise ``objective()`` over ``params`` with full-batch L-BFGS (strong-Wolfe line search)."""
    opt = torch.optim.LBFGS(params, lr=1.0, max_iter=iterations, history_size=20, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        obj = objective()
        obj.backward()
        return obj

    opt.step(closure)


def fit_mdn(
    z: np.ndarray,
    u: np.ndarray,
    speed: np.ndarray,
    cfg: MDNConfig,
    center: np.ndarray,
    scale: np.ndarray,
    bounds: tuple = (-1.0, 1.0),
    lengths: list[int] | None = None,
) -> FittedMDN:
    """Fit eq. (mdn) to normalised latents ``z (T, D)`` and actions ``u (T, du)``.

    Each restart places its first goals by k-means++ over the slower half of the frames
    (``speed (T,)``: demonstrations dwell at their goals), runs EM for the mixture of experts
    (closed-form weighted least squares per P-law, the gate ``pi(z)`` fitted to the
    responsibilities), then refines every parameter jointly with up to ``cfg.iterations``
    full-batch L-BFGS iterations on ``-mean log P(u | z) + entropy_weight * L^ENT``. With
    ``cfg.ordered_start`` and ``lengths`` (the steps of each demonstration, in order, summing
    to ``T``) one more start begins from :func:`ordered_segments` of every demonstration. The
    start with the lowest objective is kept.
    """
    if cfg.components < 1:
        raise ValueError("fit_mdn needs a number of components; use choose_components for an automatic one")
    rng = np.random.default_rng(cfg.seed)
    zt, ut = _t(z), _t(u)
    best, best_obj, lls = None, np.inf, []
    starts: list[np.ndarray | None] = [None] * cfg.restarts
    if cfg.ordered_start and lengths is not None:
        starts.append(_ordered_assignment(z, u, lengths, cfg.components, bounds if cfg.censored else None))
    for r, assignment in enumerate(starts):
        torch.manual_seed(cfg.seed * 1000 + r)
        m = MixtureOfPControllers(
            z.shape[1],
            u.shape[1],
            cfg.components,
            cfg.gate,
            cfg.gain,
            cfg.hidden,
            bounds if cfg.censored else None,
            cfg.min_sigma,
            0.0 if cfg.gain == "full" else cfg.min_gain,
            cfg.goal_bound,
        )
        try:
            goals = _initial_goals(z, speed, cfg.components, rng) if assignment is None else None
            _em(m, z, u, goals, cfg, EM_ITERATIONS, assignment)
            _lbfgs(list(m.parameters()), lambda: _objective(m, zt, ut, cfg.entropy_weight), cfg.iterations)  # noqa: B023
        except (RuntimeError, np.linalg.LinAlgError):  # a diverged restart (overflow, singular fit)
            lls.append(float("nan"))
            continue
        with torch.no_grad():
            ll, obj = float(m.log_likelihood(zt, ut).mean()), float(_objective(m, zt, ut, cfg.entropy_weight))
        lls.append(ll)
        if np.isfinite(obj) and obj < best_obj:
            best, best_obj = m, obj
    if best is None:
        raise ValueError("every restart of the mixture fit diverged (non-finite likelihood)")
    best.eval()
    ll = float(best.log_likelihood(zt, ut).mean().detach())
    return FittedMDN(best, cfg, np.asarray(center, float), np.asarray(scale, float), ll, lls)


def _ordered_assignment(z, u, lengths, n: int, bounds) -> np.ndarray:
    if sum(lengths) != len(z):
        raise ValueError(f"lengths sum to {sum(lengths)}, but there are {len(z)} steps")
    low, high = bounds if bounds is not None else (-np.inf, np.inf)
    free = (u < high - 1e-4) & (u > low + 1e-4)
    cuts = np.cumsum([0, *lengths])
    runs = zip(cuts[:-1], cuts[1:], strict=True)
    return np.concatenate([ordered_segments(z[a:b], u[a:b], free[a:b], n) for a, b in runs])


def _demo_arrays(demos, index) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sub = demos.x[index][:, :-1]
    z = demos.normalise(sub).reshape(-1, sub.shape[-1])
    u = demos.u[index].reshape(-1, demos.u.shape[-1])
    speed = np.linalg.norm(demos.v[index][:, :-1] / demos.scale, axis=-1).reshape(-1)
    return z, u, speed


def _lengths(demos, index) -> list[int]:
    u = demos.u[index]
    return [u.shape[1]] * u.shape[0]


def fit_demos(demos, cfg: MDNConfig) -> FittedMDN:
    """Fit to every step of every demonstration of a :class:`LatentDemos`."""
    z, u, speed = _demo_arrays(demos, slice(None))
    return fit_mdn(z, u, speed, cfg, demos.center, demos.scale, lengths=_lengths(demos, slice(None)))


def choose_components(demos, cfg: MDNConfig, candidates=range(1, 7), folds: int = 5) -> tuple[int, list[dict]]:
    """Choose ``N`` without the true state.

    With two or more demonstrations: held-out log-likelihood, each fold fitted on the other
    demonstrations, and the smallest ``N`` within one standard error of the best mean (the
    one-standard-error rule: more components always fit a little better). With one
    demonstration: the Bayesian information criterion. Returns ``N`` and a row per candidate.
    """
    n = demos.num_demos
    rows = []
    if n >= 2:
        k = min(folds, n)
        split = np.array_split(np.arange(n), k)
        for c in candidates:
            scores = []
            for f in range(k):
                train = np.setdiff1d(np.arange(n), split[f])
                z, u, speed = _demo_arrays(demos, train)
                fitted = fit_mdn(z, u, speed, _with(cfg, c), demos.center, demos.scale, lengths=_lengths(demos, train))
                z, u, _ = _demo_arrays(demos, split[f])
                scores.append(float(fitted.model.log_likelihood(_t(z), _t(u)).mean().detach()))
            rows.append(
                {
                    "components": c,
                    "held_out_log_likelihood": float(np.mean(scores)),
                    "standard_error": float(np.std(scores) / np.sqrt(k)),
                }
            )
        best = max(rows, key=lambda r: r["held_out_log_likelihood"])
        bar = best["held_out_log_likelihood"] - best["standard_error"]
        chosen = min(r["components"] for r in rows if r["held_out_log_likelihood"] >= bar)
        return chosen, rows
    z, u, speed = _demo_arrays(demos, slice(None))
    for c in candidates:
        fitted = fit_mdn(z, u, speed, _with(cfg, c), demos.center, demos.scale, lengths=_lengths(demos, slice(None)))
        ll_total = fitted.log_likelihood * len(z)
        bic = -2 * ll_total + fitted.model.num_parameters() * np.log(len(z))
        rows.append({"components": c, "log_likelihood": fitted.log_likelihood, "bic": float(bic)})
    return min(rows, key=lambda r: r["bic"])["components"], rows


def _with(cfg: MDNConfig, components: int) -> MDNConfig:
    from dataclasses import replace

    return replace(cfg, components=components)
