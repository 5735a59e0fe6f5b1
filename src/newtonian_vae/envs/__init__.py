"""Environment registry: ``make(name)`` builds any registered environment."""

from __future__ import annotations

from .base import Env

_REGISTRY = {
    "point_mass": ("newtonian_vae.envs.point_mass", "PointMass"),
    "reacher": ("newtonian_vae.envs.reacher_task", "ReacherTask"),
    "reacher_stock": ("newtonian_vae.envs.reacher_task", "StockReacherTask"),
    "fetch": ("newtonian_vae.envs.fetch", "Fetch"),
    "fetch_stock": ("newtonian_vae.envs.fetch", "StockFetch"),
}


class UnknownEnvironment(ValueError):
    pass


def names() -> list[str]:
    return sorted(_REGISTRY)


def env_class(name: str) -> type[Env]:
    """The class of environment ``name`` (its ``dt``, ``action_dim`` and ``image_size``), unbuilt."""
    if name not in _REGISTRY:
        raise UnknownEnvironment(f"unknown environment {name!r}; choose one of: {', '.join(names())}")
    import importlib

    module, cls = _REGISTRY[name]
    return getattr(importlib.import_module(module), cls)


def make(name: str, image_size: int | None = None) -> Env:
    """Environment ``name``, rendering ``image_size`` square frames (its class's default if ``None``)."""
    cls = env_class(name)
    return cls() if image_size is None else cls(image_size=image_size)


__all__ = ["Env", "env_class", "make", "names", "UnknownEnvironment"]
