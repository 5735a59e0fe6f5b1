"""Embed to Control (Watter et al., NeurIPS 2015), the paper's main baseline.

A latent ``z`` of ``latent_per_action`` coordinates per action dimension (4-D for the point
mass: position and velocity, paper section 4), a locally linear transition with full
matrices from a network ``h``

    z_{t+1} = A(z_t) z_t + B(z_t) u_t + c(z_t) + w,   w ~ N(0, sigma_w^2 I)

and the E2C objective (Watter et al., eq. 12): reconstruction of ``I_t`` from ``z_t ~ q`` and of
``I_{t+1}`` from the transition sample, ``KL(q(z_t | I_t) || N(0, I))``, and ``lambda`` times
``KL(Q^(z_{t+1} | mu_t, u_t) || q(z_{t+1} | I_{t+1}))`` where ``Q^`` is the Gaussian of the
transition applied to ``q(z_t)``: mean ``A mu_t + B u_t + c``, covariance ``A Sigma_t A^T +
sigma_w^2 I``.

Variant: ``A`` is a full matrix from ``h`` rather than the original
rank-one ``I + v r^T``; the full covariance of ``Q^`` is kept in the KL. Frames are encoded
one at a time (the original planar-system setting), so velocity is not observable from the
encoder: the velocity coordinates are carried by the transition, and the position
coordinates are chosen by their correlation with the true position (the paper's procedure).
"""

from __future__ import annotations

import torch
from torch import nn

from ..configs import E2CConfig
from .base import Batch
from .codec import PixelCodec, batch_health, gaussian_kl


class LocallyLinear(nn.Module):
    """``h(z) -> (A (N, D, D), B (N, D, du), c (N, D))``; ``A`` starts near the identity."""

    def __init__(self, dim: int, action_dim: int, hidden: int):
        super().__init__()
        self.dim, self.action_dim = dim, action_dim
        self.h = nn.Sequential(
            nn.Linear(dim, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, dim * dim + dim * action_dim + dim),
        )
        with torch.no_grad():
            self.h[-1].weight.mul_(0.1)
            self.h[-1].bias.zero_()

    def forward(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        d, du = self.dim, self.action_dim
        out = self.h(z)
        a = out[..., : d * d].unflatten(-1, (d, d)) + torch.eye(d, device=z.device)
        b = out[..., d * d : d * d + d * du].unflatten(-1, (d, du))
        return a, b, out[..., d * d + d * du :]


def _mv(m: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    return (m @ v.unsqueeze(-1)).squeeze(-1)


def kl_full_to_diag(m1, cov1, m2, s2) -> torch.Tensor:
    """``KL(N(m1, cov1) || N(m2, diag(s2^2)))`` for ``m (N, D)``, ``cov1 (N, D, D)``."""
    var2 = s2**2
    trace = (torch.diagonal(cov1, dim1=-2, dim2=-1) / var2).sum(-1)
    maha = ((m2 - m1) ** 2 / var2).sum(-1)
    logdet1 = torch.linalg.slogdet(cov1)[1]
    return 0.5 * (trace + maha - m1.shape[-1] + torch.log(var2).sum(-1) - logdet1)


class E2C(PixelCodec):
    designated_position = False

    def __init__(self, action_dim: int, config: E2CConfig | None = None, image_size: int = 64):
        self.config = config or E2CConfig()
        super().__init__(action_dim * self.config.latent_per_action, self.config, image_size)
        self.transition = LocallyLinear(self.latent_dim, action_dim, self.config.transition_hidden)

    def step(self, z: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Mean of ``z_{t+1}`` given ``z_t (N, D)`` and ``u_t (N, du)``."""
        a, b, c = self.transition(z)
        return _mv(a, z) + _mv(b, u) + c

    def imagine(self, x_prev: torch.Tensor, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        out, z = [], x
        for k in range(actions.shape[1]):
            z = self.step(z, actions[:, k])
            out.append(z)
        return torch.stack(out, 1)

    def loss(self, batch: Batch, kl_weight: float) -> tuple[torch.Tensor, dict[str, float]]:
        c = self.config
        mean, std, images = self.encode_windows(batch.frames)
        length, h = batch.frames.shape[1], c.horizon
        if length < 1 + h:
            raise ValueError(f"windows need at least {1 + h} frames, got {length}")
        z = mean + std * torch.randn_like(mean)
        recon_t = self.log_likelihood(z.flatten(0, 1), images.flatten(0, 1)).mean()
        kl_prior = gaussian_kl(mean, std, torch.zeros_like(mean), torch.ones_like(std)).mean()
        eye = torch.eye(self.latent_dim, device=z.device)
        n = length - h  # predictions start at t = 0 .. n - 1
        z_cur = z[:, :n].flatten(0, 1)
        # Q^: the transition applied to q(z_t) (A from the sample, as in Watter et al.).
        m_hat = mean[:, :n].flatten(0, 1)
        cov_hat = torch.diag_embed(std[:, :n].flatten(0, 1) ** 2)
        recon_next, kl_trans = [], []
        for k in range(h):
            target = slice(1 + k, n + 1 + k)  # frames t + 1 + k
            u_k = batch.actions[:, k : n + k].flatten(0, 1)
            a, b, cvec = self.transition(z_cur)
            z_cur = _mv(a, z_cur) + _mv(b, u_k) + cvec + c.transition_std * torch.randn_like(z_cur)
            m_hat = _mv(a, m_hat) + _mv(b, u_k) + cvec
            cov_hat = a @ cov_hat @ a.transpose(-1, -2) + c.transition_std**2 * eye
            recon_next.append(self.log_likelihood(z_cur, images[:, target].flatten(0, 1)).mean())
            kl_trans.append(
                kl_full_to_diag(m_hat, cov_hat, mean[:, target].flatten(0, 1), std[:, target].flatten(0, 1)).mean()
            )
        recon_next_t, kl_trans_t = torch.stack(recon_next).mean(), torch.stack(kl_trans).mean()
        loss = -(recon_t + recon_next_t) + kl_weight * (kl_prior + c.transition_kl * kl_trans_t)
        metrics = {
            "loss": loss.item(),
            "recon": (recon_t + recon_next_t).item() / 2,
            "kl": kl_trans_t.item(),
            "kl_weight": kl_weight,
            "prior_kl": kl_prior.item(),
            "posterior_std": std.mean().item(),
            **batch_health(mean),
        }
        return loss, metrics
