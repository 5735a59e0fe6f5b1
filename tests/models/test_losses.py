"""The E2C and Full-NewtonianVAE losses against a hand computation on a tiny case, and ``imagine``
against the transition the loss trains."""

import pytest
import torch
from torch.distributions import MultivariateNormal, Normal, kl_divergence

from newtonian_vae.models import build_model
from newtonian_vae.models.base import Batch
from newtonian_vae.train.config import RunConfig


def _model(name: str, **section):
    from dataclasses import replace

    torch.manual_seed(0)
    cfg = RunConfig(data="x", env="point_mass", dt=0.5, action_dim=2, image_size=64, model=name)
    key = "e2c" if name == "e2c" else "newtonian"
    cfg = replace(cfg, **{key: replace(getattr(cfg, key), **section)})
    return build_model(cfg)


def _batch(bsz=2, length=5):
    g = torch.Generator().manual_seed(1)
    return Batch(
        torch.randint(0, 256, (bsz, length, 64, 64, 3), dtype=torch.uint8, generator=g),
        torch.rand(bsz, length - 1, 2, generator=g) * 2 - 1,
    )


def _log_p(model, z, image):
    """log p(I | z) of one frame, written out: a Gaussian per pixel with the decoder's std."""
    return Normal(model.decode(z[None])[0], model.codec.decoder_std).log_prob(image).sum()


@pytest.mark.parametrize("horizon", [1, 2])
def test_e2c_loss_matches_a_hand_computation(horizon):
    model = _model("e2c", latent_per_action=1, horizon=horizon)
    batch, w = _batch(), 0.7
    torch.manual_seed(5)
    loss, _ = model.loss(batch, w)
    torch.manual_seed(5)
    with torch.no_grad():
        mean, std, images = model.encode_windows(batch.frames)
        z = mean + std * torch.randn_like(mean)
        bsz, length, d = mean.shape
        n, sw = length - horizon, model.config.transition_std
        recon_t = sum(_log_p(model, z[b, t], images[b, t]) for b in range(bsz) for t in range(length)) / (bsz * length)
        prior = sum(
            kl_divergence(Normal(mean[b, t], std[b, t]), Normal(0.0, 1.0)).sum()
            for b in range(bsz)
            for t in range(length)
        ) / (bsz * length)
        z_cur = z[:, :n].reshape(-1, d).clone()
        m_hat = mean[:, :n].reshape(-1, d).clone()
        cov = [torch.diag(s**2) for s in std[:, :n].reshape(-1, d)]
        recon_next = kl_trans = 0.0
        for k in range(horizon):
            noise = torch.randn_like(z_cur)
            for i in range(bsz * n):
                b, t = divmod(i, n)
                a_m, b_m, c_v = (o[0] for o in model.transition(z_cur[i][None]))
                u = batch.actions[b, t + k]
                m_hat[i] = a_m @ m_hat[i] + b_m @ u + c_v
                cov[i] = a_m @ cov[i] @ a_m.T + sw**2 * torch.eye(d)
                z_cur[i] = a_m @ z_cur[i] + b_m @ u + c_v + sw * noise[i]
                recon_next = recon_next + _log_p(model, z_cur[i], images[b, t + 1 + k])
                q_next = MultivariateNormal(mean[b, t + 1 + k], torch.diag(std[b, t + 1 + k] ** 2))
                kl_trans = kl_trans + kl_divergence(MultivariateNormal(m_hat[i], cov[i]), q_next)
        recon_next, kl_trans = recon_next / (bsz * n * horizon), kl_trans / (bsz * n * horizon)
        expected = -(recon_t + recon_next) + w * (prior + model.config.transition_kl * kl_trans)
    assert loss.item() == pytest.approx(expected.item(), rel=1e-4)


