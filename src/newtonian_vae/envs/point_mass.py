"""Point mass adapted from dm_control's ``point_mass`` (paper, Appendix B).

Changes to the stock task, each for a stated reason:

* one control step is ``dt = 0.5`` s (25 physics steps of 0.02 s), as in the paper;
* no time limit: dm_control's 20 s limit silently resets the mass after 40 steps;
* the mass is drawn larger (radius ``MASS_RADIUS`` = 0.035 m, about 7 pixels across at
  64x64 instead of 2) so that the frame carries its position;
* the target sphere is hidden: it is part of the stock task's reward, not of this system.

Dynamics are the stock ones: mass 0.3 kg, joint damping 1 N s/m, force ``0.1 u`` N per axis
with ``u`` in [-1, 1]^2, motion bounded by the slide-joint limits at +-0.29 m (the edges of
the frame). State is ``(x, y, vx, vy)``; image columns follow ``x``, rows follow ``-y``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from .mujoco_env import MujocoEnv

MASS_RADIUS = 0.035
CONTROL_TIMESTEP = 0.5
#: Slide-joint limit: the mass stops at the edges of the frame.
POSITION_LIMIT = 0.29
#: Random starts and goals are drawn where the whole mass is inside the frame.
SAMPLE_LIMIT = POSITION_LIMIT - MASS_RADIUS


def _model_xml() -> tuple[str, dict]:
    from dm_control.suite import point_mass

    xml, assets = point_mass.get_model_and_assets()
    root = ET.fromstring(xml)
    for geom in root.iter("geom"):
        if geom.get("name") == "pointmass":
            geom.set("size", f"{MASS_RADIUS}")
        if geom.get("name") == "target":
            geom.set("rgba", "0 0 0 0")
            geom.attrib.pop("material", None)
    return ET.tostring(root, encoding="unicode"), assets


class PointMass(MujocoEnv):
    name = "point_mass"
    dt = CONTROL_TIMESTEP
    action_dim = 2
    position_names = ("x", "y")
    #: 5% of the arena's 0.6 m width.
    success_threshold = 0.03
    departures = "mass radius 0.035 m, target hidden, no time limit (point-mass), success within 3 cm (success)"

    def __init__(self, image_size: int = 64):
        super().__init__(*_model_xml(), image_size)

    @property
    def position_range(self) -> tuple[np.ndarray, np.ndarray]:
        return np.full(2, -POSITION_LIMIT), np.full(2, POSITION_LIMIT)

    def sample_position(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(-SAMPLE_LIMIT, SAMPLE_LIMIT, size=2)
