"""``nvae import``: recorded episodes from a folder, and what commands say about data without true state."""

import json

import numpy as np
import pytest
from PIL import Image

from newtonian_vae.cli import main
from newtonian_vae.data.episodes import load
from newtonian_vae.data.importer import to_frame


def nvae(*args) -> int:
    return main([str(a) for a in args])


def _recorded(root, episodes=2, steps=10, size=(90, 120), csv=False, seed=0):
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    (root / "meta.json").write_text(json.dumps({"dt": 0.2}))
    images, actions = [], []
    for e in range(episodes):
        d = root / f"episode_{e:02d}"
        (d / "frames").mkdir(parents=True)
        ims = [rng.integers(0, 256, (*size, 3), dtype=np.uint8) for _ in range(steps + 1)]
        for t, im in enumerate(ims):
            Image.fromarray(im).save(d / "frames" / f"{t:05d}.png")
        u = rng.uniform(-1, 1, (steps, 3)).astype(np.float32)
        if csv:
            np.savetxt(d / "actions.csv", u, delimiter=",", fmt="%.9g")
        else:
            np.save(d / "actions.npy", u)
        images.append(ims)
        actions.append(u)
    return images, actions


@pytest.mark.parametrize("csv", [False, True])
def test_import_round_trips_frames_after_the_resize_and_actions_bit_for_bit(tmp_path, csv):
    images, actions = _recorded(tmp_path / "src", csv=csv)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data", "--crop", "10,5,100,85") == 0
    ep = load(tmp_path / "data")
    assert ep.frames.shape == (2, 11, 64, 64, 3) and ep.states.shape == (2, 11, 0) and ep.dt == 0.2
    assert ep.env == "recorded"
    for e in range(2):
        expected = np.stack([to_frame(Image.fromarray(im), 64, (10, 5, 100, 85)) for im in images[e]])
        assert np.array_equal(ep.frames[e], expected)
        assert np.array_equal(ep.actions[e], actions[e])


def test_length_cuts_episodes_into_pieces(tmp_path):
    _recorded(tmp_path / "src", episodes=1, steps=10)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data", "--length", 4) == 0
    ep = load(tmp_path / "data")
    assert ep.frames.shape[:2] == (2, 5) and ep.actions.shape[:2] == (2, 4)


@pytest.mark.slow
def test_training_works_on_recorded_data_and_state_commands_say_why_not(tmp_path, capsys):
    _recorded(tmp_path / "src", episodes=3, steps=10, size=(64, 64))
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 0
    run = tmp_path / "run"
    assert (
        nvae("train", tmp_path / "data", "--out", run, "--epochs", 1, "--batch-size", 4, "--window", 5, "--no-progress")
        == 0
    )
    assert (run / "checkpoint.pt").exists()
    capsys.readouterr()
    for command in ("eval", "control"):
        assert nvae(command, run) == 2
        err = capsys.readouterr().err.strip()
        assert "no simulator and no true state" in err and len(err.splitlines()) == 1


def _break(root, how):
    ep = root / "episode_00"
    if how == "no actions":
        (ep / "actions.npy").unlink()
    elif how == "lengths":
        (ep / "frames" / "00010.png").unlink()
    elif how == "not an image":
        (ep / "frames" / "00003.png").write_text("hello")
    elif how == "no dt":
        (root / "meta.json").write_text("{}")
    elif how == "no meta":
        (root / "meta.json").unlink()


@pytest.mark.parametrize(
    "how, message",
    [
        ("no actions", "no actions.npy or actions.csv"),
        ("lengths", "10 frames and 10 actions"),
        ("not an image", "00003.png: not an image file"),
        ("no dt", "needs a positive number 'dt'"),
        ("no meta", "meta.json: missing"),
    ],
)
def test_bad_folders_give_one_line_errors_and_write_nothing(tmp_path, capsys, how, message):
    _recorded(tmp_path / "src", size=(32, 32))
    _break(tmp_path / "src", how)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "data" / "episodes.npz").exists()


def test_an_existing_data_set_is_not_overwritten(tmp_path, capsys):
    _recorded(tmp_path / "src", size=(32, 32))
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 0
    before = (tmp_path / "data" / "episodes.npz").read_bytes()
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data", "--crop", "0,0,99,99") == 2
    assert "already holds episodes.npz" in capsys.readouterr().err
    assert (tmp_path / "data" / "episodes.npz").read_bytes() == before


