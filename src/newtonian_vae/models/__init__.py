"""Latent models behind one interface (:class:`LatentModel`)."""

from __future__ import annotations

from .base import Batch, LatentModel
from .newtonian import NewtonianConfig, NewtonianVAE

MODELS = ("newtonian",)


def build_model(cfg) -> LatentModel:
    """The model named by a :class:`RunConfig`, with ``dt`` and sizes from the data."""
    if cfg.model == "newtonian":
        nc = NewtonianConfig(**{**cfg.newtonian.__dict__, "dt": cfg.dt})
        return NewtonianVAE(cfg.action_dim, nc, cfg.image_size)
    raise ValueError(f"unknown model {cfg.model!r}; choose one of: {', '.join(MODELS)}")


__all__ = ["Batch", "LatentModel", "NewtonianConfig", "NewtonianVAE", "build_model", "MODELS"]
