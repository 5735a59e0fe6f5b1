"""Reference paths and the scripted demonstrator that follows them."""

import numpy as np
import pytest

from newtonian_vae.data import paths


def test_the_g_starts_upper_right_ends_on_its_bar_and_is_at_rest_at_both_ends():
    g = paths.unit_path("g", 100)
    assert g.shape == (101, 2)
    assert np.allclose(g[0], [np.cos(np.pi / 4), np.sin(np.pi / 4)], atol=1e-9)
    assert np.allclose(g[-1], [0.3, 0.0], atol=1e-9)
    step = np.linalg.norm(np.diff(g, axis=0), axis=1)
    assert step[0] < 0.01 * step.max() and step[-1] < 0.01 * step.max()
    assert g[:, 0].min() == pytest.approx(-1.0, abs=1e-2) and g[:, 1].min() == pytest.approx(-1.0, abs=1e-2)
    with pytest.raises(ValueError, match="--path must be one of"):
        paths.unit_path("s", 100)


@pytest.mark.parametrize("env_name, tolerance", [("point_mass", 0.005), ("fetch", 0.005)])
def test_the_scripted_demonstrator_follows_the_g_within_millimetres(env_name, tolerance, point_mass):
    from newtonian_vae.envs import make

    env = point_mass if env_name == "point_mass" else make(env_name)
    try:
        start = paths.default_start(env, "g", 60)
        ref = paths.reference_path(env, "g", 60, start)
        low, high = env.position_range
        assert np.all(ref >= low) and np.all(ref <= high)
        ep = paths.path_demonstration(env, "g", 60, start)
        assert ep.frames.shape[:2] == (1, 61) and ep.actions.shape == (1, 60, env.action_dim) and ep.demonstration[0]
        err = env.goal_distance(ep.states[0, :, : len(env.position_names)], ref)
        assert err.max() < tolerance
        assert np.abs(ep.actions).max() < 1.0  # tracked without saturating
    finally:
        if env is not point_mass:
            env.close()
