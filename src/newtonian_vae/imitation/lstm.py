"""Behaviour cloning with an LSTM in the NewtonianVAE's latent space (the paper's baseline:
50 recurrent units). Input: the normalised latent of each frame; output: the action; loss: the
mean squared error over the demonstrations' steps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn


@dataclass
class LSTMConfig:
    hidden: int = 50
    #: Full-batch Adam steps over every demonstration, and their learning rate.
    iterations: int = 2000
    lr: float = 3e-3
    #: Std of Gaussian noise added to the normalised latent inputs at every training step (noise
    #: injection, so the policy sees states off the demonstrations' path); 0: none.
    input_noise: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if self.hidden < 1 or self.iterations < 1 or not self.lr > 0:
            raise ValueError("LSTM hidden, iterations and lr must be positive")
        if self.input_noise < 0:
            raise ValueError(f"LSTM input noise must not be negative, got {self.input_noise}")


class LSTMNet(nn.Module):
    def __init__(self, dim: int, action_dim: int, hidden: int):
        super().__init__()
        self.lstm = nn.LSTM(dim, hidden, batch_first=True)
        self.head = nn.Linear(hidden, action_dim)

    def forward(self, z: torch.Tensor, state=None):
        """``z (B, T, D)`` -> actions ``(B, T, du)`` and the recurrent state."""
        h, state = self.lstm(z, state)
        return self.head(h), state


def fit_lstm(demos, cfg: LSTMConfig) -> tuple[LSTMNet, float]:
    """Fit to :class:`~newtonian_vae.imitation.demos.LatentDemos`; returns the net and its final MSE."""
    torch.manual_seed(cfg.seed)
    z = torch.as_tensor(demos.normalise(demos.x[:, :-1]), dtype=torch.float32)
    u = torch.as_tensor(demos.u, dtype=torch.float32)
    net = LSTMNet(z.shape[-1], u.shape[-1], cfg.hidden)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    for _ in range(cfg.iterations):
        opt.zero_grad()
        z_in = z + cfg.input_noise * torch.randn_like(z) if cfg.input_noise > 0 else z
        loss = ((net(z_in)[0] - u) ** 2).mean()
        loss.backward()
        nn.utils.clip_grad_norm_(net.parameters(), 10.0)
        opt.step()
    net.eval()
    with torch.no_grad():
        mse = float(((net(z)[0] - u) ** 2).mean())
    return net, mse


class LSTMPolicy:
    """Steps the LSTM one frame at a time, carrying its recurrent state through the rollout."""

    observation = "latent"

    def __init__(self, net: LSTMNet, center: np.ndarray, scale: np.ndarray, low: np.ndarray, high: np.ndarray):
        self.net, self.center, self.scale = net, np.asarray(center, float), np.asarray(scale, float)
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)
        self.state = None

    def reset(self, x0) -> None:
        self.state = None

    @torch.no_grad()
    def __call__(self, x: np.ndarray) -> np.ndarray:
        z = torch.as_tensor((np.asarray(x) - self.center) / self.scale, dtype=torch.float32)[None, None]
        u, self.state = self.net(z, self.state)
        return np.clip(u[0, 0].numpy().astype(np.float64), self.low, self.high)
