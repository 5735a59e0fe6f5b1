"""NewtonianVAE: latent spaces in which a PID controller drives a robot to a goal image.

Reference implementation of Jaques, Burke and Hospedales, "NewtonianVAE: Proportional
Control and Goal Identification from Pixels via Physical Latent Spaces", CVPR 2021.
"""

import os

# MuJoCo picks its OpenGL backend at import time: render headless unless the user chose.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
