"""GAIL (Ho and Ermon, 2016) from proprioception: the paper's third column of Table 1.

The generator is Stable-Baselines3's PPO on :class:`~newtonian_vae.envs.gym_reacher.ProprioceptiveReacher`
(true joint angles and speeds, no pixels); the discriminator ``D(s, a)`` is an MLP trained with
binary cross-entropy to tell the demonstrations' state-action pairs (label 1) from the policy's
(label 0) after every rollout. The generator's reward is ``-log(1 - D(s, a))`` (the GAIL paper's
``-log D`` with the labels swapped), computed by the current discriminator as the rollout is
collected; the task reward is logged, never learned from.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ..envs.gym_reacher import ProprioceptiveReacher
from ..progress import bar as progress_bar

#: Fixed input scaling of the discriminator: angles in radians, speeds in rad/s.
_STATE_SCALE = np.array([np.pi, np.pi, 3.0, 3.0], np.float32)


@dataclass
class GAILConfig:
    #: Generator episodes (the paper: 5,000), each ``horizon`` steps.
    episodes: int = 5000
    horizon: int = 120
    #: PPO: parallel environments, steps per environment per rollout, minibatch, epochs, rate.
    envs: int = 4
    n_steps: int = 512
    batch_size: int = 256
    n_epochs: int = 10
    lr: float = 3e-4
    gamma: float = 0.99
    #: Discriminator: hidden units (two layers), Adam rate, minibatch updates per rollout. With
    #: fewer, slower updates it stayed near chance and the generator never approached a ball
    #: (measured: docs/imitation.md, "Order of work, for the record").
    disc_hidden: int = 64
    disc_lr: float = 1e-3
    disc_updates: int = 32
    disc_batch: int = 512
    seed: int = 0

    def __post_init__(self):
        for name in ("episodes", "horizon", "envs", "n_steps", "batch_size", "n_epochs", "disc_updates", "disc_batch"):
            if getattr(self, name) < 1:
                raise ValueError(f"gail.{name} must be at least 1, got {getattr(self, name)}")

    @property
    def timesteps(self) -> int:
        return self.episodes * self.horizon


class Discriminator(nn.Module):
    """``logit D(s, a)``; ``D`` is the probability that ``(s, a)`` comes from the demonstrations."""

    def __init__(self, state_dim: int = 4, action_dim: int = 2, hidden: int = 64):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(state_dim + action_dim, hidden),
            nn.Tanh(),
            nn.Linear(hidden, hidden),
            nn.Tanh(),
            nn.Linear(hidden, 1),
        )
        self.register_buffer("scale", torch.as_tensor(np.concatenate([_STATE_SCALE, np.ones(action_dim, np.float32)])))

    def forward(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([s, a], -1) / self.scale).squeeze(-1)

    @torch.no_grad()
    def reward(self, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``-log(1 - D(s, a)) = softplus(logit)``: high where the pair looks demonstrated."""
        logit = self(torch.as_tensor(s, dtype=torch.float32), torch.as_tensor(a, dtype=torch.float32))
        return F.softplus(logit).numpy()

    def loss(self, expert_s, expert_a, policy_s, policy_a) -> tuple[torch.Tensor, dict]:
        le, lp = self(expert_s, expert_a), self(policy_s, policy_a)
        loss = F.binary_cross_entropy_with_logits(le, torch.ones_like(le)) + F.binary_cross_entropy_with_logits(
            lp, torch.zeros_like(lp)
        )
        acc = 0.5 * ((le > 0).float().mean() + (lp < 0).float().mean())
        return loss, {"disc_loss": float(loss.detach()), "disc_accuracy": float(acc)}


def train_discriminator(
    disc: Discriminator, opt, expert_s, expert_a, policy_s, policy_a, updates: int, batch: int, rng: np.random.Generator
) -> dict:
    """``updates`` minibatch steps on balanced expert/policy samples; returns the last metrics."""
    metrics = {}
    for _ in range(updates):
        ie = rng.integers(len(expert_s), size=batch)
        ip = rng.integers(len(policy_s), size=batch)
        opt.zero_grad()
        loss, metrics = disc.loss(expert_s[ie], expert_a[ie], policy_s[ip], policy_a[ip])
        loss.backward()
        opt.step()
    return metrics


