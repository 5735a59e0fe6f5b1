"""Fitting the mixture of P-controllers (:mod:`.mdn`) to latent demonstrations: starts from
k-means++ over the slowest frames or from segments cut in the demonstrations' time order, EM with
weighted least squares for the laws and L-BFGS for the gate, then joint maximum likelihood; the
number of components by held-out likelihood (BIC for one demonstration)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from .mdn import FittedMDN, MDNConfig, MixtureOfPControllers, as_tensor

#: EM iterations, and L-BFGS iterations of each gate fit in them, before the joint refinement.
EM_ITERATIONS = 15
GATE_ITERATIONS = 25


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
    min_gain: float | np.ndarray = 0.0,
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
    min_gain = np.broadcast_to(np.asarray(min_gain, np.float64), (d,))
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
                K[i, i] = max(-slope, min_gain[i], 1e-3)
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
        m.set_goal(as_tensor(goals))
        if m.gain_kind == "full":
            m.K.copy_(as_tensor(gains))
        else:
            m.log_k.copy_(as_tensor(np.log(np.maximum(np.diagonal(gains, axis1=1, axis2=2) - m.min_gain, 1e-4))))
        if m.gain_kind == "coupled":
            m.W.copy_(as_tensor(gains))
        m.log_sigma.copy_(as_tensor(np.log(np.maximum(sigma, 1e-6))))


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
    up, lo = m.censored_mask(as_tensor(u))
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
    zt = as_tensor(z)
    for _ in range(iterations):
        _set_laws(m, *_regressions(z, u, r, free, cfg.gain, m.min_gain, m.goal_bound))
        target = as_tensor(r)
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


def _floor_unit(u: np.ndarray, bounds: tuple | None, unit: str) -> np.ndarray | float:
    """The unit of ``MDNConfig.min_gain`` per action coordinate (see ``min_gain_unit``)."""
    if unit == "bound":
        return 1.0
    bound = max(abs(bounds[0]), abs(bounds[1])) if bounds is not None else 1.0
    return np.minimum(1.0, np.abs(u).max(0) / bound) if len(u) else 1.0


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
    zt, ut = as_tensor(z), as_tensor(u)
    best, best_obj, lls = None, np.inf, []
    starts: list[np.ndarray | None] = [None] * cfg.restarts
    if cfg.ordered_start and lengths is not None:
        starts.append(_ordered_assignment(z, u, lengths, cfg.components, bounds if cfg.censored else None))
    floor = 0.0 if cfg.gain == "full" else cfg.min_gain * _floor_unit(u, bounds, cfg.min_gain_unit)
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
            floor,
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
    """Fit to every step of every demonstration of a :class:`~.demos.LatentDemos`."""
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
                scores.append(float(fitted.model.log_likelihood(as_tensor(z), as_tensor(u)).mean().detach()))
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
    return replace(cfg, components=components)
