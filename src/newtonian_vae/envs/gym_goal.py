"""The pixel environments in goal-conditioned form (the ``GoalEnv`` protocol of Gymnasium-Robotics),
for hindsight relabelling (HER).

Observation: a ``Dict`` with

* ``observation``: the camera frame, ``(64, 64, 3)`` uint8, as in :class:`~.gym_pixels.PixelEnv`;
* ``achieved_goal``: the true configuration now, ``(len(position_names),)`` float64;
* ``desired_goal``: the goal configuration, same shape.

Why the goals are configurations and not images: HER replaces ``desired_goal`` by an
``achieved_goal`` seen later in the episode and recomputes the reward with
``compute_reward(achieved_goal, desired_goal, info)`` over a whole batch. stable-baselines3's
``HerReplayBuffer`` passes empty ``info`` dicts there (unless ``copy_info_dict=True``, and even then
the info of the relabelled transition, not that of the step whose achieved goal became the goal),
so the reward must follow from the two goals alone. The success rule is a true distance
(``goal_distance < success_threshold``, the rule ``nvae control`` scores), which two images do not
give. So the goals are the configurations, as Fetch's goals are gripper positions; the images stay
available: the goal image is ``info["goal_frame"]`` at reset, and :meth:`GoalPixelEnv.goal_frame`
renders any goal (a relabelled one included) as the frame of the system at rest there.
A policy that must act from pixels alone should therefore not take ``achieved_goal`` as an input:
it is the true state.

Reward (``compute_reward``, vectorised over leading axes): ``"sparse"`` (default, as Fetch):
``0`` on success, ``-1`` otherwise; ``"dense"``: ``-goal_distance``. ``info["is_success"]`` is the
same rule. Episodes end by the registered time limit only (``terminated`` is always ``False``,
as in Gymnasium-Robotics), so a relabelled transition never inherits a wrong terminal flag.
Registered ids: ``NewtonianVAE/PointMassGoal-v0``, ``ReacherGoal-v0``, ``FetchGoal-v0`` (see
:mod:`.gym_pixels`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .gym_pixels import PixelEnv

REWARD_TYPES = ("sparse", "dense")


class GoalPixelEnv(PixelEnv):
    def __init__(self, env_name: str = "point_mass", render_mode: str | None = None, reward_type: str = "sparse"):
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {REWARD_TYPES}, got {reward_type!r}")
        super().__init__(env_name, render_mode)
        self.reward_type = reward_type
        goal = gym.spaces.Box(-np.inf, np.inf, (len(self.sim.position_names),), np.float64)
        self.observation_space = gym.spaces.Dict(
            {"observation": self.observation_space, "achieved_goal": goal, "desired_goal": goal}
        )

    def _obs(self) -> dict:
        return {"observation": self._frame, "achieved_goal": self.sim.position(), "desired_goal": self._goal.copy()}

    def _info(self, goal_frame=None) -> dict:
        info = super()._info(goal_frame)
        info["is_success"] = bool(info["distance"] < self.sim.success_threshold)
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        _, info = super().reset(seed=seed, options=options)
        return self._obs(), info

    def step(self, action):
        self._frame = self.sim.step(np.asarray(action, dtype=np.float64))
        obs, info = self._obs(), self._info()
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        return obs, reward, False, False, info

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Reward of reaching ``achieved_goal`` when ``desired_goal`` was asked, from the goals alone.

        ``achieved_goal, desired_goal: (..., D)`` configurations -> ``(...)`` float32; ``info`` is
        not used (HER passes one per transition, or empty ones).
        """
        d = self.sim.goal_distance(achieved_goal, desired_goal)
        if self.reward_type == "dense":
            return -d.astype(np.float32)
        return -(d >= self.sim.success_threshold).astype(np.float32)

    def compute_terminated(self, achieved_goal, desired_goal, info) -> bool:
        return False

    def compute_truncated(self, achieved_goal, desired_goal, info) -> bool:
        return False

    def goal_frame(self, goal: np.ndarray) -> np.ndarray:
        """The frame of the system at rest at configuration ``goal`` ``(D,)``: ``(64, 64, 3)`` uint8."""
        return self.sim.render_position(np.asarray(goal, dtype=np.float64))
