"""Recorded robot episodes into the project's format (``nvae import``): frames and actions only.

A folder ``SRC`` holds ``meta.json`` with ``{"dt": seconds}`` and one subfolder per episode
(in natural order of their names: ``ep2`` before ``ep10``) with ``frames/`` (``T + 1`` image
files, all of one size, ordered by the number in their names: ``0.png, 1.png, ..., 10.png`` or
``frame_0000.png, ...``) and ``actions.npy`` or ``actions.csv`` (``T`` rows of ``du`` numbers).
Frame names that give no single order (``a1.png`` beside ``b1.png``, ``01.png`` beside ``1.png``,
a name without a number) are refused, as are truncated or corrupt images and frames of another
size than the first. Frames are cropped (optional) and resized to 64x64. Recorded episodes carry
no true state: ``states`` has zero columns, and commands that need the true state say so.

Frame numbers and actions: the first frame number of an episode is its start (``1.png, ...,
11.png`` is as good as ``0.png, ..., 10.png``), and action row ``k`` is applied between frame
numbers ``first + k`` and ``first + k + 1``: an episode whose frame numbers run from ``first`` to
``last`` has ``last - first`` actions. A gap in the frame numbers (0-4, 6-12) is refused, naming the
missing numbers, since the frames after it would pair with the wrong actions. With
``split_at_gaps`` (``--split-at-gaps``) each run of consecutive numbers becomes an episode of its
own with the actions inside it; the actions that touch a missing frame (rows 4 and 5 for a missing
frame 5) are dropped, and a run of one frame (no action inside it) is dropped too.

Files in ``frames/`` that are hidden (``.DS_Store``, ``._0.png``) or whose extension is not an
image format read here (:data:`IMAGE_SUFFIXES`: ``Thumbs.db``, ``notes.txt``) and subfolders are
skipped and listed in one note; a corrupt file with an image extension is refused.
"""

from __future__ import annotations

import json
import re
import sys
import warnings
import zipfile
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


def _read_actions(folder: Path) -> tuple[np.ndarray, Path]:
    """``(actions (T, du) float32, the file they came from)``; a one-line :class:`UserError` naming
    the file for one that is missing, unreadable, not a table of real numbers, empty or non-finite."""
    npy, csv = folder / "actions.npy", folder / "actions.csv"
    if not npy.exists() and not csv.exists():
        raise UserError(f"{folder}: no actions.npy or actions.csv")
    source = npy if npy.exists() else csv
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # loadtxt warns of an empty file; it is refused below
            if source == npy:
                # memory-mapped, then copied: a header that claims more data than the file holds is
                # refused instead of allocated
                loaded = np.load(npy, mmap_mode="r", allow_pickle=False)
                if isinstance(loaded, np.lib.npyio.NpzFile):
                    loaded.close()
                    raise UserError(f"{npy}: a .npz archive, not one array (save it with np.save)")
                actions = np.array(loaded)
            else:
                actions = np.loadtxt(csv, delimiter=",", ndmin=2)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise UserError(f"{source}: not readable as a table of numbers ({type(e).__name__})") from None
    if actions.dtype.kind not in "biuf":
        raise UserError(f"{source}: holds {actions.dtype} values, not a table of real numbers")
    with np.errstate(over="ignore"):  # beyond float32's range: inf, refused below
        actions = np.asarray(actions, dtype=np.float32)
    if actions.ndim == 1:
        actions = actions[:, None]
    if actions.ndim != 2 or actions.size == 0:
        raise UserError(f"{source}: should be T rows of du numbers, has shape {actions.shape}")
    if not np.isfinite(actions).all():
        raise UserError(f"{source}: has non-finite values (or values beyond float32's range)")
    return actions, source


def _natural_key(name: str) -> list:
    """``"ep10"`` -> ``["ep", 10, ""]``: digit runs compare as numbers (``ep2`` before ``ep10``)."""
    return [int(t) if i % 2 else t for i, t in enumerate(re.split(r"(\d+)", name))]


def frame_numbers(frames_dir: Path, files: list[Path]) -> list[tuple[int, Path]]:
    """``[(number, file)]`` ordered by the one number in which the names differ (``2.png`` before
    ``10.png``); a lone file gets the last number in its name (0 if none).

    Names must be equal except for that number: text that differs (``a1.png``, ``b1.png``), more
    than one number that differs (``ep1_0.png``, ``ep2_1.png``), the same number written twice
    (``01.png``, ``1.png``) or a name without a number give no single order and are refused.
    """
    parts = [re.split(r"(\d+)", f.name) for f in files]
    if len(files) < 2:
        return [(int(p[-2]) if len(p) > 1 else 0, f) for f, p in zip(files, parts, strict=True)]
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
    return [(int(parts[k][i]), files[k]) for k in order]


def frame_order(frames_dir: Path, files: list[Path]) -> list[Path]:
    """``files`` in the order of :func:`frame_numbers`."""
    return [f for _, f in frame_numbers(frames_dir, files)]


