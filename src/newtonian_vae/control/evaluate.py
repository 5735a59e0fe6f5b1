"""Closed-loop control from pixels, scored in the true state."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from ..envs import Env
from ..models.base import LatentModel
from .cem import MPC, CEMConfig
from .pid import PID, PIDGains


@dataclass
class ControlConfig:
    """Settings of ``nvae control``."""

    episodes: int = 50
    #: Control steps per episode.
    steps: int = 50
    gains: PIDGains = field(default_factory=PIDGains)
    anti_windup: bool = True
    #: ``range``: error in units of the latent's training range (default); ``raw``: as the paper.
    units: str = "range"
    seed: int = 0
    #: ``pid`` (``gains`` apply) or ``mpc`` (CEM planning with ``cem``).
    controller: str = "pid"
    cem: CEMConfig = field(default_factory=CEMConfig)

    def __post_init__(self):
        if self.episodes < 1:
            raise ValueError(f"--episodes must be at least 1, got {self.episodes}")
        if self.steps < 1:
            raise ValueError(f"--steps must be at least 1, got {self.steps}")
        if self.controller not in ("pid", "mpc"):
            raise ValueError(f"controller must be pid or mpc, got {self.controller!r}")
        if self.units not in ("range", "raw"):
            raise ValueError(f"--units must be range or raw, got {self.units!r}")


def latent_half_range(stats: dict) -> np.ndarray:
    """Half the 1st-99th percentile range of the training posterior means, per axis."""
    return np.maximum((np.asarray(stats["high"]) - np.asarray(stats["low"])) / 2, 1e-8)


class OnAxes:
    """A controller acting on the coordinates ``signs * x[axes]`` of the latent."""

    def __init__(self, controller, axes, signs):
        self.controller, self.axes, self.signs = controller, list(axes), np.asarray(signs, float)

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, x: np.ndarray, x_goal: np.ndarray) -> np.ndarray:
        return self.controller(self.signs * x[self.axes], self.signs * x_goal[self.axes])


def encode_frame(model: LatentModel, frame: np.ndarray) -> np.ndarray:
    """Posterior mean ``x (D,)`` of one uint8 frame ``(H, W, 3)``."""
    return encode_frames(model, frame[None])[0]


def encode_frames(model: LatentModel, frames: np.ndarray) -> np.ndarray:
    """Posterior means ``x (N, D)`` of uint8 frames ``(N, H, W, 3)``, on the model's device."""
    device = next(model.parameters()).device
    x = model.encode_mean(torch.from_numpy(np.ascontiguousarray(frames)).to(device))
    return x.cpu().numpy().astype(np.float64)


def run_control(model: LatentModel, env: Env, cfg: ControlConfig, latent_stats: dict | None = None) -> dict:
    """See :func:`_run_control`. Runs on one thread: one frame and tiny MLPs per step gain
    nothing from more, and more threads contend with the training runs beside it."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _run_control(model, env, cfg, latent_stats)
    finally:
        torch.set_num_threads(threads)


def _run_control(model: LatentModel, env: Env, cfg: ControlConfig, latent_stats: dict | None) -> dict:
    """PID episodes from random starts to random goal images.

    Returns per-episode true start, goal, per-step true distance to the goal and latent
    trajectory, plus the success rate at ``env.success_threshold`` (final distance).
    """
    rng = np.random.default_rng(cfg.seed)
    if latent_stats is None:
        raise ValueError("control needs the latent statistics of the run's checkpoint")
    axes = latent_stats.get("axes", list(range(model.latent_dim)))
    signs = np.asarray(latent_stats.get("signs", [1] * len(axes)), float)
    half = latent_half_range(latent_stats)[axes]
    scale = half if cfg.units == "range" else np.ones(len(axes))
    if cfg.controller == "pid":
        pid = PID(cfg.gains, env.dt, env.action_low, env.action_high, cfg.anti_windup, scale)
        policy, label = OnAxes(pid, axes, signs), cfg.gains.label()
    else:
        policy = MPC(model, env.action_low, env.action_high, cfg.cem, axes, scale, seed=cfg.seed)
        label = "MPC"
    d = len(env.position_names)
    episodes, policy_seconds = [], 0.0
    for _ in range(cfg.episodes):
        start, goal = env.sample_position(rng), env.sample_position(rng)
        x_goal = encode_frame(model, env.render_position(goal))
        frame = env.set_state(np.concatenate([start, np.zeros(len(env.state()) - d)]))
        policy.reset()
        distances, latents, positions = [float(env.goal_distance(env.position(), goal))], [], [env.position()]
        for _ in range(cfg.steps):
            x = encode_frame(model, frame)
            latents.append(x)
            t0 = time.perf_counter()
            u = policy(x, x_goal)
            policy_seconds += time.perf_counter() - t0
            frame = env.step(u)
            positions.append(env.position())
            distances.append(float(env.goal_distance(env.position(), goal)))
        latents.append(encode_frame(model, frame))
        episodes.append(
            {
                "start": start.tolist(),
                "goal": goal.tolist(),
                "x_goal": x_goal.tolist(),
                "initial_distance": distances[0],
                "final_distance": distances[-1],
                "distances": distances,
                "latents": np.asarray(latents).tolist(),
                "positions": np.asarray(positions).tolist(),
                "task": env.task_precision(env.state(), goal),
            }
        )
    final = np.array([e["final_distance"] for e in episodes])
    task = None
    if episodes[0]["task"] is not None:
        task = {
            "mean_end_effector_error": float(np.mean([e["task"]["end_effector_error"] for e in episodes])),
            "reward_condition_share": float(np.mean([e["task"]["reward_condition"] for e in episodes])),
        }
    gains = {"K_p": cfg.gains.K_p, "K_i": cfg.gains.K_i, "K_d": cfg.gains.K_d} if cfg.controller == "pid" else None
    return {
        "controller": label,
        "gains": gains,
        "cem": cfg.cem.__dict__ if cfg.controller == "mpc" else None,
        "axes": list(axes),
        "signs": signs.astype(int).tolist(),
        "anti_windup": cfg.anti_windup,
        "units": cfg.units,
        "latent_scale": scale.tolist(),
        "seconds_per_step": policy_seconds / (cfg.episodes * cfg.steps),
        "steps": cfg.steps,
        "seed": cfg.seed,
        "threshold": env.success_threshold,
        "success_rate": float((final < env.success_threshold).mean()),
        "mean_final_distance": float(final.mean()),
        "median_final_distance": float(np.median(final)),
        "task_precision": task,
        "episodes": episodes,
    }
