"""A LeRobot dataset (``LeRobotDataset``, ``codebase_version`` v2.0, v2.1 or v3.0) from a local folder into
the project's format (``nvae import SRC --lerobot``).

Layout read:

* ``meta/info.json``: ``codebase_version``, ``fps``, ``features`` (``{key: {"dtype", "shape", "names"}}``;
  cameras are features of dtype ``video``), ``chunks_size`` and the path templates ``data_path`` and
  ``video_path``.
* v2.x: ``meta/episodes.jsonl`` (one ``{"episode_index", "length", ...}`` per line); episode ``e`` is the
  table ``data/chunk-{e // chunks_size:03d}/episode_{e:06d}.parquet`` and one mp4 per camera,
  ``videos/chunk-{...}/{camera}/episode_{e:06d}.mp4``.
* v3.0: ``meta/episodes/chunk-*/file-*.parquet`` (one row per episode: ``episode_index``, ``length``,
  ``data/chunk_index``, ``data/file_index``, ``videos/{camera}/chunk_index``, ``.../file_index``,
  ``.../from_timestamp``, ``.../to_timestamp``); several episodes share one table (their rows picked by
  the ``episode_index`` column) and one mp4 per camera (their frames picked by time).

Frames and actions: LeRobot's row ``t`` holds frame ``t``, the state read with it and the action sent
after it, which moves the robot towards frame ``t + 1``. An episode of ``n`` rows therefore gives
``n`` frames and states and the first ``n - 1`` actions (``T = n - 1`` steps): the last row's action
leads to a frame that was not recorded and is dropped. ``dt`` is ``1 / fps``. The state feature, when
there is one, is kept in ``states`` (``(N, T + 1, ds)``) so that the latent can be scored against it;
without one ``states`` has zero columns, as for every recorded data set.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import UserError
from .episodes import Episodes
from .importer import _assemble, to_frame

#: ``codebase_version`` values read here.
VERSIONS = ("v2.0", "v2.1", "v3.0")
#: The feature kept as the state when ``--state-key`` is not given.
DEFAULT_STATE = "observation.state"
EXTRA = "pip install newtonian-vae[lerobot]"


def _libraries():
    """``(pyarrow.parquet, av)``, or a one-line :class:`UserError` naming the extra that installs them."""
    try:
        import av
        import pyarrow.parquet as pq
    except ImportError as e:
        raise UserError(
            f"--lerobot: reading a LeRobot dataset needs pyarrow and av ({e.name} missing): {EXTRA}"
        ) from None
    return pq, av


def _listing(keys) -> str:
    return ", ".join(keys) if keys else "none"


def read_info(src: Path) -> dict:
    """``meta/info.json`` checked for what the import reads (version, fps, features, path templates)."""
    path = src / "meta" / "info.json"
    if not path.is_file():
        raise UserError(f"{path}: missing (a LeRobot dataset folder holds meta/info.json, data/ and videos/)")
    try:
        info = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"{path}: not valid JSON ({type(e).__name__})") from None
    if not isinstance(info, dict):
        raise UserError(f"{path}: should hold one JSON object")
    version = info.get("codebase_version")
    if version not in VERSIONS:
        raise UserError(f"{path}: codebase_version {version!r}; this release reads {', '.join(VERSIONS)}")
    fps = info.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (np.isfinite(fps) and fps > 0):
        raise UserError(f"{path}: needs a positive number 'fps' (frames per second), got {fps!r}")
    features = info.get("features")
    if not isinstance(features, dict) or not all(isinstance(f, dict) for f in features.values()):
        raise UserError(f"{path}: needs 'features', an object of {{key: {{dtype, shape, names}}}}")
    for key in ("data_path", "video_path"):
        if not isinstance(info.get(key), str):
            raise UserError(f"{path}: needs the path template {key!r}")
    chunks = info.get("chunks_size", 1000)
    if isinstance(chunks, bool) or not isinstance(chunks, int) or chunks < 1:
        raise UserError(f"{path}: 'chunks_size' should be a positive integer, got {chunks!r}")
    return info


def _keys(info: dict, path: Path, camera, action_key, state_key) -> tuple[str, str, str | None]:
    """``(camera, action key, state key or None)``, each checked to be a feature of ``info``."""
    features = info["features"]
    cameras = [k for k, f in features.items() if f.get("dtype") == "video"]
    if camera is None:
        if len(cameras) != 1:
            raise UserError(
                f"{path}: {len(cameras)} cameras (video features): {_listing(cameras)}; pick one with --camera KEY"
                if cameras
                else f"{path}: no video feature (dtype 'video'); only cameras stored as mp4 are read"
            )
        camera = cameras[0]
    elif camera not in cameras:
        raise UserError(f"--camera {camera}: not a video feature of {path} (cameras: {_listing(cameras)})")
    numeric = [k for k, f in features.items() if f.get("dtype") not in ("video", "image", "string")]
    if action_key not in features:
        raise UserError(f"--action-key {action_key}: no such feature in {path} (features: {_listing(numeric)})")
    if state_key is None:
        state_key = DEFAULT_STATE if DEFAULT_STATE in features else None
    elif state_key not in features:
        raise UserError(f"--state-key {state_key}: no such feature in {path} (features: {_listing(numeric)})")
    return camera, action_key, state_key


def _episodes_v2(src: Path, info: dict, camera: str) -> list[dict]:
    """``[{index, length, data, video, rows: None, window: None}]`` from ``meta/episodes.jsonl``."""
    path = src / "meta" / "episodes.jsonl"
    if not path.is_file():
        raise UserError(f"{path}: missing (a v2 LeRobot dataset lists its episodes there)")
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            index, length = int(row["episode_index"]), int(row["length"])
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            raise UserError(f"{path}: line {n} is not an object with 'episode_index' and 'length'") from None
        chunk = index // info.get("chunks_size", 1000)
        try:
            data = info["data_path"].format(episode_chunk=chunk, episode_index=index)
            video = info["video_path"].format(episode_chunk=chunk, episode_index=index, video_key=camera)
        except (KeyError, IndexError, ValueError) as e:
            raise UserError(f"{src / 'meta' / 'info.json'}: path template names an unknown field ({e})") from None
        out.append({"index": index, "length": length, "data": src / data, "video": src / video, "window": None})
    return out


def _episodes_v3(src: Path, info: dict, camera: str, pq) -> list[dict]:
    """``[{index, length, data, video, window: (from, to) seconds}]`` from ``meta/episodes/*/*.parquet``."""
    folder = src / "meta" / "episodes"
    files = sorted(folder.glob("*/*.parquet"))
    if not files:
        raise UserError(
            f"{folder}: no episode tables (chunk-*/file-*.parquet; a v3.0 LeRobot dataset lists them there)"
        )
    v = f"videos/{camera}"
    columns = ["episode_index", "length", "data/chunk_index", "data/file_index"]
    columns += [f"{v}/chunk_index", f"{v}/file_index", f"{v}/from_timestamp", f"{v}/to_timestamp"]
    out = []
    for f in files:
        table = _read_table(pq, f)
        missing = [c for c in columns if c not in table.column_names]
        if missing:
            raise UserError(f"{f}: no column {missing[0]!r}")
        rows = {c: table.column(c).to_pylist() for c in columns}
        for k in range(table.num_rows):
            r = {c: rows[c][k] for c in columns}
            try:
                data = info["data_path"].format(chunk_index=r["data/chunk_index"], file_index=r["data/file_index"])
                video = info["video_path"].format(
                    video_key=camera, chunk_index=r[f"{v}/chunk_index"], file_index=r[f"{v}/file_index"]
                )
            except (KeyError, IndexError, ValueError) as e:
                raise UserError(f"{src / 'meta' / 'info.json'}: path template names an unknown field ({e})") from None
            window = (float(r[f"{v}/from_timestamp"]), float(r[f"{v}/to_timestamp"]))
            out.append(
                {
                    "index": int(r["episode_index"]),
                    "length": int(r["length"]),
                    "data": src / data,
                    "video": src / video,
                    "window": window,
                }
            )
    return sorted(out, key=lambda e: e["index"])


