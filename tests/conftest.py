import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
from hypothesis import settings  # noqa: E402

from tests import fuzz  # noqa: E402, F401  (registers the profiles)

torch.set_num_threads(2)
settings.load_profile(os.environ.get("NVAE_FUZZ", "default"))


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
