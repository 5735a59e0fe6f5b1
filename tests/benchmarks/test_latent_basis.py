"""The reacher's diagnosis tool (benchmarks/latent_basis.py) on synthetic systems with known answers."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    "latent_basis", Path(__file__).parents[2] / "benchmarks" / "latent_basis.py"
)
lb = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lb)


def _second_order(d: np.ndarray, episodes=40, steps=50, seed=0):
    """Angles driven by ``theta_{t+1} = 2 theta_t - theta_{t-1} + D u_t`` (a damping-free arm)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, size=(episodes, steps - 1, d.shape[1]))
    theta = np.zeros((episodes, steps, d.shape[0]))
    theta[:, 1] = rng.normal(0, 0.01, size=(episodes, d.shape[0]))
    for t in range(1, steps - 1):
        theta[:, t + 1] = 2 * theta[:, t] - theta[:, t - 1] + u[:, t] @ d.T
    return theta, u


def test_the_response_matrix_of_a_second_order_system_is_recovered():
    d = np.array([[0.022, 0.003], [0.003, 0.033]])
    theta, u = _second_order(d)
    assert np.allclose(lb.response_matrix(theta, u), d, atol=1e-9)


def test_the_prior_pays_nothing_for_the_angles_and_one_over_sigma_squared_for_a_mixed_basis():
    d = np.diag([0.022, 0.033])
    u_var = np.array([1 / 3, 1 / 3])
    assert lb.mixing_cost(3.0 * d, u_var, 0.1) == 0.0  # any scale of the angles: no off-diagonal response
    mix = np.array([[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]])
    at_01, at_003 = lb.mixing_cost(mix @ d, u_var, 0.1), lb.mixing_cost(mix @ d, u_var, 0.03)
    expected = ((np.sin(0.5) * 0.033) ** 2 + (np.sin(0.5) * 0.022) ** 2) / 3 / (2 * 0.1**2)
    assert at_01 == pytest.approx(expected) and at_003 / at_01 == pytest.approx((0.1 / 0.03) ** 2)


def test_r2_tells_the_angles_from_the_fingertip():
    theta = np.random.default_rng(1).uniform(-np.pi, np.pi, size=(2000, 2))
    bases = lb.bases(theta)
    tip = bases["fingertip x, y"]
    assert np.allclose(lb.r2(bases["angles"], theta @ np.array([[2.0, 0.3], [-0.5, 1.0]])), 1.0)
    assert np.allclose(lb.r2(bases["fingertip x, y"], tip), 1.0)
    assert (lb.r2(bases["angles"], tip) < 0.5).all()  # over the full turn the fingertip is far from linear
