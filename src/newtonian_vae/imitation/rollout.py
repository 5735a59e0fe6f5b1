"""Rollouts of an imitation policy in the reacher, from pixels or from the true state, scored in
the true state with the task's ``sequential_reward`` (Appendix B)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.evaluate import encode_frame
from ..envs.reacher import BALL_POSITIONS, forward_kinematics
from ..envs.reacher_task import SPEED_TOLERANCE, demo_start, sequential_reward


@dataclass
class Rollout:
    """``states (T+1, 4)``, ``actions (T, 2)`` (as applied, noise included), ``latents (T+1, D)``
    (empty for state policies) and the reward."""

    states: np.ndarray
    actions: np.ndarray
    latents: np.ndarray
    reward: int


def starts(n: int, seed: int) -> np.ndarray:
    """``n`` start states drawn as the demonstrations' (``demo_start``, at rest)."""
    rng = np.random.default_rng(seed)
    return np.array([np.concatenate([demo_start(rng), np.zeros(2)]) for _ in range(n)])


def rollout(env, model, policy, start: np.ndarray, steps: int, noise_std: float, rng: np.random.Generator) -> Rollout:
    """Run ``policy`` for ``steps`` steps from ``start``; the action noise ``N(0, noise_std^2)`` is
    added to the policy's action before the environment clips it (as in the demonstrations)."""
    pixels = policy.observation == "latent"
    states, actions, latents = [], [], []
    if pixels:
        frame = env.set_state(start)
    else:
        env.place(start)
    for t in range(steps + 1):
        s = env.state()
        states.append(s)
        obs = s
        if pixels:
            obs = encode_frame(model, frame)
            latents.append(obs)
        if t == steps:
            break
        if t == 0:
            policy.reset(obs)
        u = np.asarray(policy(obs), float)
        if noise_std > 0:
            u = u + noise_std * rng.normal(size=u.shape)
        u = np.clip(u, env.action_low, env.action_high)
        actions.append(u)
        if pixels:
            frame = env.step(u)
        else:
            env.advance(u)
    states = np.asarray(states)
    return Rollout(states, np.asarray(actions), np.asarray(latents), sequential_reward(states))


def evaluate(
    env, model, policy, start_states: np.ndarray, steps: int, noise_std: float, seed: int, progress=None
) -> list[Rollout]:
    """One rollout per start state; the noise of rollout ``i`` is drawn from ``(seed, i)``."""
    out = []
    for i, s in enumerate(start_states):
        out.append(rollout(env, model, policy, s, steps, noise_std, np.random.default_rng([seed, i])))
        if progress is not None:
            progress(1)
    return out


def mean_ci95(rewards) -> tuple[float, float]:
    """Mean and the half-width of its normal 95% confidence interval."""
    r = np.asarray(rewards, float)
    if len(r) < 2:
        return float(r.mean()), 0.0
    return float(r.mean()), float(1.96 * r.std(ddof=1) / np.sqrt(len(r)))


def per_ball(rollouts: list[Rollout], balls: np.ndarray = BALL_POSITIONS) -> list[dict]:
    """For each ball: the share of rollouts that scored it, and the closest the finger came to it
    while the joints were slower than the reward's speed bound (median over rollouts, metres)."""
    rows = []
    for b, ball in enumerate(balls):
        closest = []
        for r in rollouts:
            slow = np.linalg.norm(r.states[:, 2:4], axis=-1) < SPEED_TOLERANCE
            d = np.linalg.norm(forward_kinematics(r.states[:, :2]) - ball, axis=-1)
            closest.append(float(d[slow].min()) if slow.any() else float("inf"))
        rows.append(
            {
                "ball": b,
                "reached_share": float(np.mean([r.reward > b for r in rollouts])),
                "median_closest_slow_distance": float(np.median(closest)),
            }
        )
    return rows