def _ranges(numbers: list[int], limit: int = 8) -> str:
    """The numbers missing between the first and last of sorted ``numbers``, compactly:
    ``[0, 1, 4, 6]`` -> ``"2-3, 5"`` (the first ``limit`` gaps, then a count)."""
    gaps = [(a + 1, b - 1) for a, b in pairwise(numbers) if b - a > 1]
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in gaps[:limit])
    if len(gaps) > limit:
        text += f", ... ({len(gaps)} gaps, {sum(b - a + 1 for a, b in gaps)} numbers in all)"
    return text


def _listing(paths: list, limit: int = 8) -> str:
    text = ", ".join(str(p) for p in paths[:limit])
    return text + (f", ... ({len(paths) - limit} more)" if len(paths) > limit else "")


def _frame_files(folder: Path) -> tuple[Path, list[tuple[int, Path]], list[Path]]:
    """``(frames_dir, [(number, image file)] in order, skipped)``: hidden entries, subfolders and
    files whose extension is not in :data:`IMAGE_SUFFIXES` are skipped, not read."""
    frames_dir = folder / "frames"
    if not frames_dir.is_dir():
        raise UserError(f"{folder}: no frames/ folder")
    images, skipped = [], []
    for p in sorted(frames_dir.iterdir()):
        image = not p.name.startswith(".") and p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
        (images if image else skipped).append(p)
    if not images:
        raise UserError(
            f"{frames_dir}: no image files ({' '.join(IMAGE_SUFFIXES)})"
            + (f"; skipped {_listing([p.name for p in skipped], 4)}" if skipped else "")
        )
    return frames_dir, frame_numbers(frames_dir, images), skipped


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


def _emit(notes: list[str] | None, text: str) -> None:
    if notes is None:
        print(f"note: {text}", file=sys.stderr)
    else:
        notes.append(text)


def import_folder(
    src: Path,
    crop=None,
    length: int | None = None,
    size: int = 64,
    split_at_gaps: bool = False,
    notes: list[str] | None = None,
) -> Episodes:
    """Every episode subfolder of ``src`` (frames ``(N, T + 1, size, size, 3)``, actions
    ``(N, T, du)``); with ``length``, each cut into consecutive pieces of ``length`` steps (the rest
    dropped), so that episodes of different lengths fit one array. A gap in an episode's frame
    numbers is refused, or with ``split_at_gaps`` starts a new episode (see the module's docstring).
    What was skipped or split is said in one line each, appended to ``notes`` (printed to stderr
    when ``notes`` is None)."""
    src = Path(src)
    if not src.is_dir():
        raise UserError(f"{src}: no such folder")
    dt = _read_dt(src)
    folders = sorted(
        (p for p in src.iterdir() if p.is_dir() and not p.name.startswith(".")), key=lambda p: _natural_key(p.name)
    )
    if not folders:
        raise UserError(f"{src}: no episode subfolders (each holds frames/ and actions.npy or actions.csv)")
    episodes, first, skipped, splits, lone = [], None, [], [], 0
    for folder in folders:
        actions, actions_file = _read_actions(folder)
        frames_dir, numbered, skip = _frame_files(folder)
        skipped += [p.relative_to(src) for p in skip]
        numbers = [n for n, _ in numbered]
        n0, n1 = numbers[0], numbers[-1]
        gap = n1 - n0 + 1 != len(numbers)
        if gap and not split_at_gaps:
            raise UserError(
                f"{frames_dir}: missing frame numbers {_ranges(numbers)} (frames {n0} to {n1}); the frames after a "
                "gap would pair with the wrong actions (pass --split-at-gaps to start a new episode at each gap)"
            )
        if len(actions) != n1 - n0:
            if not gap:
                raise UserError(
                    f"{folder}: {len(numbers)} frames and {len(actions)} actions (frames/, {actions_file.name}); "
                    "an episode of T actions has T + 1 frames"
                )
            raise UserError(
                f"{actions_file}: {len(actions)} actions, but frame numbers {n0} to {n1} need {n1 - n0} "
                f"(action k between frames {n0} + k and {n0} + k + 1, gaps included)"
            )
        frames = []
        for _, f in numbered:
            frame, shape = _read_frame(f, size, crop, first)
            first = first or (f, shape)
            frames.append(frame)
        frames = np.stack(frames)
        if not gap:
            episodes.append((frames, actions, str(folder)))
            continue
        starts = [0] + [k for k in range(1, len(numbers)) if numbers[k] != numbers[k - 1] + 1] + [len(numbers)]
        runs = []
        for i, j in pairwise(starts):
            a, b = numbers[i], numbers[j - 1]
            runs.append(f"{a}-{b}" if b > a else f"{a}")
            if j - i < 2:
                lone += 1
                continue
            episodes.append((frames[i:j], actions[a - n0 : b - n0], f"{folder} (frames {a}-{b})"))
        kept = sum(numbers[j - 1] - numbers[i] for i, j in pairwise(starts))  # actions inside the runs
        splits.append((f"{folder.relative_to(src)} frames {' '.join(runs)}", (n1 - n0) - kept))
    if skipped:
        _emit(
            notes,
            f"skipped {len(skipped)} entr{'y' if len(skipped) == 1 else 'ies'} of frames/ that are hidden or not "
            f"images read here ({' '.join(IMAGE_SUFFIXES)}): {_listing(skipped)}",
        )
    if splits:
        dropped = sum(d for _, d in splits)
        _emit(
            notes,
            f"split at gaps in the frame numbers: {_listing([f for f, _ in splits], 4)}; "
            f"{dropped} action{'' if dropped == 1 else 's'} touching a missing frame and {lone} one-frame "
            f"run{'' if lone == 1 else 's'} dropped",
        )
    if not episodes:
        raise UserError(f"{src}: no run of two or more consecutive frame numbers, so no episode of a step or more")
    return _assemble(episodes, dt, length, src)


