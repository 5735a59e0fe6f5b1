"""Reference paths and a scripted demonstrator that drives an environment along one.

A visual demonstration of a path (paper, section 6.3, Fig. 7) is an episode whose frames show
the robot moving along it once: :func:`path_demonstration` tracks a reference path with a
true-state controller and records frames, actions and states as :class:`Episodes`.
"""

from __future__ import annotations

import numpy as np

from ..envs import Env
from ..presets import profile
from .episodes import Episodes

#: Reference paths by name: each maps ``steps`` to ``(steps + 1, 2)`` points in a unit frame
#: (radius 1 around the origin), scaled and placed by :func:`reference_path`.
PATHS = ("g",)

#: Per environment: the coordinates a planar path lies in, its radius in metres, and the gains
#: ``(k_p, k_v)`` of the tracker ``u = k_p (p_ref_{t+1} - p_t) - k_v s_t`` (``s``: the state's
#: velocity part). Fetch: the exact inverse of its damped target integrator (``envs/fetch.py``:
#: ``s' = 0.6 s + 0.2 u`` per 0.1 s step) would be ``k_p = 50``, ``k_v = 3`` but saturates
#: the first action, so 60% of it is used. How closely each follows its reference: docs/dmp.md,
#: "What is built" (a bound checked in ``tests/data/test_paths.py``).
PATH_SETTINGS = {
    "point_mass": {"dims": (0, 1), "radius": 0.12, "gains": (30.0, 3.0)},
    "fetch": {"dims": (0, 1), "radius": 0.06, "gains": (30.0, 2.0)},
}


def _smooth_time(steps: int) -> np.ndarray:
    """Minimum-jerk timing ``10 s^3 - 15 s^4 + 6 s^5``: the path starts and ends at rest."""
    s = np.linspace(0.0, 1.0, steps + 1)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def unit_path(name: str, steps: int) -> np.ndarray:
    """``(steps + 1, 2)`` points of path ``name`` in the unit frame, timed to start and end at rest.

    ``g``: a 'G' seen from above, a 315-degree arc of radius 1 counter-clockwise from the upper
    right, then the bar inwards to 0.3 along the horizontal axis.
    """
    if name not in PATHS:
        raise ValueError(f"--path must be one of {', '.join(PATHS)}, got {name!r}")
    if steps < 10:
        raise ValueError(f"a path needs at least 10 steps, got {steps}")
    arc = np.linspace(np.pi / 4, 2 * np.pi, 400)
    pts = np.concatenate([np.stack([np.cos(arc), np.sin(arc)], 1), np.linspace([1.0, 0.0], [0.3, 0.0], 60)[1:]])
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    where = _smooth_time(steps) * length[-1]
    return np.stack([np.interp(where, length, pts[:, i]) for i in range(2)], 1)


def path_settings(env_name: str) -> dict:
    """:data:`PATH_SETTINGS` of ``env_name`` (a stock-arm variant takes its environment's)."""
    if profile(env_name) not in PATH_SETTINGS:
        raise ValueError(f"no path settings for environment {env_name!r}; they exist for: {', '.join(PATH_SETTINGS)}")
    return PATH_SETTINGS[profile(env_name)]


def reference_path(env: Env, name: str, steps: int, start: np.ndarray) -> np.ndarray:
    """Configurations ``(steps + 1, len(position_names))`` of path ``name`` beginning at ``start``:
    the planar shape in the environment's path coordinates, the other coordinates held."""
    cfg = path_settings(env.name)
    unit = unit_path(name, steps)
    out = np.repeat(np.asarray(start, float)[None], steps + 1, axis=0)
    for k, dim in enumerate(cfg["dims"]):
        out[:, dim] = start[dim] + cfg["radius"] * (unit[:, k] - unit[0, k])
    return out


def default_start(env: Env, name: str, steps: int) -> np.ndarray:
    """A start from which the whole path lies in the middle of the workspace."""
    low, high = env.position_range
    centre = (low + high) / 2
    ref = reference_path(env, name, steps, centre)
    return centre - (ref.max(0) + ref.min(0)) / 2 + centre


def track(env: Env, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drive ``env`` from the rest at ``reference[0]`` along ``reference`` with the true-state
    tracker of :data:`PATH_SETTINGS`; returns frames ``(T+1, H, W, 3)``, actions ``(T, du)``
    and states ``(T+1, ds)``."""
    k_p, k_v = path_settings(env.name)["gains"]
    d = len(env.position_names)
    frame = env.set_state(np.concatenate([reference[0], np.zeros(len(env.state()) - d)]))
    frames, actions, states = [frame], [], [env.state()]
    for t in range(len(reference) - 1):
        s = env.state()
        p, vel = s[:d], s[d : d + env.action_dim]
        u = np.zeros(env.action_dim)
        k = min(d, env.action_dim)
        u[:k] = k_p * (reference[t + 1, :k] - p[:k]) - k_v * vel[:k]
        u = np.clip(u, env.action_low, env.action_high)
        frames.append(env.step(u))
        actions.append(u)
        states.append(env.state())
    return np.asarray(frames), np.asarray(actions, np.float32), np.asarray(states)


def path_demonstration(env: Env, name: str, steps: int, start: np.ndarray | None = None, seed: int = 0) -> Episodes:
    """One scripted episode along path ``name`` from ``start`` (default: :func:`default_start`)."""
    start = default_start(env, name, steps) if start is None else np.asarray(start, float)
    frames, actions, states = track(env, reference_path(env, name, steps, start))
    return Episodes(
        frames[None], actions[None], states[None], env.dt, env.name, seed, np.ones(1, bool), env_revision=env.revision
    )
