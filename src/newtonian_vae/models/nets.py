"""Encoder and decoder networks for 64x64 RGB frames, sized for CPU training.

Shapes: images ``(N, 3, 64, 64)`` float in [0, 1]; latents ``(N, D)``.
"""

from __future__ import annotations

import torch
from torch import nn

from ..configs import grid_error


def _coords(h: int, w: int, device=None) -> torch.Tensor:
    """``(2, h, w)`` grid of pixel coordinates in [-1, 1] (columns, then rows)."""
    ys = torch.linspace(-1.0, 1.0, h, device=device)
    xs = torch.linspace(-1.0, 1.0, w, device=device)
    gy, gx = torch.meshgrid(ys, xs, indexing="ij")
    return torch.stack([gx, gy])


class ConvEncoder(nn.Module):
    """Four stride-2 convolutions (CoordConv input) and a linear head giving ``q(x | I)``.

    Returns the mean and the log standard deviation of a diagonal Gaussian, each ``(N, D)``.
    """

    def __init__(self, latent_dim: int, channels: int = 32, image_size: int = 64):
        super().__init__()
        c = channels
        self.register_buffer("coords", _coords(image_size, image_size), persistent=False)
        self.conv = nn.Sequential(
            nn.Conv2d(5, c, 4, 2, 1),
            nn.ReLU(),
            nn.Conv2d(c, c, 4, 2, 1),
            nn.ReLU(),
            nn.Conv2d(c, 2 * c, 4, 2, 1),
            nn.ReLU(),
            nn.Conv2d(2 * c, 2 * c, 4, 2, 1),
            nn.ReLU(),
        )
        feat = 2 * c * (image_size // 16) ** 2
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(feat, 128), nn.ReLU(), nn.Linear(128, 2 * latent_dim))

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        coords = self.coords.expand(images.shape[0], -1, -1, -1)
        mean, log_std = self.head(self.conv(torch.cat([images, coords], 1))).chunk(2, dim=-1)
        return mean, log_std


class KeypointEncoder(nn.Module):
    """Feature points (spatial soft-argmax, Finn et al. 2016) and an MLP head giving ``q(x | I)``.

    Two stride-2 and two stride-1 convolutions (CoordConv input) give ``keypoints`` maps at a
    quarter of the image size; each map's softmax-weighted mean pixel coordinate is a feature
    point, a smooth function of where a part of the robot is in the frame. The head maps the
    ``2 * keypoints`` coordinates to the mean and log standard deviation of ``q(x | I)``.
    """

    def __init__(self, latent_dim: int, channels: int = 32, image_size: int = 64, keypoints: int = 16):
        super().__init__()
        c = channels
        self.register_buffer("coords", _coords(image_size, image_size), persistent=False)
        self.register_buffer("grid", _coords(image_size // 4, image_size // 4).flatten(1), persistent=False)
        self.conv = nn.Sequential(
            nn.Conv2d(5, c, 4, 2, 1),
            nn.ReLU(),
            nn.Conv2d(c, c, 4, 2, 1),
            nn.ReLU(),
            nn.Conv2d(c, c, 3, 1, 1),
            nn.ReLU(),
            nn.Conv2d(c, keypoints, 3, 1, 1),
        )
        self.log_temperature = nn.Parameter(torch.zeros(()))
        self.head = nn.Sequential(nn.Linear(2 * keypoints, 128), nn.ReLU(), nn.Linear(128, 2 * latent_dim))

    def feature_points(self, images: torch.Tensor) -> torch.Tensor:
        """``(N, keypoints, 2)`` expected pixel coordinates in [-1, 1]."""
        coords = self.coords.expand(images.shape[0], -1, -1, -1)
        maps = self.conv(torch.cat([images, coords], 1)).flatten(2)
        weights = torch.softmax(maps / self.log_temperature.exp(), dim=-1)
        return weights @ self.grid.T

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.head(self.feature_points(images).flatten(1)).chunk(2, dim=-1)
        return mean, log_std


class SpatialBroadcastDecoder(nn.Module):
    """Spatial broadcast decoder (Watters et al. 2019), as the paper used for the point mass.

    ``x`` is tiled over a ``grid x grid`` map with pixel coordinates appended, passed through
    3x3 convolutions, then upsampled to the image by transposed convolutions (``grid`` < image
    size keeps it CPU-sized; ``grid = image_size`` is the original, all-resolution decoder).
    """

    def __init__(self, latent_dim: int, channels: int = 32, image_size: int = 64, grid: int = 16):
        super().__init__()
        if (error := grid_error(image_size, grid)) is not None:
            raise ValueError(error)
        c = channels
        self.register_buffer("coords", _coords(grid, grid), persistent=False)
        self.grid = grid
        layers: list[nn.Module] = [
            nn.Conv2d(latent_dim + 2, c, 3, 1, 1),
            nn.ReLU(),
            nn.Conv2d(c, c, 3, 1, 1),
            nn.ReLU(),
        ]
        size = grid
        while size < image_size:
            size *= 2
            last = size == image_size
            layers += [nn.ConvTranspose2d(c, 3 if last else c, 4, 2, 1)]
            if not last:
                layers += [nn.ReLU()]
        if grid == image_size:
            layers += [nn.Conv2d(c, 3, 1)]
        self.net = nn.Sequential(*layers)

    @property
    def input_layer(self) -> nn.Conv2d:
        """The layer whose input channel ``i`` is latent axis ``i``."""
        return self.net[0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n = x.shape[0]
        tiled = x[:, :, None, None].expand(-1, -1, self.grid, self.grid)
        return self.net(torch.cat([tiled, self.coords.expand(n, -1, -1, -1)], 1))


class DeconvDecoder(nn.Module):
    """A World-Models-style decoder: linear to a 4x4 map, then four transposed convolutions."""

    def __init__(self, latent_dim: int, channels: int = 32, image_size: int = 64):
        super().__init__()
        c = channels
        self.fc = nn.Sequential(nn.Linear(latent_dim, 2 * c * 16), nn.ReLU())
        self.c = c
        self.net = nn.Sequential(
            nn.ConvTranspose2d(2 * c, 2 * c, 4, 2, 1),
            nn.ReLU(),
            nn.ConvTranspose2d(2 * c, c, 4, 2, 1),
            nn.ReLU(),
            nn.ConvTranspose2d(c, c, 4, 2, 1),
            nn.ReLU(),
            nn.ConvTranspose2d(c, 3, 4, 2, 1),
        )

    @property
    def input_layer(self) -> nn.Linear:
        """The layer whose input ``i`` is latent axis ``i``."""
        return self.fc[0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(self.fc(x).view(-1, 2 * self.c, 4, 4))