def _read_table(pq, path: Path, columns=None):
    """The parquet table at ``path`` (those of ``columns`` it has); a one-line :class:`UserError` naming it
    for a missing or unreadable file."""
    import pyarrow as pa

    if not path.is_file():
        raise UserError(f"{path}: missing")
    try:
        if columns is not None:
            names = pq.read_schema(path).names
            columns = [c for c in columns if c in names]
        return pq.read_table(path, columns=columns)
    except (pa.ArrowException, OSError) as e:
        reason = (str(e).splitlines() or [type(e).__name__])[0][:120]
        raise UserError(f"{path}: not a readable parquet table ({reason})") from None


def _column(table, key: str, path: Path, flag: str) -> np.ndarray:
    """Column ``key`` as float64 ``(rows, width)``: a list column gives one row of numbers per entry."""
    if key not in table.column_names:
        raise UserError(f"{path}: no column {key!r} ({flag})")
    try:
        values = np.asarray(table.column(key).to_pylist(), dtype=np.float64)
    except (TypeError, ValueError):
        raise UserError(f"{path}: column {key!r} is not rows of equally many numbers ({flag})") from None
    if values.ndim == 1:
        values = values[:, None]
    if values.ndim != 2:
        raise UserError(f"{path}: column {key!r} holds {values.shape[1:]} arrays per row, not vectors ({flag})")
    if not np.isfinite(values).all():
        raise UserError(f"{path}: column {key!r} has non-finite values ({flag})")
    return values


