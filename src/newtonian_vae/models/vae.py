"""Static VAE baseline: every frame encoded alone, no dynamics in training (paper, section 6)."""

from __future__ import annotations

import torch

from ..configs import VAEConfig
from .base import Batch
from .codec import PixelCodec, batch_health, gaussian_kl


class VAE(PixelCodec):
    """``-ELBO = -E_q log p(I | z) + beta KL(q(z | I) || N(0, I))`` per frame."""

    #: Its coordinates are not designated positions: controllers pick them (see ``control``).
    designated_position = False

    def __init__(self, action_dim: int, config: VAEConfig | None = None, image_size: int = 64):
        self.config = config or VAEConfig()
        super().__init__(action_dim * self.config.latent_per_action, self.config, image_size)

    def loss(self, batch: Batch, kl_weight: float) -> tuple[torch.Tensor, dict[str, float]]:
        mean, std, images = self.encode_windows(batch.frames)
        z = mean + std * torch.randn_like(mean)
        recon = self.log_likelihood(z.flatten(0, 1), images.flatten(0, 1)).mean()
        kl = gaussian_kl(mean, std, torch.zeros_like(mean), torch.ones_like(std)).mean()
        loss = -recon + kl_weight * kl
        metrics = {
            "loss": loss.item(),
            "recon": recon.item(),
            "kl": kl.item(),
            "kl_weight": kl_weight,
            "posterior_std": std.mean().item(),
            **batch_health(mean),
        }
        return loss, metrics
