"""The LSTM baseline: it fits a demonstration's actions, and noise injection changes only what it is
asked to."""

import numpy as np
import pytest
import torch

from newtonian_vae.imitation.demos import LatentDemos
from newtonian_vae.imitation.lstm import LSTMConfig, fit_lstm


def _demos(n=2, t=30, seed=0) -> LatentDemos:
    """A P-controller's demonstrations in a 2-D latent: x moves toward 0 under u = -x."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, t + 1, 2))
    x[:, 0] = rng.uniform(-1, 1, (n, 2))
    u = np.zeros((n, t, 2))
    for k in range(t):
        u[:, k] = -x[:, k]
        x[:, k + 1] = x[:, k] + 0.1 * u[:, k]
    v = np.concatenate([np.zeros((n, 1, 2)), np.diff(x, axis=1) / 0.1], axis=1)
    return LatentDemos(x, u, v, x.copy(), 0.1, np.ones(2), np.zeros(2))


def _weights(net) -> list[torch.Tensor]:
    return [p.detach().clone() for p in net.parameters()]


def test_the_lstm_fits_the_demonstrated_actions():
    demos = _demos()
    _, mse = fit_lstm(demos, LSTMConfig(iterations=300, seed=1))
    assert mse < 0.02 * float(np.mean(demos.u**2))


def test_no_input_noise_is_the_plain_fit_and_noise_changes_it():
    demos = _demos()
    plain, _ = fit_lstm(demos, LSTMConfig(iterations=50, seed=1))
    zero, _ = fit_lstm(demos, LSTMConfig(iterations=50, seed=1, input_noise=0.0))
    noisy, mse = fit_lstm(demos, LSTMConfig(iterations=50, seed=1, input_noise=0.1))
    assert all(torch.equal(a, b) for a, b in zip(_weights(plain), _weights(zero), strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(_weights(plain), _weights(noisy), strict=True))
    assert np.isfinite(mse)
    with pytest.raises(ValueError, match="input noise"):
        LSTMConfig(input_noise=-0.1)
