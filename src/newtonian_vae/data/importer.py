"""Recorded robot episodes into the project's format (``nvae import``): frames and actions only.

A folder ``SRC`` holds ``meta.json`` with ``{"dt": seconds}`` and one subfolder per episode
(in natural order of their names: ``ep2`` before ``ep10``) with ``frames/`` (``T + 1`` image
files, all of one size, ordered by the number in their names: ``0.png, 1.png, ..., 10.png`` or
``frame_0000.png, ...``) and ``actions.npy`` or ``actions.csv`` (``T`` rows of ``du`` numbers;
``u_t`` is applied between frame ``t`` and frame ``t + 1``). Frame names that give no single
order (``a1.png`` beside ``b1.png``, ``01.png`` beside ``1.png``, a name without a number) are
refused, as are truncated or corrupt images and frames of another size than the first. Frames
are cropped (optional) and resized to 64x64. Recorded episodes carry no true state: ``states``
has zero columns, and commands that need the true state say so.
"""

from __future__ import annotations

import json
import re
import warnings
from itertools import pairwise
from pathlib import Path

import numpy as np

from ..errors import UserError
from .episodes import Episodes

#: Environment name of imported data (no simulator behind it).
RECORDED = "recorded"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".gif", ".tif", ".tiff", ".webp")
#: Larger frames are refused before they are decoded (an 8K frame has 33 million pixels).
MAX_FRAME_PIXELS = 50_000_000


