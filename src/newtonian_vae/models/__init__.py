"""Latent models behind one interface (:class:`LatentModel`)."""

from __future__ import annotations

from dataclasses import replace

import torch

from ..configs import ALL_MODELS, MODELS
from .base import Batch, LatentModel
from .e2c import E2C, E2CConfig
from .newtonian import NewtonianConfig, NewtonianVAE
from .vae import VAE, VAEConfig

_TRANSITIONS = {"newtonian": "diagonal", "full-newtonian": "full", "fixed-newtonian": "fixed"}


def build_model(cfg) -> LatentModel:
    """The model named by a :class:`~newtonian_vae.train.config.RunConfig`, with ``dt`` and sizes from the data, its
    convolutions in channels-last memory format with ``train.channels_last``."""
    if cfg.model in _TRANSITIONS:
        nc = replace(cfg.newtonian, dt=cfg.dt, transition=_TRANSITIONS[cfg.model])
        model = NewtonianVAE(cfg.action_dim, nc, cfg.image_size)
    elif cfg.model == "e2c":
        model = E2C(cfg.action_dim, cfg.e2c, cfg.image_size)
    elif cfg.model == "vae":
        model = VAE(cfg.action_dim, cfg.vae, cfg.image_size)
    else:
        raise ValueError(f"unknown model {cfg.model!r}; choose one of: {', '.join(ALL_MODELS)}")
    if cfg.train.channels_last:  # 4-d weights only; a convolution with them gives channels-last outputs
        model.to(memory_format=torch.channels_last)
    return model


__all__ = [
    "Batch",
    "LatentModel",
    "NewtonianConfig",
    "NewtonianVAE",
    "E2C",
    "E2CConfig",
    "VAE",
    "VAEConfig",
    "build_model",
    "MODELS",
    "ALL_MODELS",
]
