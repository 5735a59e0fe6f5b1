"""``nvae import``: frames are ordered by the number in their names, and names or image files
that cannot give a faithful episode are refused in one line naming the file or folder."""

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from newtonian_vae.cli import main
from newtonian_vae.data.episodes import load
from newtonian_vae.data.importer import to_frame


def nvae(*args) -> int:
    return main([str(a) for a in args])


def _episode(root, names, size=(24, 32), steps=None, seed=0):
    """One episode under ``root/ep``: a frame per name (distinct content) and ``len(names) - 1``
    actions; returns ``{name: frame}`` as imported (resized to 64x64)."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    (root / "meta.json").write_text(json.dumps({"dt": 0.1}))
    frames = root / "ep" / "frames"
    frames.mkdir(parents=True)
    expected = {}
    for name in names:
        im = rng.integers(0, 256, (*size, 3), dtype=np.uint8)
        Image.fromarray(im).save(frames / name)
        expected[name] = to_frame(Image.fromarray(im))
    np.save(root / "ep" / "actions.npy", rng.uniform(-1, 1, (len(names) - 1, 2)).astype(np.float32))
    return expected


@pytest.mark.parametrize("pattern", ["{}.png", "frame_{}.png", "cam0_t{}_rgb.png"])
def test_unpadded_frame_names_are_imported_in_the_order_of_their_number(tmp_path, pattern):
    names = [pattern.format(t) for t in range(12)]  # as strings: 0, 1, 10, 11, 2, ...
    expected = _episode(tmp_path / "src", names)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 0
    frames = load(tmp_path / "data").frames[0]
    assert np.array_equal(frames, np.stack([expected[n] for n in names]))


def test_episode_folders_are_taken_in_natural_order(tmp_path):
    rng = np.random.default_rng(1)
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "meta.json").write_text(json.dumps({"dt": 0.1}))
    actions = {}
    for e in (1, 2, 10):
        d = tmp_path / "src" / f"ep{e}"
        (d / "frames").mkdir(parents=True)
        for t in range(4):
            Image.fromarray(rng.integers(0, 256, (16, 16, 3), dtype=np.uint8)).save(d / "frames" / f"{t}.png")
        actions[e] = rng.uniform(-1, 1, (3, 1)).astype(np.float32)
        np.save(d / "actions.npy", actions[e])
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 0
    assert np.array_equal(load(tmp_path / "data").actions, np.stack([actions[1], actions[2], actions[10]]))


@pytest.mark.parametrize(
    "names, message",
    [
        (["a1.png", "b1.png", "a2.png"], "differ in more than a number"),
        (["01.png", "1.png", "2.png"], "have the same number 1"),
        (["ep1_0.png", "ep2_1.png", "ep1_2.png"], "differ in 2 numbers"),
        (["0.png", "1.png", "last.png"], "'last.png' holds no number"),
        (["0.png", "1.png", "2.jpg"], "differ in more than a number"),
    ],
)
def test_frame_names_without_one_order_are_refused_naming_the_folder(tmp_path, capsys, names, message):
    _episode(tmp_path / "src", names)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert message in err and str(tmp_path / "src" / "ep" / "frames") in err and len(err.splitlines()) == 1
    assert not (tmp_path / "data").exists()


def _png_header_only(path, width, height):
    """A PNG whose header claims ``width x height`` pixels, with almost no image data."""

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")
    )


def _damage(frame, how):
    data = frame.read_bytes()
    if how == "truncated in the image data":
        frame.write_bytes(data[: len(data) // 2])
    elif how == "truncated before its end chunk":  # the pixels decode; the file is still incomplete
        frame.write_bytes(data[:-12])
    elif how == "a flipped byte":
        frame.write_bytes(data[:200] + bytes([data[200] ^ 0xFF]) + data[201:])
    elif how == "text":
        frame.write_text("not a picture")
    elif how == "another size":
        Image.fromarray(np.zeros((24, 30, 3), np.uint8)).save(frame)
    elif how == "oversized (header only)":
        _png_header_only(frame, 9000, 9000)
    elif how == "a decompression bomb (header only)":
        _png_header_only(frame, 30000, 30000)


@pytest.mark.parametrize(
    "how, message",
    [
        ("truncated in the image data", "truncated or corrupt image"),
        ("truncated before its end chunk", "truncated or corrupt image"),
        ("a flipped byte", "truncated or corrupt image"),
        ("text", "not an image file"),
        ("another size", "30x24 pixels, but"),
        ("oversized (header only)", "9000x9000 pixels, more than"),
        ("a decompression bomb (header only)", "more pixels than"),
    ],
)
def test_corrupt_or_mismatched_frames_are_refused_naming_the_file(tmp_path, capsys, how, message):
    _episode(tmp_path / "src", [f"{t}.png" for t in range(6)])
    bad = tmp_path / "src" / "ep" / "frames" / "4.png"
    _damage(bad, how)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert message in err and f"{bad}:" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "data").exists()


def test_frames_of_another_size_in_a_later_episode_are_refused(tmp_path, capsys):
    _episode(tmp_path / "src", [f"{t}.png" for t in range(4)], size=(24, 32))
    other = tmp_path / "src" / "ep_b" / "frames"
    other.mkdir(parents=True)
    for t in range(4):
        Image.fromarray(np.zeros((32, 24, 3), np.uint8)).save(other / f"{t}.png")
    np.save(tmp_path / "src" / "ep_b" / "actions.npy", np.zeros((3, 2), np.float32))
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert f"{other / '0.png'}: 24x32 pixels, but" in err and len(err.splitlines()) == 1


def _numbered(root, numbers, actions, size=(16, 16), seed=0):
    """One episode under ``root/ep`` with a frame ``{n}.png`` per number and the given actions;
    returns ``{n: frame}`` as imported."""
    frames = _episode(root, [f"{n}.png" for n in numbers], size, seed=seed)
    np.save(root / "ep" / "actions.npy", actions)
    return {n: frames[f"{n}.png"] for n in numbers}


def test_a_gap_in_the_frame_numbers_is_refused_naming_the_missing_numbers(tmp_path, capsys):
    numbers = [*range(5), *range(6, 17), *range(20, 24)]  # 5 and 17-19 missing
    # an action per frame present but the last: imported before as consecutive frames, misaligned
    _numbered(tmp_path / "src", numbers, np.zeros((len(numbers) - 1, 2), np.float32))
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert "missing frame numbers 5, 17-19 " in err and "--split-at-gaps" in err and len(err.splitlines()) == 1
    assert str(tmp_path / "src" / "ep" / "frames") in err
    assert not (tmp_path / "data").exists()


def test_split_at_gaps_starts_a_new_episode_and_keeps_each_action_with_its_frames(tmp_path, capsys):
    # actions are indexed by frame number: row t between frames t and t + 1; rows 4 and 5 touch the
    # missing frame 5 and are dropped
    actions = np.arange(10 * 2, dtype=np.float32).reshape(10, 2)
    expected = _numbered(tmp_path / "src", [*range(5), *range(6, 11)], actions)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data", "--split-at-gaps") == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "split at gaps" in err[0] and "ep frames 0-4 6-10" in err[0]
    assert "2 actions touching a missing frame" in err[0]
    ep = load(tmp_path / "data")
    assert ep.frames.shape[:2] == (2, 5)
    assert np.array_equal(ep.frames[0], np.stack([expected[n] for n in range(5)]))
    assert np.array_equal(ep.frames[1], np.stack([expected[n] for n in range(6, 11)]))
    assert np.array_equal(ep.actions[0], actions[0:4]) and np.array_equal(ep.actions[1], actions[6:10])


def test_split_at_gaps_refuses_actions_not_indexed_by_frame_number(tmp_path, capsys):
    # one action per frame present minus one (9 rows for frames 0-4, 6-10) is the other convention:
    # refused, not guessed
    _numbered(tmp_path / "src", [*range(5), *range(6, 11)], np.zeros((9, 2), np.float32))
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data", "--split-at-gaps") == 2
    err = capsys.readouterr().err.strip()
    assert f"{tmp_path / 'src' / 'ep' / 'actions.npy'}: 9 actions, but frame numbers 0 to 10 need 10" in err
    assert len(err.splitlines()) == 1


def test_frame_numbers_may_start_anywhere_the_first_is_the_start(tmp_path):
    actions = np.random.default_rng(4).uniform(-1, 1, (10, 2)).astype(np.float32)
    expected = _numbered(tmp_path / "src", range(1, 12), actions)
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 0
    ep = load(tmp_path / "data")
    assert np.array_equal(ep.frames[0], np.stack([expected[n] for n in range(1, 12)]))
    assert np.array_equal(ep.actions[0], actions)


def test_frames_from_one_with_an_action_per_frame_are_refused(tmp_path, capsys):
    # frames 1-10 with 10 actions: frame 0 (or the last) is lost; not imported shifted by one
    _numbered(tmp_path / "src", range(1, 11), np.zeros((10, 2), np.float32))
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert "10 frames and 10 actions" in err and str(tmp_path / "src" / "ep") in err


def test_non_image_and_hidden_files_are_skipped_and_listed_in_one_note(tmp_path, capsys):
    names = [f"{t}.png" for t in range(6)]
    expected = _episode(tmp_path / "src", names)
    frames = tmp_path / "src" / "ep" / "frames"
    (frames / "Thumbs.db").write_bytes(b"\xd0\xcf\x11\xe0 not an image")
    (frames / ".DS_Store").write_bytes(b"\0\0\0\1Bud1")
    (frames / "notes.txt").write_text("camera 2, 30 fps")
    (frames / "._3.png").write_bytes(b"\0\5\26\7 AppleDouble")  # a macOS resource fork: hidden, not an image
    (frames / "raw").mkdir()
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nvae import: note: skipped 5 entries of frames/")
    for name in (".DS_Store", "._3.png", "Thumbs.db", "notes.txt", "raw"):
        assert str(Path("ep", "frames", name)) in err[0]
    assert np.array_equal(load(tmp_path / "data").frames[0], np.stack([expected[n] for n in names]))


def test_a_frames_folder_without_images_is_refused_naming_it(tmp_path, capsys):
    _episode(tmp_path / "src", ["0.png", "1.png"])
    frames = tmp_path / "src" / "ep" / "frames"
    for f in frames.iterdir():
        f.rename(f.with_suffix(".raw"))
    assert nvae("import", tmp_path / "src", "--out", tmp_path / "data") == 2
    err = capsys.readouterr().err.strip()
    assert f"{frames}: no image files" in err and "0.raw" in err and len(err.splitlines()) == 1
