"""Random-action rollouts recorded as :class:`Episodes`."""

from __future__ import annotations

import numpy as np

from ..envs import Env
from ..progress import bar as progress_bar
from .episodes import Episodes


def random_rollouts(
    env: Env, episodes: int, steps: int, seed: int, progress: bool = True, hold: int = 1, limit_margin: float = 0.0
) -> Episodes:
    """``episodes`` rollouts of ``steps`` uniform random actions in the action bounds, each
    drawn action applied for ``hold`` consecutive steps (``1``: a new action every step).

    With ``limit_margin > 0``, a coordinate within that distance of a bound of
    :attr:`Env.position_range` gets its action's magnitude pointed away from the bound
    (action ``i`` moves coordinate ``i`` its own way in every environment here), so the
    rollouts spend less time pressed against joint limits; the applied action is recorded.
    Each episode starts at a random state; frame ``t + 1`` is rendered after action ``t``.
    """
    if hold < 1:
        raise ValueError(f"hold must be at least 1, got {hold}")
    if limit_margin < 0:
        raise ValueError(f"limit_margin must not be negative, got {limit_margin}")
    rng = np.random.default_rng(seed)
    s = env.image_size
    frames = np.empty((episodes, steps + 1, s, s, 3), np.uint8)
    blocks = -(-steps // hold)
    drawn = rng.uniform(env.action_low, env.action_high, size=(episodes, blocks, env.action_dim))
    actions = np.repeat(drawn, hold, axis=1)[:, :steps].astype(np.float32)
    k = min(env.action_dim, len(env.position_range[0]))
    low, high = (b[:k] for b in env.position_range)
    state0 = env.state()
    states = np.empty((episodes, steps + 1, len(state0)), np.float64)
    with progress_bar(total=episodes * steps, desc=f"collect {env.name}", unit="step", progress=progress) as bar:
        for n in range(episodes):
            frames[n, 0] = env.reset(rng)
            states[n, 0] = env.state()
            for t in range(steps):
                if limit_margin > 0:
                    q, u = env.position()[:k], actions[n, t, :k]
                    u[q < low + limit_margin] = np.abs(u[q < low + limit_margin])
                    u[q > high - limit_margin] = -np.abs(u[q > high - limit_margin])
                frames[n, t + 1] = env.step(actions[n, t])
                states[n, t + 1] = env.state()
            bar.update(steps)
    return Episodes(frames, actions, states, env.dt, env.name, seed, env_revision=env.revision)