def test_full_newtonian_loss_matches_a_hand_computation():
    model = _model("full-newtonian", horizon=2)
    batch, w = _batch(), 0.4
    torch.manual_seed(7)
    loss, _ = model.loss(batch, w)
    torch.manual_seed(7)
    with torch.no_grad():
        c = model.config
        mean, std, images = model.encode_windows(batch.frames)
        x = mean + std * torch.randn_like(mean)
        bsz, length, d = mean.shape
        n = length - 1 - c.horizon  # predictions from t = 1 .. length - 1 - horizon
        x_cur = x[:, 1 : 1 + n].clone()
        v = (x[:, 1 : 1 + n] - x[:, :n]) / c.dt
        recon = kl = 0.0
        for k in range(c.horizon):
            noise = torch.randn(bsz, n, d)
            x_new, v_new = torch.empty_like(x_cur), torch.empty_like(v)
            for b in range(bsz):
                for j in range(n):
                    t = 1 + j
                    u = batch.actions[b, t + k]
                    a_m, b_m, c_m = model.transition.matrices(x_cur[b, j][None], v[b, j][None], u[None])
                    v_next = v[b, j] + c.dt * (a_m[0] @ x_cur[b, j] + b_m[0] @ v[b, j] + c_m[0] @ u)
                    mp = x_cur[b, j] + c.dt * v_next  # eq. (nvae_trans), full matrices
                    x_new[b, j] = mp + c.transition_std * noise[b, j]
                    v_new[b, j] = (x_new[b, j] - x_cur[b, j]) / c.dt
                    recon = recon + _log_p(model, x_new[b, j], images[b, t + 1 + k])
                    q = Normal(mean[b, t + 1 + k], std[b, t + 1 + k])
                    kl = kl + kl_divergence(q, Normal(mp, c.transition_std)).sum()
            x_cur, v = x_new, v_new
        count = bsz * n * c.horizon
        expected = -recon / count + w * kl / count
    assert loss.item() == pytest.approx(expected.item(), rel=1e-4)


@pytest.mark.parametrize("name", ["newtonian", "full-newtonian", "fixed-newtonian", "e2c"])
def test_imagine_is_the_transition_the_loss_trains(name, monkeypatch):
    model = _model(name)
    batch = _batch()
    calls = []
    if name == "e2c":
        inner = model.transition.forward

        def record(z):
            out = inner(z)
            calls.append((z.detach(), out))
            return out

        monkeypatch.setattr(model.transition, "forward", record)
    else:
        inner = model.transition.forward

        def record(x, v, u, dt):
            out = inner(x, v, u, dt)
            calls.append((x.detach(), v.detach(), u.detach(), out[0].detach()))
            return out

        monkeypatch.setattr(model.transition, "forward", record)
    model.loss(batch, 1.0)
    monkeypatch.undo()
    with torch.no_grad():
        if name == "e2c":
            z, (a, b, c) = calls[0]
            n = batch.frames.shape[1] - model.config.horizon
            u = batch.actions[:, :n].flatten(0, 1)
            mean = (a @ z[..., None])[..., 0] + (b @ u[..., None])[..., 0] + c
            assert torch.allclose(model.imagine(z, z, u[:, None])[:, 0], mean, atol=1e-5)
        else:
            for x, v, u, mp in calls:
                flat = lambda t: t.flatten(0, -2)  # noqa: E731
                pred = model.imagine(flat(x - model.config.dt * v), flat(x), flat(u)[:, None])[:, 0]
                assert torch.allclose(pred, flat(mp), atol=1e-5)


def test_full_newtonian_starts_with_the_diagonal_models_action_scale():
    diag, full = _model("newtonian"), _model("full-newtonian")
    x = v = torch.zeros(1, 2)
    u = torch.zeros(1, 2)
    c_diag = diag.transition.matrices(x, v, u)[2][0]
    c_full = full.transition.matrices(x, v, u)[2][0]
    dt2, gain = diag.config.dt**2, diag.config.action_gain_init
    assert torch.allclose(dt2 * c_diag, torch.full((2,), gain), atol=0.15)  # the initial net's spread
    assert torch.allclose(dt2 * torch.diagonal(c_full), torch.full((2,), gain), atol=0.15)
    assert (dt2 * (c_full - torch.diag(torch.diagonal(c_full)))).abs().max() < 0.1