class _Video:
    """The frames of one mp4 at a time (resized on decoding): v3.0 episodes share a file."""

    def __init__(self, av, size: int, crop):
        self.av, self.size, self.crop = av, size, crop
        self.path, self.times, self.frames = None, None, None

    def frames_of(self, path: Path, window, fps: float) -> np.ndarray:
        """uint8 ``(n, size, size, 3)``: every frame of ``path``, or those whose time is in ``window``
        (``[from, to)`` seconds, each frame taken at its start, half a frame of slack)."""
        if path != self.path:
            self._decode(path, fps)
        if window is None:
            return self.frames
        half = 0.5 / fps
        keep = (self.times >= window[0] - half) & (self.times < window[1] - half)
        return self.frames[keep]

    def _decode(self, path: Path, fps: float) -> None:
        if not path.is_file():
            raise UserError(f"{path}: missing")
        times, frames = [], []
        try:
            with self.av.open(str(path)) as container:
                if not container.streams.video:
                    raise UserError(f"{path}: holds no video stream")
                stream = container.streams.video[0]
                for k, frame in enumerate(container.decode(stream)):
                    times.append(frame.time if frame.time is not None else k / fps)
                    frames.append(to_frame(frame.to_image(), self.size, self.crop))
        except self.av.FFmpegError as e:  # before ValueError, which FFmpeg's InvalidDataError also is
            raise UserError(f"{path}: not a readable video ({type(e).__name__})") from None
        except ValueError as e:  # --crop beyond the frame
            raise UserError(f"{path}: {e}") from None
        if not frames:
            raise UserError(f"{path}: holds no frames")
        order = np.argsort(times, kind="stable")
        self.path = path
        self.times = np.asarray(times)[order]
        self.frames = np.stack(frames)[order]


def import_lerobot(
    src,
    camera: str | None = None,
    action_key: str = "action",
    state_key: str | None = None,
    crop=None,
    length: int | None = None,
    size: int = 64,
) -> tuple[Episodes, dict]:
    """Every episode of the LeRobot dataset in folder ``src`` -> ``(Episodes, what was read)``.

    Frames ``(N, T + 1, size, size, 3)`` from ``camera``'s mp4s (the only camera when ``None``), actions
    ``(N, T, du)`` from ``action_key`` (each episode's last row's action dropped, see the module's
    docstring), states ``(N, T + 1, ds)`` from ``state_key`` (``observation.state`` when ``None`` and it
    exists, else zero columns), ``dt = 1 / fps``. ``length`` cuts episodes into pieces as for a folder.
    An episode whose video frames, table rows and listed length disagree is refused in one line.
    """
    pq, av = _libraries()
    src = Path(src)
    if not src.is_dir():
        raise UserError(f"{src}: no such folder")
    info = read_info(src)
    info_path = src / "meta" / "info.json"
    camera, action_key, state_key = _keys(info, info_path, camera, action_key, state_key)
    fps = float(info["fps"])
    v3 = info["codebase_version"] == "v3.0"
    listed = _episodes_v3(src, info, camera, pq) if v3 else _episodes_v2(src, info, camera)
    if not listed:
        raise UserError(f"{src}: lists no episodes")
    video = _Video(av, size, crop)
    columns = [action_key] + ([state_key] if state_key else []) + ["episode_index", "frame_index"]
    table, table_path, episodes = None, None, []
    for ep in listed:
        label = f"episode {ep['index']}"
        if ep["data"] != table_path:
            table_path = ep["data"]
            table = _read_table(pq, table_path, columns)
        rows = table
        if v3:
            if "episode_index" not in table.column_names:
                raise UserError(f"{table_path}: no column 'episode_index' (v3.0 tables hold several episodes)")
            index = np.asarray(table.column("episode_index").to_pylist())
            rows = table.take(np.flatnonzero(index == ep["index"]))
        if "frame_index" in rows.column_names:
            order = np.argsort(np.asarray(rows.column("frame_index").to_pylist()), kind="stable")
            rows = rows.take(order)
        actions = _column(rows, action_key, table_path, "--action-key").astype(np.float32)
        states = _column(rows, state_key, table_path, "--state-key") if state_key else np.zeros((rows.num_rows, 0))
        frames = video.frames_of(ep["video"], ep["window"], fps)
        if len(frames) != rows.num_rows:
            raise UserError(
                f"{label}: {len(frames)} video frames ({ep['video']}) but {rows.num_rows} table rows ({table_path}); "
                "LeRobot stores one row per frame"
            )
        if rows.num_rows != ep["length"]:
            raise UserError(
                f"{label}: {rows.num_rows} table rows ({table_path}) but the episode list gives length {ep['length']}"
            )
        if rows.num_rows < 2:
            raise UserError(f"{label}: {rows.num_rows} frame, so no step (an episode needs two frames or more)")
        episodes.append((frames, actions[:-1], f"{src} {label}", states))
    read = {"camera": camera, "action_key": action_key, "state_key": state_key, "version": info["codebase_version"]}
    return _assemble(episodes, 1.0 / fps, length, src), read
