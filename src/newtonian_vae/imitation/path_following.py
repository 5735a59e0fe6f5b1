"""Path following from pixels with a DMP in the latent space (paper, section 6.3, Fig. 7).

Two demonstrations: ``visual``, an episode of the robot moving along the path once (the
scripted demonstrator of ``data.paths``, or a recorded episode), encoded frame by frame; and
``latent``, the path drawn directly in the first two latent coordinates (the paper's). A DMP
is fitted to the latent trajectory and run in closed loop from a start (the demonstration's,
or one shifted by a given distance in the path's plane), and the robot's true path is scored
against the demonstrated one.

Scores, in the true state: ``rms_m``, the RMS distance between the executed and demonstrated
positions at the same step after the best delay of the executed path (0 to ``extra`` steps:
the rollout runs ``extra`` steps past the demonstration's length), and ``final_error_m``, the
distance between the rollout's last position and the demonstration's. For the latent
demonstration the demonstrated positions are the true-space image of the drawn path: each
drawn latent is mapped to a configuration by an affine fit, in the two drawn coordinates, to the 9
nearest points of a grid of rendered configurations in the path's plane, encoded
(:class:`LatentToTrue`).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..control.evaluate import encode_frame, encode_frames
from ..data.paths import default_start, path_demonstration, path_settings, reference_path, unit_path
from ..eval.dmp_plots import frame_strip, path_figure
from ..eval.plots import seed_text
from .demos import latent_frame
from .dmp import DMPConfig, DMPPolicy, LatentDMP


@dataclass
class PathConfig:
    demo: str = "visual"
    path: str = "g"
    #: Steps of the demonstration (the paper: 100).
    steps: int = 100
    start_offsets: list[float] = field(default_factory=lambda: [0.0, 0.05])
    rollouts: int = 10
    #: Steps run past the demonstration's length, as a fraction of it (the delay allowed in ``rms_m``).
    extra: float = 0.2
    #: Side of the grid of rendered configurations that maps latents to true positions.
    grid: int = 21
    seed: int = 0
    dmp: DMPConfig = field(default_factory=DMPConfig)

    def __post_init__(self):
        if self.demo not in ("visual", "latent"):
            raise ValueError(f"--demo must be visual or latent, got {self.demo!r}")
        if self.rollouts < 1:
            raise ValueError(f"--rollouts must be at least 1, got {self.rollouts}")
        if not self.start_offsets or min(self.start_offsets) < 0:
            raise ValueError(f"--start-offsets must be distances >= 0, got {self.start_offsets}")
        if self.steps < 10:
            raise ValueError(f"--steps must be at least 10, got {self.steps}")
        if not 0 <= self.extra <= 1:
            raise ValueError(f"extra must be in [0, 1], got {self.extra}")


def path_error(executed: np.ndarray, demo: np.ndarray, env) -> dict:
    """``rms_m`` after the best delay of ``executed (T_e+1, d)`` against ``demo (T+1, d)``, the RMS
    at no delay (``rms_m_no_delay``, step ``t`` against step ``t``) and the final-point error; ``T_e >= T``."""
    n = len(demo)
    rms = [
        float(np.sqrt(np.mean(env.goal_distance(executed[lag : lag + n], demo) ** 2)))
        for lag in range(len(executed) - n + 1)
    ]
    lag = int(np.argmin(rms))  # the first of equal minima, as before
    return {
        "rms_m": rms[lag],
        "lag_steps": lag,
        "rms_m_no_delay": rms[0],
        "final_error_m": float(env.goal_distance(executed[-1], demo[-1])),
    }


def rollout(model, env, policy: DMPPolicy, start: np.ndarray, steps: int, keep_frames: bool = False) -> dict:
    """The DMP from pixels for ``steps`` steps from rest at configuration ``start``."""
    d = len(env.position_names)
    frame = env.set_state(np.concatenate([start, np.zeros(len(env.state()) - d)]))
    x = encode_frame(model, frame)
    policy.reset(x)
    positions, latents, frames, actions = [env.position()], [x], [frame] if keep_frames else [], []
    for _ in range(steps):
        u = policy(x)
        frame = env.step(u)
        x = encode_frame(model, frame)
        positions.append(env.position())
        latents.append(x)
        actions.append(u)
        if keep_frames:
            frames.append(frame)
    return {
        "positions": np.asarray(positions),
        "latents": np.asarray(latents),
        "actions": np.asarray(actions),
        "frames": np.asarray(frames),
    }


class LatentToTrue:
    """Configurations from latents: an affine map fitted by least squares to the ``k`` grid points
    nearest in latent space, over a grid of rendered configurations in the path's plane (the
    other coordinates at ``base``)."""

    def __init__(self, model, env, base: np.ndarray, dims, n: int, scale: np.ndarray, k: int = 9, latent_dims=(0, 1)):
        low, high = env.position_range
        axes = np.meshgrid(*[np.linspace(low[i], high[i], n) for i in dims], indexing="ij")
        self.configs = np.repeat(np.asarray(base, float)[None], n ** len(dims), axis=0)
        for j, i in enumerate(dims):
            self.configs[:, i] = axes[j].ravel()
        frames = np.stack([env.render_position(c) for c in self.configs])
        self.latent_dims = list(latent_dims)
        latents = encode_frames(model, frames)
        # Only the drawn coordinates: the grid spans a 2-D sheet of the latent, and an affine fit in
        # all its coordinates is ill-conditioned off that sheet (Fetch: a 4-D latent).
        self.latents = latents[:, self.latent_dims]
        self.scale, self.k = np.asarray(scale, float)[self.latent_dims], k

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = []
        for xi in np.atleast_2d(x)[:, self.latent_dims]:
            dist = np.linalg.norm((self.latents - xi) / self.scale, axis=1)
            near = np.argsort(dist)[: self.k]
            design = np.concatenate([(self.latents[near] - xi) / self.scale, np.ones((len(near), 1))], 1)
            coef = np.linalg.lstsq(design, self.configs[near], rcond=None)[0]
            out.append(coef[-1])
        return np.asarray(out)


def offset_starts(env, base: np.ndarray, offsets, rollouts: int, seed: int) -> list[tuple[float, np.ndarray]]:
    """``(offset, start)`` per rollout: ``base`` moved by ``offset`` metres in the path's plane, in
    directions evenly spread around a circle from a seeded angle."""
    dims = path_settings(env.name)["dims"]
    low, high = env.position_range
    phase = np.random.default_rng(seed).uniform(0, 2 * np.pi)
    out = []
    for d in offsets:
        for r in range(rollouts):
            angle = phase + 2 * np.pi * r / rollouts
            start = np.asarray(base, float).copy()
            start[dims[0]] += d * np.cos(angle)
            start[dims[1]] += d * np.sin(angle)
            if np.any(start < low) or np.any(start > high):
                raise ValueError(
                    f"--start-offsets {d}: a start {np.round(start[list(dims)], 3).tolist()} lies outside the "
                    f"workspace {np.round(low[list(dims)], 3).tolist()} .. {np.round(high[list(dims)], 3).tolist()}"
                )
            out.append((float(d), start))
    return out


def check_demo_episode(episodes, env_name: str, source: str) -> None:
    if episodes.env != env_name:
        raise ValueError(f"{source}: an episode of {episodes.env}, but the run is on {env_name}")
    if episodes.frames.shape[1] < 10:
        raise ValueError(f"{source}: {episodes.frames.shape[1]} frames; a path needs at least 10")


def run_path_following(
    model,
    env,
    latent_stats: dict,
    cfg: PathConfig,
    out: Path,
    demo_episodes=None,
    log=print,
    name: str | None = None,
    seeds: str | None = None,
) -> dict:
    """Fit the DMP to the demonstration, run every rollout, score them and draw Fig. 7; ``name``
    (e.g. "newtonian on point_mass") titles the figures."""
    t_start = time.time()
    torch.set_num_threads(1)
    name = name or f"{type(model).__name__} on {env.name}"
    seeds = ", ".join(s for s in (seeds, seed_text(dmp=cfg.seed)) if s)  # the run's, then the rollouts' starts
    dims = path_settings(env.name)["dims"]
    center, scale = latent_frame(latent_stats)
    base = default_start(env, cfg.path, cfg.steps)
    demo_info: dict = {"kind": cfg.demo, "path": cfg.path}
    if cfg.demo == "visual":
        if demo_episodes is None:
            demo_episodes = path_demonstration(env, cfg.path, cfg.steps, base, cfg.seed)
            ref = reference_path(env, cfg.path, cfg.steps, base)
            track = env.goal_distance(demo_episodes.states[0, :, : len(env.position_names)], ref)
            demo_info["scripted_tracking_error_m"] = {"max": float(track.max()), "mean": float(track.mean())}
        check_demo_episode(demo_episodes, env.name, "demonstration")
        frames = demo_episodes.frames[0]
        demo_true = demo_episodes.states[0, :, : len(env.position_names)]
        base = demo_true[0].copy()
        demo_latent = encode_frames(model, frames)
    else:
        x_start = encode_frame(model, env.render_position(base))
        low, high = env.position_range
        unit = unit_path(cfg.path, cfg.steps)
        radius = path_settings(env.name)["radius"]
        demo_latent = np.repeat(x_start[None], cfg.steps + 1, axis=0)
        for k in range(2):  # the first two latent coordinates, at the path's size relative to the workspace
            relative = radius / ((high[dims[k]] - low[dims[k]]) / 2)
            demo_latent[:, k] = x_start[k] + relative * scale[k] * (unit[:, k] - unit[0, k])
        t0 = time.time()
        to_true = LatentToTrue(model, env, base, dims, cfg.grid, scale)
        demo_true = to_true(demo_latent)
        demo_info["latent_to_true_seconds"] = time.time() - t0
        demo_info["drawn_start_to_true_m"] = float(env.goal_distance(demo_true[0], base))
    dmp = LatentDMP(demo_latent, env.dt, cfg.dmp)
    demo_info["dmp_open_loop_max_latent_error"] = float(
        np.max(np.linalg.norm((dmp.open_loop() - demo_latent) / scale, axis=1))
    )
    policy = DMPPolicy(dmp, model, env.action_low, env.action_high)
    total = cfg.steps + int(round(cfg.extra * cfg.steps))
    rows, executed = [], []
    for i, (offset, start) in enumerate(offset_starts(env, base, cfg.start_offsets, cfg.rollouts, cfg.seed)):
        r = rollout(model, env, policy, start, total, keep_frames=(i == 0))
        score = path_error(r["positions"], demo_true, env)
        rows.append(
            {
                "demo": cfg.demo,
                "start_offset": offset,
                "start": start.tolist(),
                **score,
                "saturated_share": float(np.mean(np.abs(r["actions"]) >= 0.999)),
            }
        )
        executed.append(r)
        log(
            f"{cfg.demo} offset {offset:.3f} m rollout {i % cfg.rollouts}: rms {100 * score['rms_m']:.2f} cm, "
            f"final {100 * score['final_error_m']:.2f} cm (delay {score['lag_steps']} steps)"
        )
    summary = []
    for offset in cfg.start_offsets:
        sel = [r for r in rows if r["start_offset"] == offset]
        rms = np.array([r["rms_m"] for r in sel])
        fin = np.array([r["final_error_m"] for r in sel])
        summary.append(
            {
                "demo": cfg.demo,
                "start_offset": float(offset),
                "rollouts": len(sel),
                "rms_m_mean": float(rms.mean()),
                "rms_m_max": float(rms.max()),
                "rms_m_no_delay_mean": float(np.mean([r["rms_m_no_delay"] for r in sel])),
                "lag_steps": {str(k): v for k, v in sorted(Counter(r["lag_steps"] for r in sel).items())},
                "final_error_m_mean": float(fin.mean()),
                "final_error_m_max": float(fin.max()),
            }
        )
    out.mkdir(parents=True, exist_ok=True)
    figures = [
        path_figure(
            out / f"dmp_{cfg.demo}_paths.png", env, demo_latent, demo_true, executed, rows, dims, name, seeds=seeds
        ),
        frame_strip(out / f"dmp_{cfg.demo}_frames.png", executed[0]["frames"], env.dt, name=name, seeds=seeds),
    ]
    return {
        "env": env.name,
        "rollouts": rows,
        "summary": summary,
        "demonstration": demo_info,
        "settings": {
            "steps": cfg.steps,
            "rollout_steps": total,
            "dt": env.dt,
            "path": cfg.path,
            "dmp": {k: v for k, v in cfg.dmp.__dict__.items()},
            "seed": cfg.seed,
        },
        "figures": [str(f) for f in figures],
        "seconds": time.time() - t_start,
    }
