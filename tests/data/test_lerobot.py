"""``nvae import SRC --lerobot``: a LeRobot dataset (v2.1 and v3.0 layouts, written here with pyarrow and
PyAV) into episodes: frames within the codec's error, actions and states exact, dt = 1 / fps, the
last row's action dropped, and one-line refusals."""

import builtins
import json

import numpy as np
import pytest

av = pytest.importorskip("av")
pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

from newtonian_vae.cli import main  # noqa: E402
from newtonian_vae.data.episodes import load  # noqa: E402

FPS, SIZE, STEPS = 10, 64, 12
CAMERA = "observation.images.top"


def nvae(*args) -> int:
    return main([str(a) for a in args])


def _frames(e: int, n: int = STEPS, size: int = SIZE) -> np.ndarray:
    """uint8 ``(n, size, size, 3)``: a grey background and a 16-pixel square moving with time."""
    out = np.full((n, size, size, 3), 60, dtype=np.uint8)
    for t in range(n):
        x, y = (4 + 3 * t + 5 * e) % (size - 16), (8 + 2 * t) % (size - 16)
        out[t, y : y + 16, x : x + 16] = (220, 80 + 40 * e, 40)
    return out


def _encode(path, frames: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w") as out:
        stream = out.add_stream("libx264", rate=FPS)
        stream.width, stream.height, stream.pix_fmt = frames.shape[2], frames.shape[1], "yuv420p"
        for t, image in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(image, format="rgb24")
            frame.pts = t
            out.mux(stream.encode(frame))
        out.mux(stream.encode(None))


def _table(e: int, n: int, start: int, actions, states) -> pa.Table:
    return pa.table(
        {
            "action": pa.array(actions.tolist(), pa.list_(pa.float32(), 2)),
            "observation.state": pa.array(states.tolist(), pa.list_(pa.float32(), 2)),
            "timestamp": pa.array(np.arange(n, dtype=np.float32) / FPS),
            "frame_index": pa.array(np.arange(n)),
            "episode_index": pa.array(np.full(n, e)),
            "index": pa.array(start + np.arange(n)),
            "task_index": pa.array(np.zeros(n, dtype=np.int64)),
        }
    )


def _features(cameras) -> dict:
    video = {"dtype": "video", "shape": [SIZE, SIZE, 3], "names": ["height", "width", "channels"]}
    features = {k: dict(video) for k in cameras}
    features["action"] = {"dtype": "float32", "shape": [2], "names": ["vx", "vy"]}
    features["observation.state"] = {"dtype": "float32", "shape": [2], "names": ["x", "y"]}
    for k in ("frame_index", "episode_index", "index", "task_index"):
        features[k] = {"dtype": "int64", "shape": [1], "names": None}
    features["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    return features


def write_lerobot(root, version="v2.1", episodes=3, steps=STEPS, cameras=(CAMERA,), seed=0):
    """A LeRobot dataset in ``root`` per the published layout; returns ``(frames, actions, states)`` lists,
    one ``(steps, ...)`` array per episode (one row per frame)."""
    rng = np.random.default_rng(seed)
    frames = [_frames(e, steps) for e in range(episodes)]
    actions = [rng.uniform(-1, 1, (steps, 2)).astype(np.float32) for _ in range(episodes)]
    states = [rng.uniform(-2, 2, (steps, 2)).astype(np.float32) for _ in range(episodes)]
    info = {
        "codebase_version": version,
        "robot_type": "test",
        "total_episodes": episodes,
        "total_frames": episodes * steps,
        "total_tasks": 1,
        "chunks_size": 1000,
        "fps": FPS,
        "splits": {"train": f"0:{episodes}"},
        "features": _features(cameras),
    }
    (root / "meta").mkdir(parents=True)
    if version == "v3.0":
        info["data_path"] = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
        info["video_path"] = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
        tables = [_table(e, steps, e * steps, actions[e], states[e]) for e in range(episodes)]
        (root / "data" / "chunk-000").mkdir(parents=True)
        pq.write_table(pa.concat_tables(tables), root / "data" / "chunk-000" / "file-000.parquet")
        for k in cameras:
            _encode(root / "videos" / k / "chunk-000" / "file-000.mp4", np.concatenate(frames))
        rows = {"episode_index": list(range(episodes)), "tasks": [["move"]] * episodes, "length": [steps] * episodes}
        rows |= {"data/chunk_index": [0] * episodes, "data/file_index": [0] * episodes}
        rows |= {"dataset_from_index": [e * steps for e in range(episodes)]}
        rows |= {"dataset_to_index": [(e + 1) * steps for e in range(episodes)]}
        for k in cameras:
            rows |= {f"videos/{k}/chunk_index": [0] * episodes, f"videos/{k}/file_index": [0] * episodes}
            rows |= {f"videos/{k}/from_timestamp": [e * steps / FPS for e in range(episodes)]}
            rows |= {f"videos/{k}/to_timestamp": [(e + 1) * steps / FPS for e in range(episodes)]}
        (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
        pq.write_table(pa.table(rows), root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    else:
        info["data_path"] = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
        info["video_path"] = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
        (root / "data" / "chunk-000").mkdir(parents=True)
        lines = []
        for e in range(episodes):
            table = _table(e, steps, e * steps, actions[e], states[e])
            pq.write_table(table, root / "data" / "chunk-000" / f"episode_{e:06d}.parquet")
            for k in cameras:
                _encode(root / "videos" / "chunk-000" / k / f"episode_{e:06d}.mp4", frames[e])
            lines.append(json.dumps({"episode_index": e, "tasks": ["move"], "length": steps}))
        (root / "meta" / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    return frames, actions, states


@pytest.mark.parametrize("version", ["v2.1", "v3.0"])
def test_import_keeps_actions_and_states_exactly_and_frames_within_the_codec_error(tmp_path, version, capsys):
    frames, actions, states = write_lerobot(tmp_path / "src", version)
    assert nvae("import", tmp_path / "src", "--lerobot", "--out", tmp_path / "data") == 0
    assert "states from observation.state (2 numbers)" in capsys.readouterr().out
    ep = load(tmp_path / "data")
    assert ep.frames.shape == (3, STEPS, SIZE, SIZE, 3) and ep.actions.shape == (3, STEPS - 1, 2)
    assert ep.dt == pytest.approx(0.1) and ep.env == "recorded"
    # row t's action moves frame t to frame t + 1: the last row's action is dropped, every frame is kept
    np.testing.assert_array_equal(ep.actions, np.stack([a[:-1] for a in actions]))
    np.testing.assert_array_equal(ep.states, np.stack(states).astype(np.float64))
    error = np.abs(ep.frames.astype(float) - np.stack(frames).astype(float)).mean() / 255
    print(f"mean abs frame error {error * 255:.2f}/255")
    assert error < 8 / 255, error
    # each frame is nearest to its own original: none shifted within or across episodes
    flat = np.stack(frames).reshape(-1, SIZE * SIZE * 3).astype(float)
    got = ep.frames.reshape(-1, SIZE * SIZE * 3).astype(float)
    nearest = np.argmin(((got[:, None] - flat[None]) ** 2).sum(-1), axis=1)
    np.testing.assert_array_equal(nearest, np.arange(len(flat)))


def test_camera_choice_resize_and_no_state(tmp_path, capsys):
    src = tmp_path / "src"
    frames, _, _ = write_lerobot(src, cameras=("observation.images.top", "observation.images.wrist"), episodes=2)
    err = _refused(capsys, "import", src, "--lerobot", "--out", tmp_path / "a")
    assert "2 cameras (video features): observation.images.top, observation.images.wrist; pick one with --camera" in err
    info = json.loads((src / "meta" / "info.json").read_text())
    del info["features"]["observation.state"]
    (src / "meta" / "info.json").write_text(json.dumps(info))
    args = ("--lerobot", "--camera", "observation.images.wrist", "--image-size", 32)
    assert nvae("import", src, *args, "--out", tmp_path / "b") == 0
    ep = load(tmp_path / "b")
    assert ep.frames.shape == (2, STEPS, 32, 32, 3) and ep.states.shape == (2, STEPS, 0)
    small = np.stack(frames).reshape(2, STEPS, 32, 2, 32, 2, 3).mean(axis=(3, 5))
    assert np.abs(ep.frames - small).mean() < 8


def test_length_cuts_episodes_with_their_states(tmp_path):
    _, actions, states = write_lerobot(tmp_path / "src", episodes=2)
    assert nvae("import", tmp_path / "src", "--lerobot", "--length", 5, "--out", tmp_path / "data") == 0
    ep = load(tmp_path / "data")
    assert ep.actions.shape == (4, 5, 2) and ep.states.shape == (4, 6, 2)
    np.testing.assert_array_equal(ep.actions[1], actions[0][5:10])
    np.testing.assert_array_equal(ep.states[1], states[0][5:11])


def _refused(capsys, *args) -> str:
    assert nvae(*args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


@pytest.mark.parametrize("version", ["v2.1", "v3.0"])
def test_refusals_are_one_line_and_write_nothing(tmp_path, capsys, version):
    src, out = tmp_path / "src", tmp_path / "data"
    write_lerobot(src, version, episodes=2)
    err = _refused(capsys, "import", src, "--lerobot", "--camera", "observation.images.side", "--out", out)
    assert "--camera observation.images.side: not a video feature" in err and CAMERA in err
    err = _refused(capsys, "import", src, "--lerobot", "--action-key", "action.joint", "--out", out)
    assert "--action-key action.joint: no such feature" in err
    err = _refused(capsys, "import", src, "--lerobot", "--crop", "0,0,80,40", "--out", out)
    assert "--crop 0,0,80,40 exceeds the 64x64 frame" in err and ".mp4" in err
    # a frame/row count mismatch: one row fewer in episode 1's table
    if version == "v3.0":
        data = src / "data" / "chunk-000" / "file-000.parquet"
        table = pq.read_table(data)
        pq.write_table(table.slice(0, table.num_rows - 1), data)
    else:
        data = src / "data" / "chunk-000" / "episode_000001.parquet"
        pq.write_table(pq.read_table(data).slice(0, STEPS - 1), data)
    err = _refused(capsys, "import", src, "--lerobot", "--out", out)
    assert f"episode 1: {STEPS} video frames" in err and f"but {STEPS - 1} table rows" in err
    video = next((src / "videos").rglob("*.mp4"))
    video.write_bytes(video.read_bytes()[:100])
    err = _refused(capsys, "import", src, "--lerobot", "--out", out)
    assert f"{video}: not a readable video" in err
    (src / "meta" / "info.json").unlink()
    err = _refused(capsys, "import", src, "--lerobot", "--out", out)
    assert "meta/info.json: missing" in err
    assert not out.exists()


def test_flags_that_need_lerobot_and_a_missing_extra(tmp_path, capsys, monkeypatch):
    write_lerobot(tmp_path / "src", episodes=2)
    err = _refused(capsys, "import", tmp_path / "src", "--camera", CAMERA, "--out", tmp_path / "d")
    assert "--camera goes with --lerobot" in err
    err = _refused(capsys, "import", tmp_path / "src", "--lerobot", "--dt", 0.1, "--out", tmp_path / "d")
    assert "--dt goes with --minari" in err
    real = builtins.__import__

    def without_av(name, *args, **kwargs):
        if name == "av":
            raise ImportError("No module named 'av'", name="av")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", without_av)
    err = _refused(capsys, "import", tmp_path / "src", "--lerobot", "--out", tmp_path / "d")
    assert "needs pyarrow and av (av missing): pip install newtonian-vae[lerobot]" in err


@pytest.mark.slow
def test_imported_lerobot_data_train(tmp_path):
    write_lerobot(tmp_path / "src", episodes=3, steps=24)
    assert nvae("import", tmp_path / "src", "--lerobot", "--out", tmp_path / "data") == 0
    run = tmp_path / "run"
    assert nvae("train", tmp_path / "data", "--out", run, "--epochs", 1, "--no-progress") == 0
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert rows and np.isfinite(rows[-1]["loss"])
    # the kept observation.state scores the latent: one correlation per state coordinate
    assert {"corr_0", "corr_1"} <= set(rows[-1]) and all(np.isfinite(rows[-1][k]) for k in ("corr_0", "corr_1"))
