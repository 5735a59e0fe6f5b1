import numpy as np
import pytest

from newtonian_vae.envs import UnknownEnvironment, make, names


def test_registry_rejects_unknown_names():
    with pytest.raises(UnknownEnvironment, match="unknown environment 'nope'"):
        make("nope")
    assert "point_mass" in names()


@pytest.mark.parametrize("name", names())
def test_frames_are_64x64_rgb_uint8(name):
    env = make(name)
    try:
        frame = env.reset(np.random.default_rng(0))
        assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
        assert env.step(np.zeros(env.action_dim)).shape == (64, 64, 3)
    finally:
        env.close()


@pytest.mark.parametrize("name", names())
def test_same_seed_same_rollout(name):
    def rollout():
        env = make(name)
        rng = np.random.default_rng(7)
        frames = [env.reset(rng)]
        for _ in range(5):
            frames.append(env.step(rng.uniform(-1, 1, env.action_dim)))
        state = env.state()
        env.close()
        return np.stack(frames), state

    (f1, s1), (f2, s2) = rollout(), rollout()
    assert np.array_equal(f1, f2) and np.array_equal(s1, s2)


def test_dt_and_action_bounds(point_mass):
    assert point_mass.dt == 0.5
    point_mass.set_state(np.zeros(4))
    point_mass.step(np.array([5.0, -5.0]))
    clipped = point_mass.state()
    point_mass.set_state(np.zeros(4))
    point_mass.step(np.array([1.0, -1.0]))
    assert np.allclose(clipped, point_mass.state())


def test_frame_after_action_shows_the_state_after_it(point_mass):
    """I_{t+1} is what the camera sees after u_t: it equals a render of the new state."""
    point_mass.set_state(np.array([0.0, 0.0, 0.0, 0.0]))
    frame = point_mass.step(np.array([1.0, 1.0]))
    after = point_mass.state()
    assert after[0] > 0.02 and after[1] > 0.02
    assert np.array_equal(frame, point_mass.set_state(after))
    assert not np.array_equal(frame, point_mass.render_position(np.zeros(2)))


def test_image_axes_follow_the_mass(point_mass):
    """Columns follow +x, rows follow -y."""

    def centroid(pos):
        f = point_mass.render_position(np.array(pos)).astype(float)
        diff = np.abs(f - point_mass.render_position(np.array([-0.25, -0.25])).astype(float)).sum(-1)
        diff[diff < 30] = 0
        rows, cols = np.nonzero(diff)
        w = diff[rows, cols]
        return (rows * w).sum() / w.sum(), (cols * w).sum() / w.sum()

    r0, c0 = centroid([0.0, 0.0])
    r1, c1 = centroid([0.2, 0.0])
    r2, c2 = centroid([0.0, 0.2])
    assert c1 > c0 + 10 and abs(r1 - r0) < 2
    assert r2 < r0 - 10 and abs(c2 - c0) < 2


def test_mass_covers_several_pixels(point_mass):
    a = point_mass.render_position(np.zeros(2)).astype(int)
    b = point_mass.render_position(np.array([0.2, 0.2])).astype(int)
    assert (np.abs(a - b).sum(-1) > 30).sum() >= 2 * 20


def test_no_time_limit_reset(point_mass):
    """dm_control's stock task resets after 40 steps; this one must not."""
    point_mass.set_state(np.zeros(4))
    prev = point_mass.position()
    for _ in range(60):
        point_mass.step(np.array([0.1, 0.0]))
        pos = point_mass.position()
        assert np.linalg.norm(pos - prev) < 0.06
        prev = pos


def test_joint_limits_hold(point_mass):
    point_mass.set_state(np.zeros(4))
    for _ in range(30):
        point_mass.step(np.array([1.0, -1.0]))
    low, high = point_mass.position_range
    pos = point_mass.position()
    assert np.all(pos <= high + 1e-3) and np.all(pos >= low - 1e-3)
    assert pos[0] > high[0] - 0.02


def test_render_position_restores_state(point_mass):
    point_mass.set_state(np.array([0.1, -0.1, 0.05, 0.0]))
    before = point_mass.state()
    point_mass.render_position(np.array([0.2, 0.2]))
    assert np.array_equal(before, point_mass.state())
