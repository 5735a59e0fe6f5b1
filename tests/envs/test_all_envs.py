"""Properties every registered environment must have (as dm_control's suite tests do)."""

import numpy as np
import pytest

from newtonian_vae.envs import make, names


@pytest.fixture(params=names())
def env(request):
    e = make(request.param)
    yield e
    e.close()


def test_spec(env):
    assert env.dt > 0 and env.action_dim == len(env.position_names)
    low, high = env.position_range
    assert low.shape == high.shape == (len(env.position_names),) and (low < high).all()
    assert env.success_threshold > 0


def test_frames_are_64x64_rgb_uint8(env):
    frame = env.reset(np.random.default_rng(0))
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
    assert env.step(np.zeros(env.action_dim)).shape == (64, 64, 3)


def test_same_seed_same_rollout(env):
    def rollout():
        rng = np.random.default_rng(7)
        frames = [env.reset(rng)]
        for _ in range(5):
            frames.append(env.step(rng.uniform(-1, 1, env.action_dim)))
        return np.stack(frames), env.state()

    (f1, s1), (f2, s2) = rollout(), rollout()
    assert np.array_equal(f1, f2) and np.array_equal(s1, s2)


def test_actions_are_clipped_to_their_bounds(env):
    start = np.concatenate([np.mean(env.position_range, 0), np.zeros(env.action_dim)])
    env.set_state(start)
    env.step(np.full(env.action_dim, 7.0))
    big = env.state()
    env.set_state(start)
    env.step(env.action_high)
    assert np.allclose(big, env.state())


def test_joint_limits_hold_under_random_torques(env):
    rng = np.random.default_rng(1)
    low, high = env.position_range
    env.reset(rng)
    for _ in range(200):
        env.step(np.sign(rng.uniform(-1, 1, env.action_dim)))
        pos = env.position()
        assert np.all(pos >= low - 0.02) and np.all(pos <= high + 0.02), pos  # soft limits: ~1 degree


def test_frame_after_step_is_a_render_of_the_new_state(env):
    """I_{t+1} shows the state after u_t. Fetch's arm is redundant: its state fixes the
    gripper, not every joint, so its re-rendered frame may differ by a few pixel levels."""
    env.reset(np.random.default_rng(2))
    frame = env.step(env.action_high * 0.7).astype(int)
    again = env.set_state(env.state()).astype(int)
    if env.name in ("fetch", "fetch_stock"):
        assert np.abs(frame - again).mean() < 1.0
    else:
        assert np.array_equal(frame, again)


def test_goal_frames_render_a_given_position(env):
    rng = np.random.default_rng(3)
    a, b = env.sample_position(rng), env.sample_position(rng)
    fa = env.render_position(a)
    assert np.array_equal(fa, env.render_position(a))
    assert not np.array_equal(fa, env.render_position(b))
    assert env.goal_distance(a, a) == 0 and env.goal_distance(a, b) > 0


def test_goal_distance_ignores_exactly_the_coordinates_outside_goal_names(env):
    low, high = env.position_range
    goal = (low + high) / 2
    counted = env.goal_names or env.position_names
    assert set(counted) <= set(env.position_names)
    for i, name in enumerate(env.position_names):
        moved = goal.copy()
        moved[i] += 0.1 * (high[i] - low[i])
        assert (env.goal_distance(moved, goal) > 0) == (name in counted), name


@pytest.mark.parametrize("name", ["point_mass", "reacher"])
def test_make_renders_the_image_size_asked_for(name):
    env = make(name, image_size=32)
    try:
        assert env.reset(np.random.default_rng(0)).shape == (32, 32, 3)
        assert env.step(np.zeros(env.action_dim)).shape == (32, 32, 3)
    finally:
        env.close()


def test_every_environment_names_its_departures_by_keys_of_the_departures_table():
    """``nvae config ENV`` prints ``Env.departures``; each key in it is a row of docs/model.md's table."""
    import re
    from pathlib import Path

    from newtonian_vae.envs import env_class

    table = (Path(__file__).parents[2] / "docs" / "model.md").read_text()
    keys = set(re.findall(r"^\| `([a-z0-9-]+)` \|", table, flags=re.M))
    for name in names():
        named = set(re.findall(r"\(([a-z0-9-]+)[;)]", env_class(name).departures))
        assert named and named <= keys, (name, named - keys)
