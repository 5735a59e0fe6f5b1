import math

import numpy as np
import pytest
import torch

from newtonian_vae.models.base import Batch
from newtonian_vae.models.codec import gaussian_kl
from newtonian_vae.models.nets import KeypointEncoder
from newtonian_vae.models.newtonian import NewtonianConfig, NewtonianVAE
from newtonian_vae.models.transition import Transition


def _set_constant_transition(tr: Transition, a: float, b: float, c: float) -> None:
    """Make f output the constants [a, log(-b), log(c)] whatever its input."""
    last = tr.f[-1]
    d = last.out_features // 3
    with torch.no_grad():
        for layer in tr.f:
            if isinstance(layer, torch.nn.Linear):
                layer.weight.zero_()
        last.bias.copy_(torch.tensor([a] * d + [math.log(-b)] * d + [math.log(c)] * d))


def test_transition_matches_the_double_integrator():
    """With A = 0, B -> 0 (its floor, -exp(-8)), C = 1: v' = v + dt u, x' = x + dt v'."""
    dt = 0.5
    tr = Transition(2)
    _set_constant_transition(tr, 0.0, -1e-12, 1.0)
    x, v = torch.zeros(1, 2), torch.zeros(1, 2)
    u = torch.tensor([[1.0, -0.5]])
    xs = []
    for _ in range(4):
        x, v = tr(x, v, u, dt)
        xs.append(x[0].clone())
    # Analytic sum: x_n = dt^2 u n(n+1)/2 for constant u from rest.
    for n, x_n in enumerate(xs, start=1):
        assert torch.allclose(x_n, dt**2 * u[0] * n * (n + 1) / 2, atol=1e-3)


def test_transition_with_friction_and_spring():
    dt, a, b, c = 0.1, -2.0, -0.5, 3.0
    tr = Transition(1)
    _set_constant_transition(tr, a, b, c)
    x, v, u = torch.tensor([[0.3]]), torch.tensor([[0.2]]), torch.tensor([[0.7]])
    x1, v1 = tr(x, v, u, dt)
    v_expected = 0.2 + dt * (a * 0.3 + b * 0.2 + c * 0.7)
    assert v1.item() == pytest.approx(v_expected, rel=1e-6)
    assert x1.item() == pytest.approx(0.3 + dt * v_expected, rel=1e-6)


def test_b_negative_c_positive_for_any_input():
    torch.manual_seed(0)
    tr = Transition(3)
    with torch.no_grad():
        for p in tr.parameters():
            p.mul_(20)
    x, v, u = (torch.randn(500, 3) * 10 for _ in range(3))
    a, b, c = tr.matrices(x, v, u)
    assert (b < 0).all() and (c > 0).all()
    assert a.shape == b.shape == c.shape == (500, 3)


def test_action_gain_floor_bounds_c_and_keeps_the_initial_gain():
    torch.manual_seed(0)
    model = NewtonianVAE(2, NewtonianConfig(dt=0.1, action_gain_init=1.0, action_gain_min=0.5))
    x, v, u = (torch.randn(200, 2) for _ in range(3))
    c = model.transition.matrices(x, v, u)[2]
    assert c.mean().item() == pytest.approx(100.0, rel=0.2)  # dt^2 C = 1 at the start
    with torch.no_grad():
        model.transition.f[-1].bias[4:] = -50.0  # drive log C down: C stays at the floor
    c = model.transition.matrices(x, v, u)[2]
    assert (c >= 50.0).all() and c.max().item() == pytest.approx(50.0, rel=1e-3)


def test_gaussian_kl_matches_torch_distributions():
    torch.manual_seed(0)
    mq, mp = torch.randn(10, 2), torch.randn(10, 2)
    sq, sp = torch.rand(10, 2) + 0.1, torch.rand(10, 2) + 0.1
    ref = torch.distributions.kl_divergence(torch.distributions.Normal(mq, sq), torch.distributions.Normal(mp, sp))
    assert torch.allclose(gaussian_kl(mq, sq, mp, sp), ref.sum(-1), atol=1e-5)


