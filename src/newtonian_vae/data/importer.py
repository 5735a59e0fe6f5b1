"""Recorded robot episodes into the project's format (``nvae import``): frames and actions only.

A folder ``SRC`` holds ``meta.json`` with ``{"dt": seconds}`` and one subfolder per episode
(sorted by name) with ``frames/`` (image files sorted by name, ``T + 1`` of them, any size) and
``actions.npy`` or ``actions.csv`` (``T`` rows of ``du`` numbers; ``u_t`` is applied between
frame ``t`` and frame ``t + 1``). Frames are cropped (optional) and resized to 64x64. Recorded
episodes carry no true state: ``states`` has zero columns, and commands that need the true
state say so.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import UserError
from .episodes import Episodes

#: Environment name of imported data (no simulator behind it).
RECORDED = "recorded"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".gif", ".tif", ".tiff", ".webp")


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


def _read_frames(folder: Path, size: int, crop) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    frames_dir = folder / "frames"
    if not frames_dir.is_dir():
        raise UserError(f"{folder}: no frames/ folder")
    files = sorted(p for p in frames_dir.iterdir() if p.is_file() and not p.name.startswith("."))
    out = []
    for f in files:
        try:
            with Image.open(f) as image:
                out.append(to_frame(image, size, crop))
        except (UnidentifiedImageError, OSError):
            raise UserError(f"{f}: not an image file") from None
        except ValueError as e:
            raise UserError(f"{f}: {e}") from None
    return np.stack(out) if out else np.zeros((0, size, size, 3), np.uint8)


def import_folder(src: Path, crop=None, length: int | None = None, size: int = 64) -> Episodes:
    """Every episode subfolder of ``src``; with ``length``, each cut into consecutive pieces of
    ``length`` steps (the rest dropped), so that episodes of different lengths fit one array."""
    src = Path(src)
    if not src.is_dir():
        raise UserError(f"{src}: no such folder")
    dt = _read_dt(src)
    folders = sorted(p for p in src.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not folders:
        raise UserError(f"{src}: no episode subfolders (each holds frames/ and actions.npy or actions.csv)")
    episodes = []
    for folder in folders:
        actions = _read_actions(folder)
        frames = _read_frames(folder, size, crop)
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
