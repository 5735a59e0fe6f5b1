"""The reacher's sequential task (Appendix B): scripted demonstrations and the sparse reward.

Reward: +1 when the end effector is within ``REACH_TOLERANCE`` of the *current* target ball and
the joint speed is below ``SPEED_TOLERANCE``; the current target then advances to the next ball.
Balls count only in order (reaching the second first scores nothing), so the maximum is 3.
Rollouts are scored over ``CLEAN_HORIZON`` steps, or ``NOISY_HORIZON`` steps with action noise
``N(0, NOISE_STD^2)``.
"""

from __future__ import annotations

import numpy as np

from .reacher import BALL_POSITIONS, WRIST_RANGE, Reacher, forward_kinematics, inverse_kinematics

REACH_TOLERANCE = 0.015
SPEED_TOLERANCE = 0.2
CLEAN_HORIZON = 120
NOISY_HORIZON = 220
NOISE_STD = 0.25


def sequential_reward(states: np.ndarray, balls: np.ndarray = BALL_POSITIONS) -> int:
    """Reward of a trajectory of true states ``(T, 4)`` = (theta1, theta2, dtheta1, dtheta2)."""
    ee = forward_kinematics(states[:, :2])
    speed = np.linalg.norm(states[:, 2:4], axis=-1)
    target = 0
    for p, s in zip(ee, speed, strict=True):
        if target < len(balls) and np.linalg.norm(p - balls[target]) < REACH_TOLERANCE and s < SPEED_TOLERANCE:
            target += 1
    return target


def demo_start(rng: np.random.Generator) -> np.ndarray:
    """Start angles of a demonstration.

    The paper draws the shoulder as ``0.5 + (rand - 0.5)`` and the wrist as
    ``-pi + 0.3 + rand * 0.5`` rad, for a wrist that bends the other way. Our wrist bends in
    [0, 160] degrees, so the wrist is mirrored to ``pi - 0.3 - rand * 0.5`` and clipped to its
    limit (2.79 rad): the arm starts folded back, as in the paper's figure.
    """
    shoulder = 0.5 + (rng.random() - 0.5)
    wrist = min(np.pi - 0.3 - rng.random() * 0.5, WRIST_RANGE[1])
    return np.array([shoulder, wrist])


class ScriptedReacher:
    """Joint-space PD towards the inverse-kinematics solution of each ball in turn.

    It moves to a ball, holds there for ``hold`` steps once the reward condition holds, then
    moves on; after the last ball it stays. Uses the true state (it is the demonstrator).
    """

    def __init__(self, K_p: float = 5.0, K_d: float = 0.05, hold: int = 4, balls: np.ndarray = BALL_POSITIONS):
        self.K_p, self.K_d, self.hold = K_p, K_d, hold
        self.goals = np.array([inverse_kinematics(b) for b in balls])
        self.balls = balls
        self.reset()

    def reset(self) -> None:
        self.target, self.held = 0, 0

    def __call__(self, state: np.ndarray) -> np.ndarray:
        theta, dtheta = state[:2], state[2:4]
        if self.target < len(self.goals) - 1:
            near = np.linalg.norm(forward_kinematics(theta) - self.balls[self.target]) < REACH_TOLERANCE
            if near and np.linalg.norm(dtheta) < SPEED_TOLERANCE:
                self.held += 1
                if self.held >= self.hold:
                    self.target, self.held = self.target + 1, 0
        goal = self.goals[self.target]
        return np.clip(self.K_p * (goal - theta) - self.K_d * dtheta, -1.0, 1.0)


class ReacherTask(Reacher):
    """The reacher with its sequential task: what ``make("reacher")`` builds. Control episodes
    report the task's reward condition at the goal; ``nvae collect reacher --demos N`` records the
    scripted demonstrator from the task's starts (:func:`newtonian_vae.data.demos.record_demonstrations`)."""

    def task_precision(self, state: np.ndarray, goal: np.ndarray) -> dict:
        """The imitation task's reward condition (Appendix B) against the goal's finger position:
        the finger within 0.015 of it with a joint speed below 0.2."""
        error = float(np.linalg.norm(forward_kinematics(state[:2]) - forward_kinematics(goal)))
        speed = float(np.linalg.norm(state[2:4]))
        return {
            "end_effector_error": error,
            "speed": speed,
            "reward_condition": bool(error < REACH_TOLERANCE and speed < SPEED_TOLERANCE),
        }

    def demonstrator(self) -> ScriptedReacher:
        return ScriptedReacher()

    def demo_start(self, rng: np.random.Generator) -> np.ndarray:
        return demo_start(rng)


class StockReacherTask(ReacherTask):
    """The same task on the stock-like arm (:data:`~newtonian_vae.envs.reacher.PHYSICS` ``stock``:
    dm_control's joint damping, no rotor inertia): ``make("reacher_stock")``."""

    name = "reacher_stock"
    physics = "stock"
    departures = (
        "dm_control's joint damping 0.01 and no armature; thicker links, lowered camera, 0.005 s physics steps "
        "(reacher-view), success within 5% of each joint's range (success)"
    )

    def demonstrator(self) -> ScriptedReacher:
        """The PD law retuned for the lighter arm, which the project arm's gains (5, 0.05) never settle
        below the speed bound; chosen on validation starts in a grid of K_p 1-5, K_d 0.05-0.4
        (docs/imitation.md, "The noisy column's ceiling"; test starts: benchmarks/reacher_physics.py)."""
        return ScriptedReacher(K_p=1.0, K_d=0.2)
