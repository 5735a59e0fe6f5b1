import numpy as np
import pytest

from newtonian_vae.data.collect import random_rollouts
from newtonian_vae.data.episodes import Episodes, load
from newtonian_vae.errors import UserError


def test_round_trip(tmp_path, tiny_episodes):
    path = tmp_path / "ep.npz"
    tiny_episodes.save(path)
    back = load(path)
    assert np.array_equal(back.frames, tiny_episodes.frames)
    assert np.array_equal(back.actions, tiny_episodes.actions)
    assert np.array_equal(back.states, tiny_episodes.states)
    assert (back.dt, back.env, back.seed, back.version) == (0.5, "point_mass", 3, 1)
    assert back.frames.dtype == np.uint8 and back.actions.dtype == np.float32


def test_shapes_follow_the_alignment(tiny_episodes):
    n, t = 6, 12
    assert tiny_episodes.frames.shape == (n, t + 1, 64, 64, 3)
    assert tiny_episodes.actions.shape == (n, t, 2)
    assert tiny_episodes.states.shape == (n, t + 1, 4)


def test_recorded_action_t_moves_state_t_to_state_t_plus_1(point_mass, tiny_episodes):
    """actions[:, t] is u_t: replaying it from states[:, t] reproduces states[:, t+1] and frames[:, t+1]."""
    ep = tiny_episodes
    for t in (0, 5, 11):
        point_mass.set_state(ep.states[1, t])
        frame = point_mass.step(ep.actions[1, t])
        assert np.allclose(point_mass.state(), ep.states[1, t + 1], atol=1e-9)
        assert np.array_equal(frame, ep.frames[1, t + 1])
    # frames[:, 0] is the frame before any action
    assert np.array_equal(point_mass.set_state(ep.states[1, 0]), ep.frames[1, 0])


def test_collection_is_deterministic(point_mass):
    a = random_rollouts(point_mass, 2, 4, seed=11, progress=False)
    b = random_rollouts(point_mass, 2, 4, seed=11, progress=False)
    assert np.array_equal(a.frames, b.frames) and np.array_equal(a.actions, b.actions)


def test_held_actions_repeat_in_blocks_and_hold_1_draws_as_before(point_mass):
    held = random_rollouts(point_mass, 2, 7, seed=11, progress=False, hold=3)
    a = held.actions
    assert np.array_equal(a[:, 0], a[:, 2]) and np.array_equal(a[:, 3], a[:, 5])
    assert not np.array_equal(a[:, 2], a[:, 3])
    plain = random_rollouts(point_mass, 2, 4, seed=11, progress=False, hold=1)
    rng = np.random.default_rng(11)  # hold 1: one uniform draw per step, as data collected before the option
    expected = rng.uniform(point_mass.action_low, point_mass.action_high, (2, 4, point_mass.action_dim))
    assert np.array_equal(plain.actions, expected.astype(np.float32))
    with pytest.raises(ValueError, match="hold"):
        random_rollouts(point_mass, 1, 2, seed=0, progress=False, hold=0)


def test_limit_margin_points_actions_away_from_the_bounds(point_mass):
    low, high = point_mass.position_range
    margin = 0.3 * float((high - low).min())  # wide, so that both bounds are met in a few episodes
    ep = random_rollouts(point_mass, 6, 40, seed=5, progress=False, limit_margin=margin)
    q, u = ep.states[:, :-1, : len(low)], ep.actions  # u_t is chosen from the state at t
    near_low, near_high = q < low + margin, q > high - margin
    assert near_low.any() and near_high.any()
    assert (u[near_low] >= 0).all() and (u[near_high] <= 0).all()
    plain = random_rollouts(point_mass, 6, 40, seed=5, progress=False)
    assert np.array_equal(np.abs(plain.actions), np.abs(u))  # the same draws, only signs changed
    with pytest.raises(ValueError, match="limit_margin"):
        random_rollouts(point_mass, 1, 2, seed=0, progress=False, limit_margin=-1)


def _write(path, **fields):
    np.savez(path, **fields)
    return path


def _fields(ep: Episodes) -> dict:
    return dict(
        frames=ep.frames,
        actions=ep.actions,
        states=ep.states,
        dt=np.float64(ep.dt),
        env=np.str_(ep.env),
        seed=np.int64(ep.seed),
        version=np.int64(1),
        demonstration=ep.demonstration,
    )


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda f: f.pop("actions"), "missing field 'actions'"),
        (lambda f: f.update(frames=f["frames"][:, :, :, :, :2]), "field 'frames'"),
        (lambda f: f.update(frames=f["frames"].astype(np.float32)), "field 'frames' should be uint8"),
        (lambda f: f.update(actions=f["actions"][:, :-2]), "field 'actions' should be"),
        (lambda f: f.update(states=f["states"][:, :-1]), "field 'states' should be"),
        (
            lambda f: f.update(actions=np.where(np.ones_like(f["actions"], bool), np.nan, f["actions"])),
            "field 'actions' has non-finite values",
        ),
        (lambda f: f.update(dt=np.float64(-1)), "field 'dt'"),
        (lambda f: f.update(version=np.int64(99)), "field 'version' is 99"),
        (lambda f: f.update(actions=f["actions"][0]), "field 'actions' should have 3 dimensions"),
    ],
)
def test_validation_errors_name_the_field(tmp_path, tiny_episodes, change, message):
    fields = _fields(tiny_episodes)
    change(fields)
    path = _write(tmp_path / "bad.npz", **fields)
    before = path.read_bytes()
    with pytest.raises(UserError, match=message) as info:
        load(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    assert path.read_bytes() == before


def test_corrupt_and_missing_files(tmp_path):
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(b"not a zip file at all")
    with pytest.raises(UserError, match="not an episodes file"):
        load(bad)
    import pickle

    pickled = tmp_path / "pickled.npz"
    pickled.write_bytes(pickle.dumps({"frames": 1}))
    with pytest.raises(UserError, match=r"not an episodes file \(not a numpy .npz archive\)$"):
        load(pickled)
    with pytest.raises(UserError, match="no such data file"):
        load(tmp_path / "absent.npz")


def test_failed_save_leaves_existing_file(tmp_path, tiny_episodes):
    path = tmp_path / "ep.npz"
    tiny_episodes.save(path)
    before = path.read_bytes()
    broken = tiny_episodes.subset(slice(None))
    broken.actions = broken.actions[:, :3]
    with pytest.raises(UserError):
        broken.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["ep.npz"]


def test_frames_can_be_memory_mapped_from_the_file(tmp_path, tiny_episodes):
    path = tmp_path / "episodes.npz"
    tiny_episodes.save(path)
    before = path.read_bytes()
    ep = load(path, mmap=True)
    assert isinstance(ep.frames, np.memmap) and np.array_equal(ep.frames, tiny_episodes.frames)
    assert np.array_equal(ep.actions, tiny_episodes.actions) and ep.env == tiny_episodes.env
    ep.frames[0, 0, 0, 0] = 7  # copy-on-write: the file is never changed
    assert path.read_bytes() == before
