"""Fetch-3D from gymnasium-robotics' ``FetchReach-v4`` (paper, section 6).

The configuration is 4-D: the gripper position ``(x, y, z)`` and its opening ``w`` (the sum of
the two finger joints); actions are 4-D in [-1, 1].

**Acceleration-like actions.** The stock action is a displacement of the mocap target of up
to 5 cm per 0.04 s step: a *velocity* command, for which the NewtonianVAE's ``C u`` term (a
force, eq. nvae_trans) is the wrong model. Here the action drives a damped double integrator
on the target instead, ``s' = s + dt * (ACCEL * u - DAMPING * s)``, ``target' = target + dt * s'``,
so ``u`` acts as a force on the target and the gripper follows through the stock mocap weld.
The target is clipped to the workspace box (the stock goal range, +-15 cm around the start,
but at most 10 cm down, where the table would stop the gripper),
which bounds the motion like the frame edges bound the point mass. FetchReach blocks the
gripper (no actuator); its opening here follows the same integrator and is set on the two
finger joints directly, as the stock environment does when it holds them closed.

**The torso is held.** The stock model starts the torso-lift joint below its lower limit and gives
it no actuator, only a damping of 1e7, so the limit pushed it up for as long as an episode ran, with
the arm's posture changing around the welded gripper: a frame depended on the time since the reset
as well as on the gripper. The torso is now fixed at its start, as a real Fetch's position-controlled
torso is (``tests/envs/test_fetch.py``; measured: docs/reliability.md, section 5).

**The arm's posture is a function of the gripper position.** Seven joints hold a 3-D gripper
position, so the upper arm's roll is free around it: reached along one path the arm could end far
from the posture ``set_state`` settles into at the same gripper position (how goal images are
made), in a visibly different frame (``benchmarks/fetch_posture.py``). A spring on that joint toward
its home angle (``ROLL_STIFFNESS``), as a robot's null-space posture task does, makes the posture the
same from every path, at the cost of a small offset between the target and the gripper at the
workspace's far corners (measured: docs/reliability.md, section 5).

**The stock arm** (``make("fetch_stock")``, :class:`StockFetch`): the same task, camera and actions
on FetchReach-v4's own arm, the torso free (its limit pushes it up as above) and no roll spring, as
the paper's ``FetchReachEnv`` has it. The acceleration-like actions have no switch.

Frames come from a fixed free camera looking diagonally at the workspace; the goal marker site is
hidden. One control step is ``dt = 0.1`` s (50 physics steps of 0.002 s).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .base import Env
from .mujoco_render import FrameRenderer, configure_fast_rendering

CONTROL_TIMESTEP = 0.1
#: Gripper workspace around its start: +-15 cm in x and y (the stock goal range) and
#: -10 / +15 cm in z, since the table stops the gripper not far below -10 cm (docs/model.md, ``fetch-view``).
WORKSPACE_LOW = np.array([-0.15, -0.15, -0.10])
WORKSPACE_HIGH = np.array([0.15, 0.15, 0.15])
OPENING_RANGE = (0.0, 0.1)
ACCEL = 2.0
#: The torso-lift joint's damping (stock 1e7), with its limit off, holds it still under the arm's
#: weight (docs/reliability.md, section 5); far stiffer makes the simulation unstable. See the
#: module's docstring.
TORSO_DAMPING = 1e8
#: The upper arm's roll spring toward its home angle (N m / rad): softer leaves the posture
#: path-dependent, stiffer pulls the gripper off its target at the corners (module docstring;
#: measured: docs/reliability.md, section 5).
ROLL_STIFFNESS = 500.0
DAMPING = 4.0
MAX_SPEED = 0.5
#: A diagonal view: x and y move the gripper along different image diagonals and z moves it
#: vertically. (An earlier view along x, azimuth 160, left x as depth only, and the model
#: learned x poorly: docs/reacher.md, "The environment".)
CAMERA_AZIMUTH, CAMERA_ELEVATION, CAMERA_DISTANCE, CAMERA_LOOKAT_DZ = 135.0, -30.0, 0.95, 0.05


def _make_stock_env():
    import contextlib
    import io

    import gymnasium as gym

    # Its import prints a notice about the Adroit hands' rewards to stderr: not about FetchReach.
    with contextlib.redirect_stderr(io.StringIO()):
        import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    return gym.make("FetchReach-v4").unwrapped


class Fetch(Env):
    name = "fetch"
    revision = 3
    revision_notes = {
        2: "the torso held in place (7ad6b6b); in revision 1 it crept up 2.4 mm a second",
        3: "a spring on the upper arm's roll: the arm's posture no longer depends on the path",
    }
    dt = CONTROL_TIMESTEP
    action_dim = 4
    position_names = ("x", "y", "z", "opening")
    goal_names = ("x", "y", "z")
    #: Success: gripper within 2 cm of the goal position (opening not counted).
    success_threshold = 0.02
    departures = (
        f"torso held (fetch-torso), a {ROLL_STIFFNESS:g} N m/rad spring on the upper arm's roll (fetch-roll-spring), "
        "acceleration-like actions (fetch-action), diagonal camera and workspace box (fetch-view), success within "
        "2 cm (success); the stock arm: fetch_stock"
    )
    #: The torso-lift joint held at its start (``TORSO_DAMPING``, limit off); ``False``: the stock joint.
    hold_torso = True
    #: The roll spring's stiffness (``ROLL_STIFFNESS``); 0: the stock joint, left as FetchReach-v4 builds it.
    roll_stiffness = ROLL_STIFFNESS

    def __init__(self, image_size: int = 64):
        self._stock = _make_stock_env()
        self._stock.reset(seed=0)
        self.model, self.data = self._stock.model, self._stock.data
        configure_fast_rendering(self.model)
        self.model.site_rgba[:, 3] = 0.0  # the goal marker and the grip site
        self.image_size = image_size
        self._n_substeps = int(round(self.dt / self.model.opt.timestep))
        self._grip = self.model.site("robot0:grip").id
        self._fingers = [
            self.model.joint(n).qposadr[0] for n in ("robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint")
        ]
        self._finger_dofs = [
            self.model.joint(n).dofadr[0] for n in ("robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint")
        ]
        if self.hold_torso:
            torso = self.model.joint("robot0:torso_lift_joint")
            self.model.jnt_limited[torso.id] = 0  # its start is below the limit, which pushed it up
            self.model.dof_damping[torso.dofadr[0]] = TORSO_DAMPING
        self._home_qpos, self._home_qvel = self.data.qpos.copy(), self.data.qvel.copy()
        if self.roll_stiffness:
            self.set_roll_stiffness(self.roll_stiffness)
        self.center = self.data.site_xpos[self._grip].copy()
        # The mocap body is welded to the gripper body (as the stock env re-syncs it each step):
        # the mocap target sits at that body's pose, a fixed offset from the grip site.
        body = self.model.body("robot0:gripper_link").id
        self._home_mocap_quat = self.data.xquat[body].copy()
        self._mocap_offset = self.data.xpos[body] - self.center
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = self.center + np.array([0.0, 0.0, CAMERA_LOOKAT_DZ])
        camera.distance, camera.azimuth, camera.elevation = CAMERA_DISTANCE, CAMERA_AZIMUTH, CAMERA_ELEVATION
        self._renderer = FrameRenderer(self.model, camera, size=image_size)
        self._target = np.zeros(4)  # mocap target (x, y, z) and opening
        self._speed = np.zeros(4)

    def set_roll_stiffness(self, stiffness: float) -> None:
        """The spring (N m / rad) on the upper arm's roll toward its home angle (``ROLL_STIFFNESS``; 0: stock)."""
        roll = self.model.joint("robot0:upperarm_roll_joint")
        self.model.jnt_stiffness[roll.id] = stiffness
        self.model.qpos_spring[roll.qposadr[0]] = self._home_qpos[roll.qposadr[0]]

    @property
    def position_range(self) -> tuple[np.ndarray, np.ndarray]:
        low = np.concatenate([self.center + WORKSPACE_LOW, [OPENING_RANGE[0]]])
        high = np.concatenate([self.center + WORKSPACE_HIGH, [OPENING_RANGE[1]]])
        return low, high

    def sample_position(self, rng: np.random.Generator) -> np.ndarray:
        low, high = self.position_range
        return rng.uniform(low, high)

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        return self.set_state(np.concatenate([self.sample_position(rng), np.zeros(4)]))

    def _apply_target(self) -> None:
        self.data.mocap_pos[0] = self._target[:3] + self._mocap_offset
        for adr in self._fingers:
            self.data.qpos[adr] = self._target[3] / 2
        for dof in self._finger_dofs:
            self.data.qvel[dof] = self._speed[3] / 2

    def step(self, u: np.ndarray) -> np.ndarray:
        u = np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0)
        self._speed = np.clip(self._speed + self.dt * (ACCEL * u - DAMPING * self._speed), -MAX_SPEED, MAX_SPEED)
        low, high = self.position_range
        new = np.clip(self._target + self.dt * self._speed, low, high)
        self._speed = np.where((new == low) | (new == high), 0.0, self._speed)
        self._target = new
        self._apply_target()
        mujoco.mj_step(self.model, self.data, nstep=self._n_substeps)
        mujoco.mj_forward(self.model, self.data)
        return self._renderer.render(self.data)

    def state(self) -> np.ndarray:
        """``(x, y, z, opening)`` of the gripper and the velocity of its target."""
        grip = self.data.site_xpos[self._grip]
        opening = sum(self.data.qpos[a] for a in self._fingers)
        return np.concatenate([grip, [opening], self._speed]).astype(np.float64)

    def set_state(self, state: np.ndarray) -> np.ndarray:
        """Move the gripper to ``state[:4]`` (arm settled there), with target velocity ``state[4:]``."""
        state = np.asarray(state, dtype=np.float64)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = self._home_qpos, self._home_qvel
        self.data.mocap_quat[0] = self._home_mocap_quat
        low, high = self.position_range
        self._target = np.clip(state[:4], low, high)
        self._speed = np.zeros(4)
        self._apply_target()
        # Let the weld pull the arm to the target (2 s), then set the requested velocity.
        for _ in range(20):
            mujoco.mj_step(self.model, self.data, nstep=self._n_substeps)
            self._apply_target()
        self.data.qvel[:] = 0.0
        self._speed = np.asarray(state[4:8], float).copy() if len(state) >= 8 else np.zeros(4)
        mujoco.mj_forward(self.model, self.data)
        return self._renderer.render(self.data)

    def goal_distance(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Euclidean distance of the gripper positions (``goal_names``: the opening is not counted)."""
        d = len(self.goal_names)
        return np.linalg.norm(np.asarray(position)[..., :d] - np.asarray(goal)[..., :d], axis=-1)

    def close(self) -> None:
        self._renderer.close()
        self._stock.close()


class StockFetch(Fetch):
    """Fetch on FetchReach-v4's own arm (the paper's ``FetchReachEnv``): the torso-lift joint as
    stock (below its limit, no actuator, so it creeps up during an episode) and no spring on the
    upper arm's roll; the task, camera and acceleration-like actions of :class:`Fetch`.
    ``make("fetch_stock")``; its frames are those of Fetch revision 1."""

    name = "fetch_stock"
    revision = 1
    revision_notes: dict[int, str] = {}
    departures = (
        "FetchReach-v4's arm: torso free, no roll spring; acceleration-like actions (fetch-action), diagonal camera "
        "and workspace box (fetch-view), success within 2 cm (success)"
    )
    hold_torso = False
    roll_stiffness = 0.0
