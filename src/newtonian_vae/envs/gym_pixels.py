"""The environments as Gymnasium ``Env``s with 64x64 RGB observations: reach a goal image.

Each episode starts at a random configuration at rest with a random goal configuration; the
observation is the camera frame, ``info["goal_frame"]`` the frame of the goal (what a latent
controller is given), the reward the negative true distance to the goal, and the episode
terminates once within the environment's success threshold. The same tasks in goal-conditioned
form (``Dict`` observation, ``compute_reward``, ``info["is_success"]``) are in :mod:`.gym_goal`.

Importing this module registers every id (``IDS``, ``GOAL_IDS``). Gymnasium 1.x no longer loads
plugin entry points, so the ids exist after an import only; ``gym.make`` does that import itself
when the id names this module::

    import gymnasium as gym
    env = gym.make("newtonian_vae.envs.gym_pixels:NewtonianVAE/PointMass-v0")  # also Reacher-v0, Fetch-v0
    env = gym.make("newtonian_vae.envs.gym_pixels:NewtonianVAE/PointMassGoal-v0")  # also ReacherGoal-v0, ...
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from . import make

#: Registered id -> (environment name, steps before truncation: the control presets' lengths).
IDS = {
    "NewtonianVAE/PointMass-v0": ("point_mass", 50),
    "NewtonianVAE/Reacher-v0": ("reacher", 100),
    "NewtonianVAE/Fetch-v0": ("fetch", 60),
}
#: The goal-conditioned forms (:class:`~.gym_goal.GoalPixelEnv`), same environments and lengths.
GOAL_IDS = {_id.replace("-v0", "Goal-v0"): spec for _id, spec in IDS.items()}


class PixelEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, env_name: str = "point_mass", render_mode: str | None = None):
        self.sim = make(env_name)
        self.render_mode = render_mode
        s = self.sim.image_size
        self.observation_space = gym.spaces.Box(0, 255, (s, s, 3), np.uint8)
        self.action_space = gym.spaces.Box(
            self.sim.action_low.astype(np.float32), self.sim.action_high.astype(np.float32), dtype=np.float32
        )
        self.metadata = {**self.metadata, "render_fps": int(round(1 / self.sim.dt))}
        self._frame, self._goal = None, None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start, goal = self.sim.sample_position(self.np_random), self.sim.sample_position(self.np_random)
        self._goal = goal
        goal_frame = self.sim.render_position(goal)
        d = len(self.sim.position_names)
        self._frame = self.sim.set_state(np.concatenate([start, np.zeros(len(self.sim.state()) - d)]))
        return self._frame, self._info(goal_frame)

    def _info(self, goal_frame=None) -> dict:
        info = {
            "state": self.sim.state(),
            "goal": self._goal.copy(),
            "distance": float(self.sim.goal_distance(self.sim.position(), self._goal)),
        }
        if goal_frame is not None:
            info["goal_frame"] = goal_frame
        return info

    def step(self, action):
        self._frame = self.sim.step(np.asarray(action, dtype=np.float64))
        info = self._info()
        terminated = info["distance"] < self.sim.success_threshold
        return self._frame, -info["distance"], bool(terminated), False, info

    def render(self):
        return None if self._frame is None else self._frame.copy()

    def close(self):
        self.sim.close()


for _id, (_name, _steps) in IDS.items():
    if _id not in gym.registry:
        gym.register(_id, entry_point=PixelEnv, kwargs={"env_name": _name}, max_episode_steps=_steps)
for _id, (_name, _steps) in GOAL_IDS.items():
    if _id not in gym.registry:
        entry = "newtonian_vae.envs.gym_goal:GoalPixelEnv"
        gym.register(_id, entry_point=entry, kwargs={"env_name": _name}, max_episode_steps=_steps)
