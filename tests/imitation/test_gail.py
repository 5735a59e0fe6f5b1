import numpy as np
import pytest
import torch

from newtonian_vae.imitation.gail import Discriminator, GAILConfig, train_discriminator, train_gail


def test_discriminator_separates_expert_pairs_and_rewards_them():
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    expert = torch.as_tensor(rng.normal(0.5, 0.2, (400, 6)), dtype=torch.float32)
    policy = torch.as_tensor(rng.normal(-0.5, 0.2, (400, 6)), dtype=torch.float32)
    disc = Discriminator(4, 2, 32)
    opt = torch.optim.Adam(disc.parameters(), lr=1e-2)
    m = train_discriminator(disc, opt, expert[:, :4], expert[:, 4:], policy[:, :4], policy[:, 4:], 200, 128, rng)
    assert m["disc_accuracy"] > 0.95
    r_expert = disc.reward(expert[:, :4].numpy(), expert[:, 4:].numpy())
    r_policy = disc.reward(policy[:, :4].numpy(), policy[:, 4:].numpy())
    assert (r_expert > 0).all() and r_expert.mean() > 10 * r_policy.mean()
    # -log(1 - D) = softplus(logit)
    logit = disc(expert[:1, :4], expert[:1, 4:]).detach()
    assert np.isclose(r_expert[0], -np.log(1 - torch.sigmoid(logit).item()), rtol=1e-4)


def test_gail_trains_a_policy_on_a_tiny_budget():
    rng = np.random.default_rng(1)
    s, a = rng.normal(size=(50, 4)), np.clip(rng.normal(size=(50, 2)), -1, 1)
    cfg = GAILConfig(
        episodes=4, horizon=16, envs=2, n_steps=16, batch_size=16, n_epochs=1, disc_updates=2, disc_batch=32
    )
    policy, log = train_gail(s, a, cfg, progress=False)
    assert log["timesteps"] >= cfg.timesteps and len(log["history"]) >= 2
    u = policy(np.zeros(4))
    assert u.shape == (2,) and np.abs(u).max() <= 1


#: The toy's expert: the same action whatever the state.
_EXPERT_ACTION = np.array([0.6, -0.4], np.float32)


def _toy_env():
    import gymnasium as gym

    class ConstantExpert(gym.Env):
        """States drawn at random each step; the task reward in ``info`` (logged by GAIL, never learned
        from) is minus the mean distance of the episode's actions from the expert's."""

        metadata = {"render_modes": []}

        def __init__(self, horizon: int):
            self.horizon = horizon
            self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
            self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self._t, self._distance = 0, 0.0
            return self._state(), {}

        def _state(self):
            return self.np_random.uniform(-1, 1, 4).astype(np.float32)

        def step(self, action):
            self._t += 1
            self._distance += float(np.linalg.norm(np.clip(action, -1, 1) - _EXPERT_ACTION))
            return self._state(), 0.0, False, self._t >= self.horizon, {"task_reward": -self._distance / self._t}

    return ConstantExpert


@pytest.mark.slow
def test_gail_moves_the_policy_towards_a_constant_expert(monkeypatch):
    """On a toy task (the expert acts (0.6, -0.4) in every state) GAIL's policy, which starts at
    mean action 0 (distance 0.72), ends closer to the expert: its sampled actions' mean distance
    (the logged task reward) falls by more than 0.25 over 20 rollouts and its mean action is within
    0.8 of the start's distance. (The reward the discriminator pays is no measure of progress: the
    discriminator learns as the policy does, and it rose and fell over these runs.)"""
    from newtonian_vae.imitation import gail

    monkeypatch.setattr(gail, "ProprioceptiveReacher", _toy_env())
    rng = np.random.default_rng(0)
    s = rng.uniform(-1, 1, (512, 4))
    a = _EXPERT_ACTION + rng.normal(0, 0.05, (512, 2))
    cfg = GAILConfig(
        episodes=320, horizon=16, envs=4, n_steps=64, batch_size=64, n_epochs=4, lr=1e-3, disc_updates=8, disc_batch=128
    )
    policy, log = train_gail(s, a, cfg, progress=False)
    first, last = log["history"][0]["task_reward"], log["history"][-1]["task_reward"]
    assert len(log["history"]) == 20 and last > first + 0.25, (first, last)
    u = np.stack([policy(x) for x in rng.uniform(-1, 1, (100, 4))])
    distance = np.linalg.norm(u - _EXPERT_ACTION, axis=1).mean()
    assert distance < 0.8 * np.linalg.norm(_EXPERT_ACTION), distance
