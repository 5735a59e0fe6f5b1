import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
from hypothesis import settings  # noqa: E402

from tests import fuzz  # noqa: E402, F401  (registers the profiles)

torch.set_num_threads(2)
settings.load_profile(os.environ.get("NVAE_FUZZ", "default"))

# Fixtures that train a model: a test that takes one, directly or through another fixture, is in the
# slow tier, so `pytest -m "not slow"` trains nothing.
TRAINING_FIXTURES = {"tiny_pm_run", "trained", "reacher_run"}


def pytest_collection_modifyitems(items):
    for item in items:
        if TRAINING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def _progress_bars_as_they_were():
    """``nvae --no-progress`` turns the bars off for the process: each test starts with them on."""
    from newtonian_vae import progress

    progress.set_enabled(True)
    yield
    progress.set_enabled(True)


@pytest.fixture(autouse=True)
def _the_fast_tier_trains_nothing(request, monkeypatch):
    """Outside the slow tier an epoch of training fails the test, naming the mark it needs."""
    if request.node.get_closest_marker("slow") is None:
        from newtonian_vae.train import trainer

        def refuse(*args, **kwargs):
            raise AssertionError("this test trains a model: mark it @pytest.mark.slow")

        monkeypatch.setattr(trainer, "_train_epoch", refuse)


@pytest.fixture(scope="session")
def point_mass():
    from newtonian_vae.envs import make

    env = make("point_mass")
    yield env
    env.close()


@pytest.fixture(scope="session")
def tiny_episodes(point_mass):
    from newtonian_vae.data.collect import random_rollouts

    return random_rollouts(point_mass, episodes=6, steps=12, seed=3, progress=False)


@pytest.fixture(scope="session")
def tiny_data_file(tmp_path_factory, tiny_episodes):
    path = tmp_path_factory.mktemp("data") / "episodes.npz"
    tiny_episodes.save(path)
    return path


@pytest.fixture(scope="session")
def tiny_pm_run(tmp_path_factory):
    """A point-mass run trained for one epoch on 4 episodes of 10 steps (through the CLI)."""
    from newtonian_vae.cli import main

    root = tmp_path_factory.mktemp("tiny_pm_run")
    collect = [
        "collect",
        "point_mass",
        "--episodes",
        "4",
        "--steps",
        "10",
        "--out",
        str(root / "data"),
        "--no-progress",
    ]
    assert main(collect) == 0
    assert (
        main(
            [
                "train",
                str(root / "data"),
                "--out",
                str(root / "run"),
                "--epochs",
                "1",
                "--batch-size",
                "4",
                "--window",
                "5",
                "--no-progress",
            ]
        )
        == 0
    )
    return root / "run"


def assert_frames_close(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape and a.dtype == b.dtype
    assert np.array_equal(a, b)
