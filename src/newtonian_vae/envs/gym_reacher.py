"""The reacher's sequential task as a ``gymnasium.Env`` over the true proprioceptive state, for
learners that see joints rather than pixels (GAIL in Table 1). No rendering.

Observation: ``(theta1, theta2, dtheta1, dtheta2)``; action: two torques in [-1, 1]; episodes
start as the demonstrations do (``demo_start``, at rest) and are truncated after ``horizon``
steps. The reward is the task's: +1 for each ball reached in order (``sequential_reward``'s
condition, counted at the step it first holds), so a full episode sums to the same number.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .reacher import BALL_POSITIONS, Reacher, forward_kinematics
from .reacher_task import CLEAN_HORIZON, REACH_TOLERANCE, SPEED_TOLERANCE, demo_start


class ProprioceptiveReacher(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, horizon: int = CLEAN_HORIZON):
        self.horizon = horizon
        self._env = Reacher(renders=False)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._env.place(np.concatenate([demo_start(self.np_random), np.zeros(2)]))
        self._t, self._target = 0, 0
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        return self._env.state().astype(np.float32)

    def step(self, action):
        self._env.advance(np.asarray(action, float))
        self._t += 1
        s = self._env.state()
        reward = 0.0
        if self._target < len(BALL_POSITIONS):
            near = np.linalg.norm(forward_kinematics(s[:2]) - BALL_POSITIONS[self._target]) < REACH_TOLERANCE
            if near and np.linalg.norm(s[2:4]) < SPEED_TOLERANCE:
                self._target += 1
                reward = 1.0
        return self._obs(), reward, False, self._t >= self.horizon, {"task_reward": self._target}

    def close(self):
        self._env.close()