@pytest.mark.slow
def test_the_small_data_preset_is_appendix_bs_pr2_setting(tmp_path):
    import torch

    from newtonian_vae.train.run_files import load_model
    from newtonian_vae.train.trainer import split_frames

    rng = np.random.default_rng(1)
    root = tmp_path / "src"
    (root / "ep0" / "frames").mkdir(parents=True)
    (root / "meta.json").write_text(json.dumps({"dt": 0.1}))
    for t in range(241):
        frame = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
        Image.fromarray(frame).save(root / "ep0" / "frames" / f"{t:04d}.png")
    np.save(root / "ep0" / "actions.npy", rng.uniform(-1, 1, (240, 4)).astype(np.float32))
    assert nvae("import", root, "--out", tmp_path / "data") == 0
    run = tmp_path / "run"
    assert nvae("train", tmp_path / "data", "--out", run, "--preset", "small-data", "--epochs", 1, "--no-progress") == 0
    model, cfg, _ = load_model(run)
    assert cfg.model == "fixed-newtonian" and cfg.newtonian.standard_normal_kl == 1.0
    assert cfg.train.batch_size * cfg.train.window == 20 and (cfg.train.val_frames, cfg.train.test_frames) == (100, 100)
    x, v, u = torch.randn(3, 4), torch.randn(3, 4), torch.rand(3, 4) * 2 - 1
    pred = model.imagine(x - 0.1 * v, x, u[:, None])[:, 0]
    assert torch.allclose(pred, x + 0.1 * v + 0.1**2 * u, atol=1e-6)  # A = 0, B = 0, C = 1
    row = json.loads((run / "metrics.jsonl").read_text().splitlines()[0])
    assert {"val_loss", "val_recon", "val_kl"} <= set(row)
    train_part, val_part = split_frames(load(tmp_path / "data"), 100, 100)
    assert train_part.frames.shape[1] == 41 and val_part.frames.shape[1] == 100
    assert np.array_equal(val_part.frames[0, 0], load(tmp_path / "data").frames[0, 41])


def _minari(root, monkeypatch, name, observations, actions, space):
    import gymnasium as gym
    import minari
    from minari.data_collector.episode_buffer import EpisodeBuffer

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    n = len(actions)
    buffer = [
        EpisodeBuffer(
            id=0,
            observations=observations,
            actions=actions,
            rewards=np.zeros(n),
            terminations=np.zeros(n, bool),
            truncations=np.zeros(n, bool),
            infos={},
        )
    ]
    with pytest.warns(UserWarning):  # no environment spec: recorded data
        minari.create_dataset_from_buffers(
            name, buffer, observation_space=space, action_space=gym.spaces.Box(-1, 1, actions.shape[1:], np.float32)
        )
    return root / name


def test_import_from_a_minari_dataset_round_trips_frames_and_actions(tmp_path, monkeypatch):
    import gymnasium as gym

    rng = np.random.default_rng(2)
    obs = rng.integers(0, 256, (13, 80, 96, 3), dtype=np.uint8)
    act = rng.uniform(-1, 1, (12, 4)).astype(np.float32)
    path = _minari(
        tmp_path / "minari", monkeypatch, "standin/test-v0", obs, act, gym.spaces.Box(0, 255, obs.shape[1:], np.uint8)
    )
    import minari

    # Minari's HDF5 storage keeps images as JPEG: the import must reproduce what the dataset holds.
    stored = np.asarray(next(minari.load_dataset("standin/test-v0").iterate_episodes()).observations)
    assert stored.shape == obs.shape and np.abs(stored.astype(int) - obs).mean() > 1
    monkeypatch.chdir(tmp_path)
    for source in ("standin/test-v0", path, "minari/standin/test-v0"):  # an id, a folder, a relative folder
        out = tmp_path / f"data_{len(str(source))}"
        assert nvae("import", source, "--minari", "--dt", 0.25, "--out", out) == 0
        ep = load(out)
        assert ep.dt == 0.25 and ep.states.shape == (1, 13, 0)
        assert np.array_equal(ep.frames[0], np.stack([to_frame(Image.fromarray(o)) for o in stored]))
        assert np.array_equal(ep.actions[0], act)


def test_minari_without_images_or_dt_gives_one_line_errors(tmp_path, monkeypatch, capsys):
    import gymnasium as gym

    rng = np.random.default_rng(3)
    obs = rng.normal(size=(11, 6)).astype(np.float32)
    act = rng.uniform(-1, 1, (10, 2)).astype(np.float32)
    path = _minari(
        tmp_path / "minari",
        monkeypatch,
        "standin/vector-v0",
        obs,
        act,
        gym.spaces.Box(-np.inf, np.inf, (6,), np.float32),
    )
    for flags, message in [
        (["--dt", 0.1], "not RGB images"),
        ([], "a Minari dataset stores no time step"),
        (["--dt", 0.1, "--crop", "1,2"], "--crop must be x0,y0,x1,y1"),
    ]:
        assert nvae("import", path, "--minari", "--out", tmp_path / "data", *flags) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1
        assert not (tmp_path / "data" / "episodes.npz").exists()