def _batch(bsz=3, length=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    frames = torch.randint(0, 256, (bsz, length, 64, 64, 3), dtype=torch.uint8, generator=g)
    actions = torch.rand(bsz, length - 1, 2, generator=g) * 2 - 1
    return Batch(frames, actions)


@pytest.mark.parametrize("encoder,decoder", [("conv", "broadcast"), ("conv", "deconv"), ("keypoints", "broadcast")])
@pytest.mark.parametrize("horizon", [1, 2, 4])
def test_loss_is_finite_and_reaches_every_part(encoder, decoder, horizon):
    torch.manual_seed(0)
    model = NewtonianVAE(2, NewtonianConfig(encoder=encoder, decoder=decoder, horizon=horizon))
    batch = _batch()
    model.prepare(batch.frames.flatten(0, 1))
    loss, metrics = model.loss(batch, kl_weight=0.5)
    assert torch.isfinite(loss)
    assert metrics["loss"] == pytest.approx(-metrics["recon"] + 0.5 * metrics["kl"], rel=1e-5)
    loss.backward()
    for name, part in (("encoder", model.encoder), ("decoder", model.decoder), ("transition", model.transition)):
        grads = [p.grad for p in part.parameters() if p.grad is not None]
        assert grads and any(g.abs().sum() > 0 for g in grads), name


def test_kl_weight_scales_only_the_kl_term():
    model = NewtonianVAE(2)
    batch = _batch()
    torch.manual_seed(1)
    _, m0 = model.loss(batch, 0.0)
    torch.manual_seed(1)
    _, m1 = model.loss(batch, 1.0)
    assert m0["recon"] == pytest.approx(m1["recon"]) and m0["kl"] == pytest.approx(m1["kl"])
    assert m0["loss"] == pytest.approx(-m0["recon"])


def test_prior_predicts_x_t_plus_1_from_u_t():
    """Changing u_t changes the predicted x_{t+1} (through v_{t+1}), never x_t."""
    model = NewtonianVAE(2)
    x_prev, x = torch.zeros(1, 2), torch.full((1, 2), 0.1)
    p0 = model.predict(x_prev, x, torch.zeros(1, 2))
    p1 = model.predict(x_prev, x, torch.ones(1, 2))
    a, b, c = model.transition.matrices(x, (x - x_prev) / 0.5, torch.ones(1, 2))
    assert (p1 - p0 != 0).all()
    # sign of the effect of u on x_{t+1} is the sign of C (positive)
    assert ((p1 - p0) > 0).all() or not (c > 0).all()


def test_last_action_of_a_window_is_unused_and_first_is_conditioning():
    """The loss uses u_1 .. u_{L-2}: u_0 (before x_1's velocity exists) cannot change it."""
    model = NewtonianVAE(2, NewtonianConfig(horizon=2))
    batch = _batch(length=6)
    changed = Batch(batch.frames, batch.actions.clone())
    changed.actions[:, 0] = 5.0
    torch.manual_seed(0)
    l0, _ = model.loss(batch, 1.0)
    torch.manual_seed(0)
    l1, _ = model.loss(changed, 1.0)
    assert l0.item() == pytest.approx(l1.item())
    changed.actions[:, 2] = 5.0
    torch.manual_seed(0)
    l2, _ = model.loss(changed, 1.0)
    assert l2.item() != pytest.approx(l0.item())


def test_windows_too_short_are_rejected():
    with pytest.raises(ValueError, match="at least 4 frames"):
        NewtonianVAE(2).loss(_batch(length=3), 1.0)


def test_encode_mean_is_batched_and_deterministic():
    model = NewtonianVAE(2)
    frames = _batch(bsz=1, length=5).frames[0]
    a = model.encode_mean(frames)
    b = torch.cat([model.encode_mean(frames[i : i + 1]) for i in range(5)])
    assert a.shape == (5, 2) and torch.allclose(a, b, atol=1e-5)


def test_feature_points_follow_a_bright_spot():
    enc = KeypointEncoder(2, keypoints=1)
    with torch.no_grad():  # one map that is the image's brightness, sharply peaked
        for conv in enc.conv:
            if isinstance(conv, torch.nn.Conv2d):
                conv.weight.zero_()
                conv.bias.zero_()
        enc.conv[0].weight[0, :3, 1:3, 1:3] = 1.0
        for i in (2, 4, 6):
            enc.conv[i].weight[0, 0, enc.conv[i].weight.shape[2] // 2, enc.conv[i].weight.shape[3] // 2] = 1.0
        enc.log_temperature.fill_(-3.0)
    img = torch.zeros(2, 3, 64, 64)
    img[0, :, 8:12, 48:52] = 1.0  # top right
    img[1, :, 50:54, 6:10] = 1.0  # bottom left
    points = enc.feature_points(img)[:, 0]
    assert points[0, 0] > 0.3 and points[0, 1] < -0.3
    assert points[1, 0] < -0.3 and points[1, 1] > 0.3


def test_config_validation():
    with pytest.raises(ValueError, match="decoder"):
        NewtonianConfig(decoder="mlp")
    with pytest.raises(ValueError, match="encoder"):
        NewtonianConfig(encoder="mlp")
    with pytest.raises(ValueError, match="transition_std"):
        NewtonianConfig(transition_std=0)
    assert np.isclose(NewtonianConfig().dt, 0.5)


@pytest.mark.parametrize("decoder", ["broadcast", "deconv"])
@pytest.mark.parametrize("encoder", ["conv", "keypoints"])
def test_reflecting_an_axis_mirrors_it_and_keeps_reconstructions_and_dynamics(encoder, decoder):
    torch.manual_seed(0)
    cfg = NewtonianConfig(dt=0.1, channels=8, encoder=encoder, decoder=decoder)
    model = NewtonianVAE(2, cfg)
    frames = torch.randint(0, 256, (6, 64, 64, 3), dtype=torch.uint8)
    opt = torch.optim.Adam(model.parameters())
    model.loss(Batch(torch.randint(0, 256, (2, 5, 64, 64, 3), dtype=torch.uint8), torch.randn(2, 4, 2)), 1.0)[
        0
    ].backward()
    opt.step()  # so that Adam has first moments to mirror
    head = model.encoder.head[-1].weight
    moment = opt.state[head]["exp_avg"][1].clone()
    model2 = NewtonianVAE(2, cfg)
    model2.load_state_dict(model.state_dict())
    model.reflect_axis(1, opt)
    assert torch.equal(opt.state[head]["exp_avg"][1], -moment)
    mirror = torch.tensor([1.0, -1.0])
    x2, std2 = model.encode(frames)
    x_ref, std_ref = model2.encode(frames)
    x_prev, u = x_ref + 0.1 * torch.randn_like(x_ref), torch.randn(6, 2)
    assert torch.allclose(x2, x_ref * mirror) and torch.allclose(std2, std_ref)
    assert torch.allclose(model.decode(x2), model2.decode(x_ref), atol=1e-6)
    v_ref = (x_ref - x_prev) / 0.1
    a2, b2, c2 = model.transition.matrices(x_ref * mirror, v_ref * mirror, u)  # the action itself is unchanged
    a1, b1, c1 = model2.transition.matrices(x_ref, v_ref, u)
    for m2, m1 in ((a2, a1), (b2, b1), (c2, c1)):
        assert torch.allclose(m2, m1, atol=1e-6)
    # The mirrored axis follows the same A, B, C, but the action now pushes it the other way.
    v_next = v_ref + 0.1 * (a1 * x_ref + b1 * v_ref + c1 * u * mirror)
    p2 = model.predict(x_prev * mirror, x_ref * mirror, u)
    assert torch.allclose(p2, (x_ref + 0.1 * v_next) * mirror, atol=1e-5)


def test_fixed_transition_is_a_double_integrator_with_the_set_action_gain():
    """A = 0, B = 0, dt^2 C = action_gain_init: x_n = dt^2 C u n (n + 1) / 2 from rest, with no
    learnable transition parameters, and the loss trains through encoder and decoder only."""
    from newtonian_vae.models import build_model
    from newtonian_vae.train.config import RunConfig

    cfg = RunConfig(
        data="",
        env="point_mass",
        dt=0.5,
        action_dim=2,
        image_size=64,
        model="fixed-newtonian",
        newtonian=NewtonianConfig(dt=0.5, channels=8, action_gain_init=0.25),
    )
    model = build_model(cfg)
    assert model.config.transition == "fixed" and not list(model.transition.parameters())
    u = torch.tensor([[1.0, -0.5]])
    x, v = torch.zeros(1, 2), torch.zeros(1, 2)
    for n in range(1, 5):
        x, v = model.transition(x, v, u, 0.5)
        assert torch.allclose(x[0], 0.25 * u[0] * n * (n + 1) / 2)
    a, b, c = model.transition.matrices(x, v, u)
    assert not a.any() and not b.any() and torch.allclose(c, torch.full_like(c, 1.0))
    loss, _ = model.loss(Batch(torch.randint(0, 256, (2, 5, 64, 64, 3), dtype=torch.uint8), torch.randn(2, 4, 2)), 1.0)
    assert torch.isfinite(loss)
    model.reflect_axis(0)  # mirrors the latent only: the fixed transition has no inputs to mirror
