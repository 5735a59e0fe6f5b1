"""Reacher-2D adapted from dm_control's ``reacher`` (paper, section 6 and Appendix B).

Changes to the stock task:

* the shoulder is limited to [-160, 160] degrees and the wrist to [0, 160] degrees, so the arm
  bends one way only and every end-effector position has one configuration, described by
  the two angles without a wrap-around;
* one control step is ``dt = 0.1`` s (20 physics steps of 0.005 s), torques ``u`` in [-1, 1]^2;
  the finer physics step and a stiffer limit (``solreflimit`` 0.01 s) keep full torque from
  overshooting the soft joint limits, as dm_control's 0.02 s steps did (docs/model.md, "Environments");
* joint damping is raised from 0.01 to ``JOINT_DAMPING`` so that the arm settles under
  random torques instead of spinning against its limits, and the joints get a rotor
  inertia (``JOINT_ARMATURE``), as a geared arm has;
* the arm is drawn thicker, its two links in different colours, and the fixed camera is
  lowered to frame the arm's reach (see ``LINK_RADIUS`` and ``CAMERA_HEIGHT``);
* three coloured balls (red, green, blue) stand at fixed places in reach of the arm: the
  targets of the imitation task. The stock task's random target is removed;
* no time limit.

State is ``(theta1, theta2, dtheta1, dtheta2)`` in radians; the end-effector position is
:meth:`Reacher.end_effector`. This module is the arm (its physics, camera and kinematics); the
sequential task on it (reward, scripted demonstrator, the registered environment) is
:mod:`newtonian_vae.envs.reacher_task`, as dm_control separates a Physics from its Task.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from .mujoco_env import MujocoEnv

SHOULDER_RANGE = np.deg2rad([-160.0, 160.0])
WRIST_RANGE = np.deg2rad([0.0, 160.0])
JOINT_DAMPING = 0.05
#: Rotor inertia of each joint (kg m^2), as a geared motor adds. Without it the links'
#: inertia is so small that the damping stops the arm almost at once (a first-order,
#: velocity-like response to torque), and the joints are strongly coupled through a
#: configuration-dependent mass matrix. With it the velocity responds over control steps and the
#: coupling is weak: a system the NewtonianVAE's diagonal transition can describe. (A heavier
#: armature with a stronger gear, less coupled and slower, trained worse.) Measured:
#: docs/reacher.md, "The environment" and run r_w of "What was tried".
JOINT_ARMATURE = 0.005
#: The arm's joint physics: ``project`` (this project's reacher, as trained and reported) or ``stock``
#: (dm_control's damping 0.01 and no rotor inertia; the same limits, balls, camera and dt), a named
#: variant to measure what the heavier damping changes (e.g. Table 1's noisy column).
PHYSICS = {
    "project": {"damping": JOINT_DAMPING, "armature": JOINT_ARMATURE},
    "stock": {"damping": 0.01, "armature": 0.0},
}
#: Torque (N m) of a full action: dm_control's.
ACTUATOR_GEAR = 0.05
CONTROL_TIMESTEP = 0.1
#: Arm lengths: shoulder to wrist, wrist to finger (dm_control's reacher).
LINKS = (0.12, 0.12)
#: Joint configurations at which the three balls sit (their positions follow by kinematics).
BALL_ANGLES = np.array([[-1.6, 1.4], [0.1, 0.9], [1.7, 1.6]])
BALL_COLORS = ("0.9 0.15 0.15 1", "0.15 0.8 0.15 1", "0.2 0.3 0.95 1")
BALL_RADIUS = 0.02
#: Arm capsules drawn 2x the stock radius (0.01 m is ~2 px at 64x64) and the two links in
#: different colours, so that both joint angles can be read off one frame.
LINK_RADIUS = 0.02
LINK_COLORS = {"arm": "0.95 0.6 0.2 1", "hand": "0.85 0.85 0.85 1"}
#: Camera height: the stock 0.75 m sees the whole 0.6 m arena; at 0.63 m the view spans the
#: arm's reach (0.24 m) plus a margin, about 0.008 m per pixel.
CAMERA_HEIGHT = 0.63


def forward_kinematics(theta: np.ndarray) -> np.ndarray:
    """End-effector ``(x, y)`` for joint angles ``theta (..., 2)``."""
    theta = np.asarray(theta, float)
    t1, t12 = theta[..., 0], theta[..., 0] + theta[..., 1]
    return np.stack(
        [LINKS[0] * np.cos(t1) + LINKS[1] * np.cos(t12), LINKS[0] * np.sin(t1) + LINKS[1] * np.sin(t12)], -1
    )


def inverse_kinematics(xy: np.ndarray) -> np.ndarray:
    """The one configuration with wrist angle in [0, pi] that puts the end effector at ``xy``."""
    x, y = np.asarray(xy, float)
    l1, l2 = LINKS
    c2 = np.clip((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    t2 = np.arccos(c2)
    t1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    t1 = (t1 + np.pi) % (2 * np.pi) - np.pi
    return np.array([t1, t2])


BALL_POSITIONS = forward_kinematics(BALL_ANGLES)


def _model_xml(physics: str = "project") -> tuple[str, dict]:
    from dm_control.suite import reacher

    xml, assets = reacher.get_model_and_assets()
    root = ET.fromstring(xml)
    for joint in root.iter("joint"):
        name = joint.get("name")
        if name in ("shoulder", "wrist"):
            lo, hi = np.rad2deg(SHOULDER_RANGE if name == "shoulder" else WRIST_RANGE)
            joint.set("limited", "true")
            joint.set("range", f"{lo:g} {hi:g}")
            joint.set("damping", f"{PHYSICS[physics]['damping']}")
            joint.set("armature", f"{PHYSICS[physics]['armature']}")
            joint.set("solreflimit", "0.01 1")
    for motor in root.iter("motor"):
        motor.set("gear", f"{ACTUATOR_GEAR}")
    root.find("option").set("timestep", "0.005")
    for geom in root.iter("geom"):
        if geom.get("name") in LINK_COLORS:
            geom.set("size", f"{LINK_RADIUS}")
            geom.set("rgba", LINK_COLORS[geom.get("name")])
            geom.attrib.pop("material", None)
        elif geom.get("name") == "finger":
            geom.set("size", f"{LINK_RADIUS}")
    for camera in root.iter("camera"):
        if camera.get("name") == "fixed":
            camera.set("pos", f"0 0 {CAMERA_HEIGHT}")
    world = root.find("worldbody")
    for geom in list(world.findall("geom")):
        if geom.get("name") == "target":
            world.remove(geom)
    for i, ((x, y), rgba) in enumerate(zip(BALL_POSITIONS, BALL_COLORS, strict=True)):
        ET.SubElement(
            world,
            "geom",
            name=f"ball{i}",
            type="sphere",
            size=f"{BALL_RADIUS}",
            pos=f"{x:.5f} {y:.5f} 0.005",
            rgba=rgba,
            contype="0",
            conaffinity="0",
        )
    return ET.tostring(root, encoding="unicode"), assets


class Reacher(MujocoEnv):
    """The arm alone: no task (see :class:`~newtonian_vae.envs.reacher_task.ReacherTask`)."""

    name = "reacher"
    dt = CONTROL_TIMESTEP
    action_dim = 2
    position_names = ("theta1", "theta2")
    #: Success: every joint within 5% of its range of the goal angle (see :meth:`goal_distance`).
    success_threshold = 0.05
    distance_unit = "largest joint error / joint range"

    #: Which :data:`PHYSICS` the arm has.
    physics = "project"
    departures = (
        f"joint damping {JOINT_DAMPING:g} and armature {JOINT_ARMATURE:g} (damped-reacher), thicker links, lowered "
        "camera, 0.005 s physics steps (reacher-view), success within 5% of each joint's range (success); the stock "
        "arm: reacher_stock"
    )

    def __init__(self, image_size: int = 64, renders: bool = True):
        super().__init__(*_model_xml(self.physics), image_size, renders)
        self._finger = self.model.geom("finger").id

    @property
    def position_range(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([SHOULDER_RANGE[0], WRIST_RANGE[0]]), np.array([SHOULDER_RANGE[1], WRIST_RANGE[1]])

    def sample_position(self, rng: np.random.Generator) -> np.ndarray:
        low, high = self.position_range
        return rng.uniform(low, high)

    def end_effector(self) -> np.ndarray:
        """``(x, y)`` of the finger in metres."""
        return self.data.geom_xpos[self._finger, :2].copy()

    def goal_distance(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Largest joint error as a fraction of that joint's range."""
        low, high = self.position_range
        return np.max(np.abs(np.asarray(position) - np.asarray(goal)) / (high - low), axis=-1)