def test_errors_across_episodes_name_the_episodes(tmp_path, capsys):
    _recorded(tmp_path / "src", episodes=2, steps=4, size=(16, 16))
    np.save(tmp_path / "src" / "episode_01" / "actions.npy", np.zeros((4, 2), np.float32))
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    src = tmp_path / "src"
    assert f"{src / 'episode_01'}: actions of 2 numbers, but {src / 'episode_00'} has 3" in err
    _recorded(tmp_path / "src2", episodes=2, steps=4, size=(16, 16))
    (tmp_path / "src2" / "episode_01" / "frames" / "00004.png").unlink()
    np.save(tmp_path / "src2" / "episode_01" / "actions.npy", np.zeros((3, 3), np.float32))
    assert nvae("import", tmp_path / "src2", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert f"{tmp_path / 'src2' / 'episode_01'}: 3 steps, {tmp_path / 'src2' / 'episode_00'}: 4" in err
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize(
    "actions, message",
    [
        (np.array([["0.5", "x"]] * 10), "holds <U3 values, not a table of real numbers"),
        (np.array([["0.5", "1"]] * 10), "holds <U3 values, not a table of real numbers"),  # not read as numbers
        (np.full((10, 2), 1 + 1j), "holds complex128 values"),  # not silently made real
    ],
)
def test_actions_that_are_not_real_numbers_are_refused_naming_the_file(tmp_path, capsys, actions, message):
    _recorded(tmp_path / "src", episodes=1, size=(16, 16))
    np.save(tmp_path / "src" / "episode_00" / "actions.npy", actions)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert f"{tmp_path / 'src' / 'episode_00' / 'actions.npy'}: {message}" in err and len(err.splitlines()) == 1


def test_minari_dt_must_be_positive_and_an_unknown_id_gets_our_own_message(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    monkeypatch.chdir(tmp_path)
    for dt in ("-1", "0", "nan"):
        assert nvae("import", "standin/none-v0", "--minari", "--dt", dt, "--out", tmp_path / "data") == 2
        err = capsys.readouterr().err.strip()
        assert "--dt must be positive" in err and len(err.splitlines()) == 1
    for source in ("standin/none-v0", "no-such-thing"):
        assert nvae("import", source, "--minari", "--dt", 0.1, "--out", tmp_path / "data") == 2
        err = capsys.readouterr().err.strip()
        assert f"--minari {source}: no such folder and no local Minari dataset with this id" in err
        assert "download=True" not in err and len(err.splitlines()) == 1
    assert nvae("import", "x", "--minari", "--dt", 0.1, "--split-at-gaps", "--out", tmp_path / "data") == 2
    assert "--split-at-gaps goes with a folder" in capsys.readouterr().err
    assert not (tmp_path / "data").exists()


def _header_claiming(path, n):
    """An .npy header that claims ``n`` float64 values, followed by almost no data."""
    header = repr({"descr": "<f8", "fortran_order": False, "shape": (n,)}).encode()
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    path.write_bytes(b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header + b"\0" * 16)


@pytest.mark.parametrize(
    "write, message",
    [
        (lambda p: p.write_bytes(b"PK\x03\x04 not a zip"), "not readable as a table of numbers (BadZipFile)"),
        (lambda p: np.savez(open(p, "wb"), u=np.zeros((10, 3))), "a .npz archive, not one array"),
        (lambda p: _header_claiming(p, 10**13), "not readable as a table of numbers (ValueError)"),
    ],
)
def test_actions_npy_that_np_load_cannot_give_as_one_array_is_refused(tmp_path, capsys, write, message):
    _recorded(tmp_path / "src", episodes=1, size=(16, 16))
    write(tmp_path / "src" / "episode_00" / "actions.npy")
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert f"{tmp_path / 'src' / 'episode_00' / 'actions.npy'}: {message}" in err and len(err.splitlines()) == 1


def test_overwrite_replaces_only_a_data_set_nvae_wrote(tmp_path, capsys):
    _recorded(tmp_path / "src", size=(32, 32))
    mine = tmp_path / "data" / "episodes.npz"
    mine.parent.mkdir()
    mine.write_bytes(b"PK\x03\x04 a user's own archive")
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data", "--overwrite") == 2
    assert "not a data set nvae wrote; not replacing it, even with --overwrite" in capsys.readouterr().err
    assert mine.read_bytes() == b"PK\x03\x04 a user's own archive"
    mine.unlink()
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 0
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data", "--overwrite", "--crop", "0,0,16,16") == 0
