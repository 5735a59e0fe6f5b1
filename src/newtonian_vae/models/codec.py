"""What every pixel model shares: encoder, decoder, input normalisation and the image likelihood."""

from __future__ import annotations

import math

import torch

from ..configs import CodecConfig
from .base import LatentModel, to_float_images
from .nets import ConvEncoder, DeconvDecoder, KeypointEncoder, SpatialBroadcastDecoder


class PixelCodec(LatentModel):
    """Gaussian ``q(z | I)`` and ``p(I | z)`` over a ``latent_dim`` latent."""

    def __init__(self, latent_dim: int, codec: CodecConfig, image_size: int = 64):
        super().__init__()
        self.latent_dim = latent_dim
        self.codec = codec
        if codec.encoder == "conv":
            self.encoder = ConvEncoder(latent_dim, codec.channels, image_size)
        else:
            self.encoder = KeypointEncoder(latent_dim, codec.channels, image_size)
        if codec.decoder == "broadcast":
            self.decoder = SpatialBroadcastDecoder(latent_dim, codec.channels, image_size, codec.broadcast_grid)
        else:
            self.decoder = DeconvDecoder(latent_dim, codec.channels, image_size)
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
        if self.codec.input_norm == "none":
            return
        idx = torch.linspace(0, len(frames) - 1, min(max_frames, len(frames))).long()
        images = to_float_images(frames[idx])
        self.mean_image.copy_(images.mean(0))
        self.input_scale.copy_((images - self.mean_image).std().clamp_min(1e-3))

    def latent_weights(self, axis: int) -> list[tuple[torch.nn.Parameter, tuple]]:
        """The parameter slices that carry latent axis ``axis`` in and out of the codec: the
        encoder's mean output (row and bias) and the decoder's input (column). Negating them all
        mirrors the axis (``x_i -> -x_i``) and leaves every reconstruction unchanged."""
        out, first = self.encoder.head[-1], self.decoder.input_layer  # head[-1] gives [mean, log std]
        return [(out.weight, (axis,)), (out.bias, (axis,)), (first.weight, (slice(None), axis))]

    def _posterior(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and std of ``q(z | I)`` for float images ``(N, 3, H, W)``."""
        mean, log_std = self.encoder((images - self.mean_image) / self.input_scale)
        return mean, log_std.clamp(-10.0, 5.0).exp()

    def encode(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self._posterior(to_float_images(frames))

    def decode(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(x) + self.mean_image

    def encode_windows(self, frames: torch.Tensor):
        """All ``B x L`` frames of a batch in one call: posterior ``(B, L, D)`` twice and float images."""
        bsz, length = frames.shape[:2]
        images = to_float_images(frames.flatten(0, 1))
        mean, std = self._posterior(images)
        return mean.view(bsz, length, -1), std.view(bsz, length, -1), images.view(bsz, length, *images.shape[1:])

    def log_likelihood(self, z: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """``log p(I | z)`` per frame for ``z (N, D)`` and float targets ``(N, 3, H, W)``."""
        s = self.codec.decoder_std
        err = ((self.decode(z) - target) / s) ** 2
        return -0.5 * err.flatten(1).sum(-1) - target[0].numel() * (math.log(s) + 0.5 * math.log(2 * math.pi))


def batch_health(mean: torch.Tensor) -> dict[str, float]:
    """Spread of the posterior means ``(..., D)`` per axis and the largest |corr| between axes."""
    flat = mean.detach().flatten(0, -2)
    spread = flat.std(0)
    d = flat.shape[1]
    corr = torch.corrcoef(flat.T) if d > 1 else torch.ones(1, 1)
    axis_corr = (corr - torch.eye(d, device=corr.device)).abs().nan_to_num(0.0).max()
    return {"axis_corr": axis_corr.item(), **{f"spread_{i}": s.item() for i, s in enumerate(spread)}}


def gaussian_kl(mq, sq, mp, sp) -> torch.Tensor:
    """``KL(N(mq, sq^2) || N(mp, sp^2))`` summed over the last axis."""
    return (torch.log(sp / sq) + (sq**2 + (mq - mp) ** 2) / (2 * sp**2) - 0.5).sum(-1)
