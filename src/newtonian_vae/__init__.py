"""NewtonianVAE: latent spaces in which a PID controller drives a robot to a goal image.

Reference implementation of Jaques, Burke and Hospedales, "NewtonianVAE: Proportional
Control and Goal Identification from Pixels via Physical Latent Spaces", CVPR 2021.

``newtonian_vae.load_run(RUN)`` opens a trained run from Python (:mod:`newtonian_vae.api`); it is
imported on first use, so ``import newtonian_vae`` stays light (no PyTorch).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

# MuJoCo picks its OpenGL backend at import time: render headless unless the user chose.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
__all__ = ["__version__", "load_run"]

if TYPE_CHECKING:
    from .api import load_run


def __getattr__(name: str):
    if name == "load_run":
        from .api import load_run

        return load_run
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
