"""The NewtonianVAE (paper, section 4).

Position ``x_t ~ q(x_t | I_t)`` is inferred by the encoder, velocity is a finite difference
``v_t = (x_t - x_{t-1}) / dt``, and the transition prior is

    p(x_{t+1} | x_t, u_t; v_t) = N(x_t + dt * v_{t+1}, sigma^2)
    v_{t+1} = v_t + dt * (A x_t + B v_t + C u_t)                           (eq. nvae_trans)

with ``[A, log(-B), log C] = diag(f(x_t, v_t, u_t))``, ``f`` an MLP with two hidden layers
of 16 ReLU units. The ELBO (eq. nvae_elbo) reconstructs the *next* frame from a sample of
the transition prior and adds ``KL(q(x_{t+1} | I_{t+1}) || p(x_{t+1} | x_t, u_t; v_t))``;
as in Appendix B it is extended to 2-step-ahead prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from .base import Batch, LatentModel, to_float_images
from .nets import ConvEncoder, DeconvDecoder, SpatialBroadcastDecoder


@dataclass
class NewtonianConfig:
    """Architecture and ELBO settings of the NewtonianVAE."""

    #: Encoder/decoder width (channels of the first convolution).
    channels: int = 32
    #: ``broadcast`` (spatial broadcast, as the paper for the point mass) or ``deconv``.
    decoder: str = "broadcast"
    #: Side of the spatial-broadcast grid before upsampling (64 = full-resolution original).
    broadcast_grid: int = 8
    #: Fixed standard deviation of the Gaussian decoder ``p(I | x)`` (pixels in [0, 1]).
    decoder_std: float = 0.1
    #: Standard deviation ``sigma`` of the transition prior.
    transition_std: float = 0.1
    #: Steps of prediction in the ELBO: 1 is eq. (nvae_elbo), 2 is Appendix B.
    horizon: int = 2
    #: ``mean``: encoder input is ``(I - mean image) / scale`` of the training frames and the
    #: decoder draws ``mean + decoder(x)``; ``none``: pixels in [0, 1] minus 0.5 (the paper).
    input_norm: str = "mean"
    #: Weight of ``KL(q(x | I) || N(0, 1))``; 0 in the paper's simulated experiments.
    standard_normal_kl: float = 0.0
    #: Hidden units of the MLP ``f`` giving A, B, C.
    transition_hidden: int = 16
    #: Known time step ``dt`` (set from the data, not by the user).
    dt: float = 0.5

    def __post_init__(self):
        if self.decoder not in ("broadcast", "deconv"):
            raise ValueError(f"model.decoder must be 'broadcast' or 'deconv', got {self.decoder!r}")
        if self.input_norm not in ("mean", "none"):
            raise ValueError(f"model.input_norm must be 'mean' or 'none', got {self.input_norm!r}")
        if self.horizon not in (1, 2):
            raise ValueError(f"model.horizon must be 1 or 2, got {self.horizon}")
        for name in ("decoder_std", "transition_std", "dt"):
            if not getattr(self, name) > 0:
                raise ValueError(f"model.{name} must be positive, got {getattr(self, name)}")
        if self.broadcast_grid not in (4, 8, 16, 32, 64):
            raise ValueError(f"model.broadcast_grid must be a power of 2 in [4, 64], got {self.broadcast_grid}")


class Transition(nn.Module):
    """``f(x, v, u) -> (A, B, C)``, each ``(N, D)`` (the diagonals), with B < 0 < C."""

    def __init__(self, dim: int, hidden: int = 16):
        super().__init__()
        self.f = nn.Sequential(
            nn.Linear(3 * dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 3 * dim)
        )  # fmt: skip

    #: Bound on log(-B) and log(C), so the signs stay strict in floating point.
    LOG_LIMIT = 8.0

    def matrices(self, x, v, u) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        a, log_neg_b, log_c = self.f(torch.cat([x, v, u], -1)).chunk(3, dim=-1)
        lim = self.LOG_LIMIT
        return a, -log_neg_b.clamp(-lim, lim).exp(), log_c.clamp(-lim, lim).exp()

    def forward(self, x, v, u, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
        """One step of eq. (nvae_trans): returns the prior mean of ``x_{t+1}`` and ``v_{t+1}``."""
        a, b, c = self.matrices(x, v, u)
        v_next = v + dt * (a * x + b * v + c * u)
        return x + dt * v_next, v_next


def gaussian_kl(mq, sq, mp, sp) -> torch.Tensor:
    """``KL(N(mq, sq^2) || N(mp, sp^2))`` summed over the last axis."""
    return (torch.log(sp / sq) + (sq**2 + (mq - mp) ** 2) / (2 * sp**2) - 0.5).sum(-1)


class NewtonianVAE(LatentModel):
    def __init__(self, action_dim: int, config: NewtonianConfig | None = None, image_size: int = 64):
        super().__init__()
        self.config = config or NewtonianConfig()
        self.latent_dim = action_dim
        c = self.config
        self.encoder = ConvEncoder(action_dim, c.channels, image_size)
        if c.decoder == "broadcast":
            self.decoder = SpatialBroadcastDecoder(action_dim, c.channels, image_size, c.broadcast_grid)
        else:
            self.decoder = DeconvDecoder(action_dim, c.channels, image_size)
        self.transition = Transition(action_dim, c.transition_hidden)
        # Input normalisation from the training data (see :meth:`prepare`).
        self.register_buffer("mean_image", torch.full((3, image_size, image_size), 0.5))
        self.register_buffer("input_scale", torch.ones(()))

    @torch.no_grad()
    def prepare(self, frames: torch.Tensor, max_frames: int = 4096) -> None:
        """Set the mean image and input scale from uint8 training frames ``(N, H, W, 3)``.

        The encoder sees ``(I - mean) / scale``: the static background cancels and what moves
        (a few pixels for the point mass) becomes the input's signal; the decoder draws
        ``mean + decoder(x)``, so it starts at the mean image and learns what moves.
        With ``input_norm="none"`` the input is left as pixels in [0, 1] minus 0.5.
        """
        if self.config.input_norm == "none":
            return
        idx = torch.linspace(0, len(frames) - 1, min(max_frames, len(frames))).long()
        images = to_float_images(frames[idx])
        self.mean_image.copy_(images.mean(0))
        self.input_scale.copy_((images - self.mean_image).std().clamp_min(1e-3))

    def _normalise(self, images: torch.Tensor) -> torch.Tensor:
        return (images - self.mean_image) / self.input_scale

    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.encoder(self._normalise(to_float_images(frames)))
        return mean, log_std.clamp(-10.0, 5.0).exp()

    def decode(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(x) + self.mean_image

    def predict(self, x_prev: torch.Tensor, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Prior mean of ``x_{t+1}`` from ``x_{t-1}, x_t, u_t`` (``v_t`` by finite difference)."""
        dt = self.config.dt
        return self.transition(x, (x - x_prev) / dt, u, dt)[0]

    def _log_likelihood(self, x: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """``log p(I | x)`` per frame for ``x (N, D)`` and float targets ``(N, 3, H, W)``."""
        s = self.config.decoder_std
        err = ((self.decode(x) - target) / s) ** 2
        return -0.5 * err.flatten(1).sum(-1) - target[0].numel() * (math.log(s) + 0.5 * math.log(2 * math.pi))

    def loss(self, batch: Batch, kl_weight: float) -> tuple[torch.Tensor, dict[str, float]]:
        """Negative 2-step ELBO per predicted frame, for windows ``(B, L)`` with ``L >= 3 + horizon - 1``.

        For each ``t >= 1`` the prior predicts ``x_{t+1}`` from ``(x_{t-1}, x_t, u_t)``; with
        horizon 2 it predicts ``x_{t+2}`` from ``(x_t, x^_{t+1}, u_{t+1})`` where ``x^_{t+1}``
        is the sample of the first prediction.
        """
        c = self.config
        frames, u = batch.frames, batch.actions
        bsz, length = frames.shape[:2]
        if length < 2 + c.horizon:
            raise ValueError(f"windows need at least {2 + c.horizon} frames, got {length}")
        images = to_float_images(frames.flatten(0, 1))
        mean, log_std = self.encoder(self._normalise(images))  # all B*L frames in one call
        std = log_std.clamp(-10.0, 5.0).exp()
        mean, std = mean.view(bsz, length, -1), std.view(bsz, length, -1)
        x = mean + std * torch.randn_like(mean)
        images = images.view(bsz, length, *images.shape[1:])
        sp = torch.full_like(mean[:, 0], c.transition_std)

        recon, kl = [], []
        x_prev, x_cur = x[:, : -2 - (c.horizon - 1)], x[:, 1 : length - 1 - (c.horizon - 1)]
        for k in range(c.horizon):
            t_next = slice(2 + k, length - (c.horizon - 1) + k)  # indices of x_{t+1+k}
            mp, _ = self.transition(x_cur, (x_cur - x_prev) / c.dt, u[:, 1 + k : length - c.horizon + k], c.dt)
            x_hat = mp + c.transition_std * torch.randn_like(mp)
            recon.append(self._log_likelihood(x_hat.flatten(0, 1), images[:, t_next].flatten(0, 1)))
            kl.append(gaussian_kl(mean[:, t_next], std[:, t_next], mp, sp[:, None]).flatten())
            x_prev, x_cur = x_cur, x_hat

        recon_t, kl_t = torch.stack(recon).mean(), torch.stack(kl).mean()
        loss = -recon_t + kl_weight * kl_t
        prior_kl = gaussian_kl(mean, std, torch.zeros_like(mean), torch.ones_like(std)).mean()
        if c.standard_normal_kl > 0:
            loss = loss + c.standard_normal_kl * prior_kl
        with torch.no_grad():
            a, b, cc = self.transition.matrices(x_cur[:, 0], ((x_cur - x_prev) / c.dt)[:, 0], u[:, 1])
            flat = mean.flatten(0, 1)
            spread = flat.std(0)
            corr = torch.corrcoef(flat.T) if self.latent_dim > 1 else torch.ones(1, 1)
            axis_corr = (corr - torch.eye(self.latent_dim, device=corr.device)).abs().nan_to_num(0.0).max()
        metrics = {
            "loss": loss.item(),
            "recon": recon_t.item(),
            "kl": kl_t.item(),
            "kl_weight": kl_weight,
            "prior_kl": prior_kl.item(),
            "posterior_std": std.mean().item(),
            "axis_corr": axis_corr.item(),
            **{f"spread_{i}": s.item() for i, s in enumerate(spread)},
            **{f"A_{i}": v.item() for i, v in enumerate(a.mean(0))},
            **{f"B_{i}": v.item() for i, v in enumerate(b.mean(0))},
            **{f"C_{i}": v.item() for i, v in enumerate(cc.mean(0))},
        }
        return loss, metrics
