import numpy as np
import pytest

from newtonian_vae.imitation.chart import fit_action_chart, monomials

GOALS = np.array([[-0.4, 0.3], [0.4, 0.35], [0.05, -0.4]])


def _warp(p: np.ndarray) -> np.ndarray:
    """A smooth, one-to-one, nonlinear image of the position (the small-data latent's kind)."""
    return np.stack([p[:, 0] + 0.6 * p[:, 1] ** 2, p[:, 1] + 0.6 * p[:, 0] ** 2], 1)


def _looped(seed: int = 0, rounds: int = 6, steps: int = 20, lag: float = 0.9, noise: float = 0.1):
    """A velocity-commanded point, ``m_{t+1} = m_t + 0.1 u_t`` with the position following the command
    ``m`` with a lag (``p_{t+1} = p_t + lag (m_{t+1} - p_t)``), driven by P-laws of the position,
    ``u = clip(2 (g_k - p) + noise, -1, 1)``, through three goals in turn: positions ``(T, 2)``,
    actions ``(T - 1, 2)``, labels ``(T - 1,)``."""
    rng = np.random.default_rng(seed)
    p = GOALS[-1].copy()
    m = p.copy()
    ps, us, labels = [p.copy()], [], []
    for k in range(rounds * len(GOALS)):
        for _ in range(steps):
            u = np.clip(2.0 * (GOALS[k % 3] - p) + noise * rng.normal(size=2), -1, 1)
            m = m + 0.1 * u
            p = p + lag * (m - p)
            ps.append(p.copy())
            us.append(u)
            labels.append(k % 3)
    return np.array(ps), np.array(us), np.array(labels)


def _affine_error(q: np.ndarray, p: np.ndarray) -> float:
    """RMS error of the best affine map from coordinates ``q`` to positions ``p``."""
    X = np.c_[q, np.ones(len(q))]
    coef = np.linalg.lstsq(X, p, rcond=None)[0]
    return float(np.sqrt(np.mean(np.sum((X @ coef - p) ** 2, 1))))


def test_monomials_of_degree_two_in_two_dimensions():
    f = monomials(np.array([[2.0, 3.0]]), 2)
    assert f.tolist() == [[1.0, 2.0, 3.0, 4.0, 6.0, 9.0]]


def test_the_chart_of_a_linear_latent_without_lag_is_the_position_up_to_an_affine_map():
    p, u, _ = _looped(lag=1.0)
    z = p @ np.array([[0.8, 0.3], [-0.2, 1.1]]) + 0.1
    chart = fit_action_chart([(z, u)], degree=1, ridge=0.0)
    assert _affine_error(chart(z), p) < 1e-9
    # one unit of the raw chart is one step of unit action: 0.1 in position
    assert np.allclose(np.diff(chart.raw(z), axis=0), u, atol=1e-8)


def test_the_chart_straightens_a_nonlinear_latent_where_the_latent_itself_does_not():
    p, u, _ = _looped()
    z = _warp(p)
    chart = fit_action_chart([(z, u)])
    assert _affine_error(z, p) > 0.03  # the warp is not affine
    assert _affine_error(chart(z), p) < 0.25 * _affine_error(z, p)
    assert _affine_error(fit_action_chart([(z, u)], degree=1)(z), p) > 0.03  # a linear chart cannot


def test_a_lag_of_the_position_behind_the_command_longer_than_a_step_defeats_the_chart():
    """The documented limit: with the position closing only half its gap to the command per step
    the chart is no straighter than the latent."""
    p, u, _ = _looped(lag=0.5)
    z = _warp(p)
    assert _affine_error(fit_action_chart([(z, u)])(z), p) > 0.8 * _affine_error(z, p)


def test_differences_never_cross_from_one_sequence_to_the_next():
    p, u, _ = _looped(lag=1.0)
    z = p.copy()
    half = len(u) // 2
    # the second sequence moved far away: a difference across the junction would not be its action
    seqs = [(z[: half + 1], u[:half]), (z[half + 1 :] + 5.0, u[half + 1 :])]
    chart = fit_action_chart(seqs, degree=1, ridge=0.0)
    for zs, us in seqs:
        assert np.allclose(np.diff(chart.raw(zs), axis=0), us, atol=1e-8)


def test_bad_sequences_are_refused():
    with pytest.raises(ValueError, match="needs 9 actions"):
        fit_action_chart([(np.zeros((10, 2)), np.zeros((10, 2)))])
    with pytest.raises(ValueError, match="degree and horizon"):
        fit_action_chart([(np.zeros((10, 2)), np.zeros((9, 2)))], degree=0)


def test_the_step_residual_tells_velocity_like_actions_from_forces():
    p, u, _ = _looped(lag=1.0)
    assert fit_action_chart([(p, u)]).step_residual(p, u) < 1e-3  # the ridge alone
    rng = np.random.default_rng(0)  # a force-driven point: the actions add up to its velocity, not its position
    f = rng.uniform(-1, 1, (300, 2))
    v = np.cumsum(0.05 * f, 0)
    q = np.concatenate([np.zeros((1, 2)), np.cumsum(v, 0)])
    q = (q - q.mean(0)) / q.std(0)
    assert fit_action_chart([(q, f)]).step_residual(q, f) > 0.8
