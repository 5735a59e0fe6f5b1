import numpy as np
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
    cfg = GAILConfig(episodes=4, horizon=16, envs=2, n_steps=16, batch_size=16, n_epochs=1, disc_updates=2,
                     disc_batch=32)  # fmt: skip
    policy, log = train_gail(s, a, cfg, progress=False)
    assert log["timesteps"] >= cfg.timesteps and len(log["history"]) >= 2
    u = policy(np.zeros(4))
    assert u.shape == (2,) and np.abs(u).max() <= 1
