"""Every model behind the one LatentModel interface (one parametrised test per property)."""

import numpy as np
import pytest
import torch

from newtonian_vae.models import MODELS, build_model
from newtonian_vae.models.base import Batch, LatentModel
from newtonian_vae.models.e2c import kl_full_to_diag
from newtonian_vae.train.config import RunConfig


def _model(name: str) -> LatentModel:
    torch.manual_seed(0)
    cfg = RunConfig(data="x", env="point_mass", dt=0.5, action_dim=2, image_size=64, model=name)
    return build_model(cfg)


def _batch(bsz=2, length=6):
    g = torch.Generator().manual_seed(0)
    return Batch(
        torch.randint(0, 256, (bsz, length, 64, 64, 3), dtype=torch.uint8, generator=g),
        torch.rand(bsz, length - 1, 2, generator=g) * 2 - 1,
    )


@pytest.mark.parametrize("name", MODELS)
def test_interface(name):
    model = _model(name)
    frames = _batch().frames[0]
    model.prepare(frames)
    mean, std = model.encode(frames)
    assert mean.shape == std.shape == (6, model.latent_dim) and (std > 0).all()
    assert model.decode(mean).shape == (6, 3, 64, 64)
    assert model.encode_mean(frames).shape == (6, model.latent_dim)
    assert model.latent_dim == (2 if model.designated_position else 4)
    assert isinstance(model.dynamics_summary(mean, torch.zeros(5, 2)), dict)
    assert name in model.describe() or type(model).__name__ in model.describe()


@pytest.mark.parametrize("name", MODELS)
def test_loss_and_gradients(name):
    model = _model(name)
    loss, metrics = model.loss(_batch(), kl_weight=0.3)
    assert torch.isfinite(loss) and np.isfinite(list(metrics.values())).all()
    assert {"loss", "recon", "kl", "kl_weight", "spread_0", "axis_corr"} <= set(metrics)
    loss.backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.encoder.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.decoder.parameters())
    if hasattr(model, "transition"):
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.transition.parameters())


@pytest.mark.parametrize("name", MODELS)
def test_imagine_for_models_with_dynamics(name):
    model = _model(name)
    x = torch.zeros(3, model.latent_dim)
    if name == "vae":
        with pytest.raises(NotImplementedError):
            model.imagine(x, x, torch.zeros(3, 4, 2))
    else:
        assert model.imagine(x, x, torch.rand(3, 4, 2)).shape == (3, 4, model.latent_dim)


def test_full_newtonian_has_full_unconstrained_matrices():
    model = _model("full-newtonian")
    a, b, c = model.transition.matrices(torch.zeros(5, 2), torch.zeros(5, 2), torch.zeros(5, 2))
    assert a.shape == b.shape == c.shape == (5, 2, 2)
    with torch.no_grad():
        model.transition.f[-1].bias.fill_(-3.0)
    _, b, c = model.transition.matrices(torch.zeros(1, 2), torch.zeros(1, 2), torch.zeros(1, 2))
    assert (c < 0).all() and (b < 0).all()  # no sign constraint: C can be negative


def test_e2c_transition_kl_matches_torch():
    torch.manual_seed(0)
    m1, m2 = torch.randn(4, 3), torch.randn(4, 3)
    a = torch.randn(4, 3, 3)
    cov = a @ a.transpose(-1, -2) + 0.1 * torch.eye(3)
    s2 = torch.rand(4, 3) + 0.2
    ref = torch.distributions.kl_divergence(
        torch.distributions.MultivariateNormal(m1, covariance_matrix=cov),
        torch.distributions.MultivariateNormal(m2, covariance_matrix=torch.diag_embed(s2**2)),
    )
    assert torch.allclose(kl_full_to_diag(m1, cov, m2, s2), ref, atol=1e-4)
