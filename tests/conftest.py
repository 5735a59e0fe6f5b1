import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(2)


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


def assert_frames_close(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape and a.dtype == b.dtype
    assert np.array_equal(a, b)
