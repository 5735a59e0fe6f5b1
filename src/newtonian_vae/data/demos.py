"""Scripted demonstrations recorded as episodes: the task's demonstrator run from the task's starts."""

from __future__ import annotations

import numpy as np

from ..envs.base import Env
from ..progress import bar
from .episodes import Episodes


def record_demonstrations(
    env: Env, episodes: int, steps: int, seed: int, noise_std: float = 0.0, progress: bool = True
) -> Episodes:
    """``episodes`` demonstrations of ``steps`` actions by ``env.demonstrator()`` from
    ``env.demo_start``, with action noise ``N(0, noise_std^2)`` before clipping; flagged as
    demonstrations. Raises ``NotImplementedError`` for an environment without a scripted task."""
    policy = env.demonstrator()
    rng = np.random.default_rng(seed)
    s, du = env.image_size, env.action_dim
    frames = np.empty((episodes, steps + 1, s, s, 3), np.uint8)
    actions = np.empty((episodes, steps, du), np.float32)
    states = np.empty((episodes, steps + 1, len(env.state())))
    for n in bar(range(episodes), desc="demonstrations", progress=progress):
        start = env.demo_start(rng)
        frames[n, 0] = env.set_state(np.concatenate([start, np.zeros(len(env.state()) - len(start))]))
        states[n, 0] = env.state()
        policy.reset()
        for t in range(steps):
            u = policy(states[n, t]) + noise_std * rng.normal(size=du)
            actions[n, t] = np.clip(u, env.action_low, env.action_high)
            frames[n, t + 1] = env.step(actions[n, t])
            states[n, t + 1] = env.state()
    return Episodes(
        frames,
        actions,
        states,
        env.dt,
        env.name,
        seed,
        demonstration=np.ones(episodes, bool),
        env_revision=env.revision,
    )