def parse_crop(text: str | None) -> tuple[int, int, int, int] | None:
    if text is None:
        return None
    try:
        x0, y0, x1, y1 = (int(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"--crop must be x0,y0,x1,y1 in pixels, got {text!r}") from None
    if not (0 <= x0 < x1 and 0 <= y0 < y1):
        raise UserError(f"--crop must have 0 <= x0 < x1 and 0 <= y0 < y1, got {text!r}")
    return x0, y0, x1, y1


def to_frame(image, size: int = 64, crop: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """A PIL image -> uint8 ``(size, size, 3)``: RGB, cropped, resized with area averaging."""
    from PIL import Image

    image = image.convert("RGB")
    if crop is not None:
        if crop[2] > image.width or crop[3] > image.height:
            raise ValueError(f"--crop {','.join(map(str, crop))} exceeds the {image.width}x{image.height} frame")
        image = image.crop(crop)
    return np.asarray(image.resize((size, size), Image.Resampling.BOX), dtype=np.uint8)


def _read_dt(src: Path) -> float:
    meta = src / "meta.json"
    if not meta.exists():
        raise UserError(f'{meta}: missing (it gives the time step: {{"dt": seconds}})')
    try:
        dt = json.loads(meta.read_text())["dt"]
        dt = float(dt)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError):
        raise UserError(f"{meta}: needs a positive number 'dt' (seconds between frames)") from None
    if not (np.isfinite(dt) and dt > 0):
        raise UserError(f"{meta}: needs a positive number 'dt' (seconds between frames), got {dt}")
    return dt


def _read_actions(folder: Path) -> np.ndarray:
    npy, csv = folder / "actions.npy", folder / "actions.csv"
    try:
        if npy.exists():
            actions, source = np.load(npy, allow_pickle=False), npy
        elif csv.exists():
            actions, source = np.loadtxt(csv, delimiter=",", ndmin=2), csv
        else:
            raise UserError(f"{folder}: no actions.npy or actions.csv")
    except (ValueError, OSError) as e:
        bad = npy if npy.exists() else csv
        raise UserError(f"{bad}: not readable as a table of numbers ({type(e).__name__})") from None
    actions = np.asarray(actions, dtype=np.float32)
    if actions.ndim == 1:
        actions = actions[:, None]
    if actions.ndim != 2 or len(actions) == 0:
        raise UserError(f"{source}: should be T rows of du numbers, has shape {actions.shape}")
    if not np.isfinite(actions).all():
        raise UserError(f"{source}: has non-finite values")
    return actions


def _natural_key(name: str) -> list:
    """``"ep10"`` -> ``["ep", 10, ""]``: digit runs compare as numbers (``ep2`` before ``ep10``)."""
    return [int(t) if i % 2 else t for i, t in enumerate(re.split(r"(\d+)", name))]


def frame_order(frames_dir: Path, files: list[Path]) -> list[Path]:
    """``files`` ordered by the one number in which their names differ (``2.png`` before ``10.png``).

    Names must be equal except for that number: text that differs (``a1.png``, ``b1.png``), more
    than one number that differs (``ep1_0.png``, ``ep2_1.png``), the same number written twice
    (``01.png``, ``1.png``) or a name without a number give no single order and are refused.
    """
    if len(files) < 2:
        return list(files)
    parts = [re.split(r"(\d+)", f.name) for f in files]
    for f, p in zip(files, parts, strict=True):
        if len(p) == 1:
            raise UserError(
                f"{frames_dir}: frame name {f.name!r} holds no number; frames are ordered by the number in their names"
            )
    first = files[0].name
    for f, p in zip(files, parts, strict=True):
        if len(p) != len(parts[0]) or p[0::2] != parts[0][0::2]:
            raise UserError(
                f"{frames_dir}: frame names {first!r} and {f.name!r} differ in more than a number, so they give "
                "no order; name the frames by their index (0.png, 1.png, ...)"
            )
    varying = [i for i in range(1, len(parts[0]), 2) if len({p[i] for p in parts}) > 1]
    if len(varying) != 1:
        raise UserError(
            f"{frames_dir}: frame names differ in {len(varying)} numbers ({first!r}, {files[-1].name!r}), so they give "
            "no single order; name the frames by their index (0.png, 1.png, ...)"
        )
    i = varying[0]
    order = sorted(range(len(files)), key=lambda k: int(parts[k][i]))
    for a, b in pairwise(order):
        if int(parts[a][i]) == int(parts[b][i]):
            raise UserError(
                f"{frames_dir}: frame names {files[a].name!r} and {files[b].name!r} have the same number "
                f"{int(parts[a][i])}, so they give no order"
            )
    return [files[k] for k in order]


def _read_frame(f: Path, size: int, crop, first: tuple[Path, tuple[int, int]] | None):
    """One frame file -> ``(uint8 (size, size, 3), (width, height))``; a one-line :class:`UserError`
    naming ``f`` for a file that is not an image, is truncated or corrupt, is too large, or has
    another size than ``first`` (the first frame of the import)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(f) as image:
                width, height = image.size
                if width * height > MAX_FRAME_PIXELS:
                    raise UserError(
                        f"{f}: {width}x{height} pixels, more than the {MAX_FRAME_PIXELS:,} a frame may have"
                    )
                if first is not None and (width, height) != first[1]:
                    w0, h0 = first[1]
                    raise UserError(
                        f"{f}: {width}x{height} pixels, but {first[0]} has {w0}x{h0}; all frames need one size"
                    )
                if crop is not None and (crop[2] > width or crop[3] > height):
                    raise UserError(f"{f}: --crop {','.join(map(str, crop))} exceeds the {width}x{height} frame")
                image.verify()  # reads the whole file: a truncated or damaged one fails here
            with Image.open(f) as image:
                frame = to_frame(image, size, crop)
    except Image.DecompressionBombError:
        raise UserError(f"{f}: more pixels than the {MAX_FRAME_PIXELS:,} a frame may have") from None
    except UnidentifiedImageError:
        raise UserError(f"{f}: not an image file") from None
    except (OSError, SyntaxError, ValueError, EOFError) as e:
        reason = (str(e).splitlines() or [type(e).__name__])[0][:120]
        raise UserError(f"{f}: truncated or corrupt image ({reason})") from None
    return frame, (width, height)


def _read_frames(folder: Path, size: int, crop, first: tuple[Path, tuple[int, int]] | None):
    """``(frames (T + 1, size, size, 3), first)``: the frames of ``folder/frames`` in the order of
    :func:`frame_order`, and the first frame of the import with its size (all must match it)."""
    frames_dir = folder / "frames"
    if not frames_dir.is_dir():
        raise UserError(f"{folder}: no frames/ folder")
    files = [p for p in frames_dir.iterdir() if p.is_file() and not p.name.startswith(".")]
    out = []
    for f in frame_order(frames_dir, sorted(files)):
        frame, shape = _read_frame(f, size, crop, first)
        first = first or (f, shape)
        out.append(frame)
    return (np.stack(out) if out else np.zeros((0, size, size, 3), np.uint8)), first


def import_folder(src: Path, crop=None, length: int | None = None, size: int = 64) -> Episodes:
    """Every episode subfolder of ``src``; with ``length``, each cut into consecutive pieces of
    ``length`` steps (the rest dropped), so that episodes of different lengths fit one array."""
    src = Path(src)
    if not src.is_dir():
        raise UserError(f"{src}: no such folder")
    dt = _read_dt(src)
    folders = sorted(
        (p for p in src.iterdir() if p.is_dir() and not p.name.startswith(".")), key=lambda p: _natural_key(p.name)
    )
    if not folders:
        raise UserError(f"{src}: no episode subfolders (each holds frames/ and actions.npy or actions.csv)")
    episodes, first = [], None
    for folder in folders:
        actions = _read_actions(folder)
        frames, first = _read_frames(folder, size, crop, first)
        if len(frames) != len(actions) + 1:
            raise UserError(
                f"{folder}: {len(frames)} frames and {len(actions)} actions; an episode of T actions has T + 1 frames"
            )
        episodes.append((frames, actions))
    return _assemble(episodes, dt, length, src)


def _assemble(episodes: list, dt: float, length: int | None, src) -> Episodes:
    dims = {a.shape[1] for _, a in episodes}
    if len(dims) > 1:
        raise UserError(f"{src}: episodes have actions of different sizes {sorted(dims)}")
    if length is not None:
        if length < 2:
            raise UserError(f"--length must be at least 2 steps, got {length}")
        pieces = []
        for frames, actions in episodes:
            for k in range(len(actions) // length):
                pieces.append((frames[k * length : (k + 1) * length + 1], actions[k * length : (k + 1) * length]))
        if not pieces:
            raise UserError(f"--length {length}: longer than every episode")
        episodes = pieces
    steps = {len(a) for _, a in episodes}
    if len(steps) > 1:
        raise UserError(
            f"{src}: episodes of different lengths ({min(steps)} to {max(steps)} steps); "
            "pass --length L to cut them into pieces of L steps"
        )
    frames = np.stack([f for f, _ in episodes])
    actions = np.stack([a for _, a in episodes])
    states = np.zeros((*frames.shape[:2], 0))
    return Episodes(frames, actions, states, dt, RECORDED, 0)


def _minari_dataset(source: str):
    import minari
    from minari.dataset.minari_dataset import MinariDataset

    path = Path(source).resolve()  # minari joins a relative folder to itself
    if path.is_dir():
        data = path / "data" if (path / "data").is_dir() else path
        try:
            return MinariDataset(str(data))
        except (FileNotFoundError, ValueError, KeyError, OSError) as e:
            raise UserError(f"{source}: not a Minari dataset ({type(e).__name__})") from None
    try:
        return minari.load_dataset(source)
    except (FileNotFoundError, ValueError) as e:
        raise UserError(f"--minari {source}: no such local Minari dataset ({str(e).splitlines()[0][:120]})") from None


def import_minari(source: str, dt: float | None, crop=None, length: int | None = None, size: int = 64) -> Episodes:
    """Every episode of a Minari dataset (a local id or a dataset folder) whose observations are
    RGB images ``(H, W, 3)``; Minari stores no time step, so ``dt`` is given."""
    from PIL import Image

    if dt is None or not (np.isfinite(dt) and dt > 0):
        raise UserError("--dt: a Minari dataset stores no time step; give the seconds between frames, e.g. --dt 0.1")
    dataset = _minari_dataset(source)
    space = dataset.observation_space
    shape, dtype = getattr(space, "shape", None), getattr(space, "dtype", None)
    if shape is None or len(shape) != 3 or shape[-1] != 3 or dtype != np.uint8:
        raise UserError(f"{source}: observations are {space}, not RGB images (H, W, 3) of uint8")
    episodes = []
    for ep in dataset.iterate_episodes():
        obs, actions = np.asarray(ep.observations), np.asarray(ep.actions, dtype=np.float32)
        if actions.ndim == 1:
            actions = actions[:, None]
        if len(obs) != len(actions) + 1:
            raise UserError(f"{source}: episode {ep.id} has {len(obs)} observations and {len(actions)} actions")
        try:
            frames = np.stack([to_frame(Image.fromarray(o), size, crop) for o in obs])
        except ValueError as e:
            raise UserError(f"{source}: {e}") from None
        episodes.append((frames, actions))
    if not episodes:
        raise UserError(f"{source}: holds no episodes")
    return _assemble(episodes, dt, length, source)