def _vec_env(cfg: GAILConfig, disc: Discriminator):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper

    class DiscriminatorReward(VecEnvWrapper):
        """Replaces the task reward by the discriminator's; keeps the task reward in ``info``."""

        def reset(self):
            self._obs = self.venv.reset()
            return self._obs

        def step_async(self, actions):
            self._actions = np.clip(actions, -1.0, 1.0)
            self.venv.step_async(actions)

        def step_wait(self):
            obs, task_reward, dones, infos = self.venv.step_wait()
            reward = disc.reward(self._obs, self._actions).astype(np.float32)
            self._obs = obs
            return obs, reward, dones, infos

    venv = DummyVecEnv([lambda: ProprioceptiveReacher(cfg.horizon) for _ in range(cfg.envs)])
    venv.seed(cfg.seed)
    return DiscriminatorReward(venv)


def train_gail(
    expert_states: np.ndarray, expert_actions: np.ndarray, cfg: GAILConfig, progress: bool = True, log=print
) -> tuple[GAILPolicy, dict]:
    """Train GAIL on expert pairs ``states (M, 4)``, ``actions (M, 2)``; returns the policy and a
    log with the task reward of the generator's episodes over training."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    disc = Discriminator(expert_states.shape[1], expert_actions.shape[1], cfg.disc_hidden)
    disc_opt = torch.optim.Adam(disc.parameters(), lr=cfg.disc_lr)
    es = torch.as_tensor(expert_states, dtype=torch.float32)
    ea = torch.as_tensor(np.clip(expert_actions, -1, 1), dtype=torch.float32)
    venv = _vec_env(cfg, disc)
    ppo = PPO(
        "MlpPolicy",
        venv,
        learning_rate=cfg.lr,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        gamma=cfg.gamma,
        seed=cfg.seed,
        device="cpu",
        verbose=0,
    )
    history: list[dict] = []
    bar = progress_bar(total=cfg.timesteps, desc="GAIL", unit="step", progress=progress)

    class Alternate(BaseCallback):
        """After each PPO rollout: update the discriminator on it; log the task reward."""

        def __init__(self):
            super().__init__()
            self.task_rewards: list[float] = []
            self.last = 0

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if done:
                    self.task_rewards.append(float(info["task_reward"]))
            bar.update(self.num_timesteps - self.last)
            self.last = self.num_timesteps
            return True

        def _on_rollout_end(self) -> None:
            buf = self.model.rollout_buffer
            ps = torch.as_tensor(buf.observations.reshape(-1, buf.observations.shape[-1]), dtype=torch.float32)
            pa = torch.as_tensor(np.clip(buf.actions.reshape(-1, buf.actions.shape[-1]), -1, 1), dtype=torch.float32)
            m = train_discriminator(disc, disc_opt, es, ea, ps, pa, cfg.disc_updates, cfg.disc_batch, rng)
            recent = self.task_rewards[-100:]
            row = {
                "timesteps": int(self.num_timesteps),
                "episodes": len(self.task_rewards),
                "task_reward": float(np.mean(recent)) if recent else 0.0,
                **m,
            }
            history.append(row)
            bar.set_postfix(task=f"{row['task_reward']:.2f}", disc=f"{m['disc_accuracy']:.2f}")

    t0 = time.time()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        ppo.learn(total_timesteps=cfg.timesteps, callback=Alternate())
    finally:
        torch.set_num_threads(threads)
        bar.close()
        venv.close()
    seconds = time.time() - t0
    return GAILPolicy(ppo), {"history": history, "seconds": seconds, "timesteps": int(ppo.num_timesteps)}


class GAILPolicy:
    """The generator's mean action from the true state."""

    observation = "state"

    def __init__(self, ppo):
        self.ppo = ppo

    def reset(self, obs) -> None:
        pass

    def __call__(self, s: np.ndarray) -> np.ndarray:
        a, _ = self.ppo.predict(np.asarray(s, np.float32), deterministic=True)
        return np.clip(np.asarray(a, float), -1.0, 1.0)
