"""``train.channels_last``: the same model and loss as the default layout to float rounding, its
convolutions in channels-last memory format; off by default."""

import numpy as np
import pytest
import torch

from newtonian_vae.models import build_model
from newtonian_vae.models.base import Batch
from newtonian_vae.models.newtonian import NewtonianConfig
from newtonian_vae.settings import resolve
from newtonian_vae.train.config import RunConfig, TrainConfig

CL = torch.channels_last


def _cfg(model="newtonian", **train):
    return RunConfig(
        data="tiny",
        env="point_mass",
        dt=0.5,
        action_dim=2,
        image_size=64,
        model=model,
        newtonian=NewtonianConfig(channels=8, dt=0.5),
        train=TrainConfig(batch_size=4, window=5, **train),
    )


def _conv_weights(model):
    return [m.weight for m in model.modules() if isinstance(m, (torch.nn.Conv2d, torch.nn.ConvTranspose2d))]


def _loss_and_grads(model, batch):
    torch.manual_seed(3)  # the same posterior and prior samples for both layouts
    loss, metrics = model.loss(batch, 0.5)
    loss.backward()
    return loss.item(), metrics, {n: p.grad for n, p in model.named_parameters() if p.grad is not None}


def test_the_setting_is_off_by_default_and_read_from_the_flag_and_set(tmp_path):
    from newtonian_vae.cli import _parser
    from newtonian_vae.cli.train import config_from_args
    from newtonian_vae.data.episodes import Episodes

    assert TrainConfig().channels_last is False
    common = dict(env="point_mass", dt=0.5, action_dim=2, image_size=64, data="d")
    assert resolve(**common, overrides={"train.channels_last": "true"}).config.train.channels_last is True
    assert all(w.is_contiguous() for w in _conv_weights(build_model(_cfg())))
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (2, 5, 64, 64, 3), dtype=np.uint8)
    episodes = Episodes(frames, np.zeros((2, 4, 2), np.float32), np.zeros((2, 5, 4)), 0.5, "point_mass", 0)
    for extra, want in (([], False), (["--channels-last"], True), (["--no-channels-last"], False)):
        args = _parser().parse_args(["train", "data.npz", "--out", str(tmp_path / "r"), *extra])
        assert config_from_args(args, episodes).train.channels_last is want


@pytest.mark.parametrize("model", ["newtonian", "e2c", "vae"])
def test_channels_last_is_the_default_model_to_float_rounding(model):
    torch.manual_seed(0)
    default = build_model(_cfg(model))
    torch.manual_seed(0)
    fast = build_model(_cfg(model, channels_last=True))
    for (name, a), b in zip(default.state_dict().items(), fast.state_dict().values(), strict=True):
        assert torch.equal(a, b), name  # the same initial values, only their layout differs
    weights = _conv_weights(fast)
    assert weights and all(w.is_contiguous(memory_format=CL) and not w.is_contiguous() for w in weights)
    rng = np.random.default_rng(1)
    frames = torch.from_numpy(rng.integers(0, 256, (4, 5, 64, 64, 3), dtype=np.uint8))
    default.prepare(frames.flatten(0, 1))
    fast.prepare(frames.flatten(0, 1))
    batch = Batch(frames, torch.from_numpy(rng.uniform(-1, 1, (4, 4, 2)).astype(np.float32)))
    assert fast.decode(torch.zeros(2, default.latent_dim)).is_contiguous(memory_format=CL)
    la, ma, ga = _loss_and_grads(default, batch)
    lb, mb, gb = _loss_and_grads(fast, batch)
    assert lb == pytest.approx(la, rel=1e-5)
    for k in ma:
        assert mb[k] == pytest.approx(ma[k], rel=1e-4, abs=1e-6), k
    assert ga.keys() == gb.keys()
    for name in ga:
        scale = ga[name].abs().max().clamp_min(1e-12)
        assert ((ga[name] - gb[name]).abs().max() / scale).item() < 1e-3, name