def _assemble(episodes: list, dt: float, length: int | None, src) -> Episodes:
    """``[(frames (T + 1, H, W, 3), actions (T, du), label[, states (T + 1, ds)])]`` -> :class:`Episodes`;
    ``label`` names the episode in errors; without states (recorded data) ``states`` has zero columns."""
    episodes = [e if len(e) == 4 else (*e, np.zeros((len(e[0]), 0))) for e in episodes]
    dims = [a.shape[1] for _, a, _, _ in episodes]
    if len(set(dims)) > 1:
        k = next(k for k, d in enumerate(dims) if d != dims[0])
        raise UserError(
            f"{episodes[k][2]}: actions of {dims[k]} numbers, but {episodes[0][2]} has {dims[0]}; "
            "all episodes need one action size"
        )
    if length is not None:
        if length < 2:
            raise UserError(f"--length must be at least 2 steps, got {length}")
        pieces = []
        for frames, actions, label, states in episodes:
            for k in range(len(actions) // length):
                window = slice(k * length, (k + 1) * length + 1)
                pieces.append((frames[window], actions[k * length : (k + 1) * length], label, states[window]))
        if not pieces:
            raise UserError(f"--length {length}: longer than every episode")
        episodes = pieces
    steps = [len(a) for _, a, _, _ in episodes]
    if len(set(steps)) > 1:
        short, long = int(np.argmin(steps)), int(np.argmax(steps))
        raise UserError(
            f"{src}: episodes of different lengths ({episodes[short][2]}: {steps[short]} steps, "
            f"{episodes[long][2]}: {steps[long]}); pass --length L to cut them into pieces of L steps"
        )
    sizes = [s.shape[1] for _, _, _, s in episodes]
    if len(set(sizes)) > 1:
        k = next(k for k, d in enumerate(sizes) if d != sizes[0])
        raise UserError(
            f"{episodes[k][2]}: states of {sizes[k]} numbers, but {episodes[0][2]} has {sizes[0]}; "
            "all episodes need one state size"
        )
    frames = np.stack([f for f, _, _, _ in episodes])
    actions = np.stack([a for _, a, _, _ in episodes])
    states = np.stack([s for _, _, _, s in episodes]).astype(np.float64)
    return Episodes(frames, actions, states, dt, RECORDED, 0)


def _minari_dataset(source: str):
    """A Minari dataset from a folder or a local id; a one-line :class:`UserError` of our own for
    neither (not the library's advice to download)."""
    from minari.dataset.minari_dataset import MinariDataset
    from minari.storage.datasets_root_dir import get_dataset_path

    path = Path(source).resolve()  # minari joins a relative folder to itself
    if path.is_dir():
        data = path / "data" if (path / "data").is_dir() else path
    else:
        try:
            data = get_dataset_path(source) / "data"
        except (ValueError, TypeError, OSError):
            data = None
        if data is None or not data.is_dir():
            raise UserError(
                f"--minari {source}: no such folder and no local Minari dataset with this id "
                f"(in {get_dataset_path()}; set MINARI_DATASETS_PATH to look elsewhere)"
            )
    try:
        return MinariDataset(str(data))
    except (FileNotFoundError, ValueError, KeyError, OSError) as e:
        raise UserError(f"--minari {source}: not a Minari dataset ({type(e).__name__})") from None


def import_minari(source: str, dt: float | None, crop=None, length: int | None = None, size: int = 64) -> Episodes:
    """Every episode of a Minari dataset (a local id or a dataset folder) whose observations are
    RGB images ``(H, W, 3)``; Minari stores no time step, so ``dt`` is given."""
    from PIL import Image

    if dt is None:
        raise UserError("--dt: a Minari dataset stores no time step; give the seconds between frames, e.g. --dt 0.1")
    if not (np.isfinite(dt) and dt > 0):
        raise UserError(f"--dt must be positive (seconds between frames), got {dt:g}")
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
            raise UserError(f"{source}: episode {ep.id}: {e}") from None
        episodes.append((frames, actions, f"{source} episode {ep.id}"))
    if not episodes:
        raise UserError(f"{source}: holds no episodes")
    return _assemble(episodes, dt, length, source)
