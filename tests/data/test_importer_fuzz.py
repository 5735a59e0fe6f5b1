"""Property-based tests of ``nvae import`` from a folder (Hypothesis): random layouts of episode
folders, frame numbers (starts, gaps, padding, prefixes), image formats and sizes, hidden and
non-image files, corrupt frames and action files (.npy / .csv, right and wrong lengths) are written
to a temporary folder, and the import is either exact or a one-line :class:`UserError`.

Exact: every frame equals the written file's pixels after the resize to 64x64 (sizes 16, 32 and
64 are integer upscales, compared bit for bit; 128 is a 2x2 area average, compared within 1 of
the mean since the resize rounds in fixed point), every action row equals the written one, and the
episodes are the runs of consecutive frame numbers expected (with ``split_at_gaps``) cut by
``length``. The expected outcome is computed from the layout alone, not from the importer.
"""

import re
import tempfile
from itertools import pairwise
from pathlib import Path

import numpy as np
from hypothesis import event, example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from PIL import Image

from newtonian_vae.data.importer import _ranges, _read_actions, frame_numbers, import_folder
from newtonian_vae.errors import UserError
from tests.fuzz import examples

SIZES = (16, 32, 64, 128)
#: extension -> PIL format; JPEG and WebP are lossy, so frames are compared with the file as decoded
FORMATS = {".png": "PNG", ".PNG": "PNG", ".bmp": "BMP", ".tiff": "TIFF", ".jpg": "JPEG", ".webp": "WEBP"}
FRAME_NAMES = ("{}", "{:05d}", "frame_{}", "cam0_t{}_rgb", "img-{:03d}")
FOLDER_NAMES = ("ep{}", "episode_{:03d}", "run-{}", "{}")
#: entries of frames/ that are skipped (hidden or not an image format read) and one that is refused
SKIPPED = ("Thumbs.db", ".DS_Store", "notes.txt", "._0.png", "meta.yaml", "raw/")
REFUSED_EXTRA = "preview.png"  # an image without a frame number


@st.composite
def episodes(draw, frames: int, gaps: bool):
    n = draw(st.sampled_from([frames] * 5 + [1, 2, 3, 8]))  # frames present: mostly the source's
    start = draw(st.sampled_from([0, 0, 1, 7]) | st.integers(0, 10**6))
    step = st.sampled_from([1, 1, 1, 2, 4] if gaps else [1] * 20 + [2])  # between frame numbers
    steps = draw(st.lists(step, min_size=n - 1, max_size=n - 1))
    numbers = [start + sum(steps[:k]) for k in range(n)]
    return {
        "numbers": numbers,
        "name": draw(st.sampled_from(FRAME_NAMES)),
        "ext": draw(st.sampled_from(sorted(FORMATS))),
        "rows": draw(st.sampled_from(["span"] * 15 + ["present", "one more", "one fewer"])),
        "csv": draw(st.booleans()),
        "du": draw(st.sampled_from([None] * 19 + [4])),  # None: the source's
        "extras": draw(st.lists(st.sampled_from(SKIPPED), unique=True, max_size=3)),
        "refused_extra": draw(st.sampled_from([False] * 29 + [True])),
        "corrupt": draw(st.sampled_from([None] * 26 + ["text", "truncated"])),
        "corrupt_at": draw(st.integers(0, n - 1)),
        "odd_size": draw(st.sampled_from([False] * 29 + [True])),
    }


@st.composite
def layouts(draw):
    count, frames, gaps = draw(st.integers(1, 3)), draw(st.integers(2, 8)), draw(st.booleans())
    return {
        "episodes": draw(st.lists(episodes(frames, gaps), min_size=count, max_size=count)),
        "folders": draw(st.lists(st.integers(0, 120), min_size=count, max_size=count, unique=True)),
        "folder_name": draw(st.sampled_from(FOLDER_NAMES)),
        "size": draw(st.sampled_from(SIZES)),
        "du": draw(st.integers(1, 3)),
        "split": draw(st.booleans()),
        "length": draw(st.sampled_from([None, 1, 2, 2, 3, 3])),
        "stray": draw(st.booleans()),  # a hidden folder and a file beside the episodes (not episodes)
        "seed": draw(st.integers(0, 2**32 - 1)),
    }


def _resized(decoded: np.ndarray) -> np.ndarray:
    """What the importer's 64x64 area resize gives (float; exact for upscales, the mean for 128)."""
    s = decoded.shape[0]
    if s <= 64:
        k = 64 // s
        return np.repeat(np.repeat(decoded, k, 0), k, 1).astype(float)
    k = s // 64
    return decoded.reshape(64, k, 64, k, 3).astype(float).mean((1, 3))


def _write(root: Path, layout) -> tuple[list, list[Path], Path | None]:
    """Writes ``layout`` under ``root``; returns per episode (in the importer's order) ``(spec,
    numbers, frames {number: expected 64x64 float}, actions as written)``, the skipped entries, and
    the corrupt file if there is exactly one."""
    rng = np.random.default_rng(layout["seed"])
    (root / "meta.json").write_text('{"dt": 0.05}')
    if layout["stray"]:
        (root / ".cache").mkdir()
        (root / "README.txt").write_text("recorded on the lab robot")
    out, skipped, corrupt = [], [], []
    order = sorted(range(len(layout["episodes"])), key=lambda e: layout["folders"][e])
    for e in order:
        spec = layout["episodes"][e]
        folder = root / layout["folder_name"].format(layout["folders"][e])
        frames_dir = folder / "frames"
        frames_dir.mkdir(parents=True)
        expected = {}
        size = layout["size"]
        for k, n in enumerate(spec["numbers"]):
            s = [x for x in SIZES if x != size][n % 3] if spec["odd_size"] and k == len(spec["numbers"]) - 1 else size
            f = frames_dir / (spec["name"].format(n) + spec["ext"])
            Image.fromarray(rng.integers(0, 256, (s, s, 3), dtype=np.uint8)).save(f, FORMATS[spec["ext"]])
            with Image.open(f) as im:
                expected[n] = _resized(np.asarray(im.convert("RGB")))
            if spec["corrupt"] and k == spec["corrupt_at"]:
                data = f.read_bytes()
                f.write_bytes(b"not a picture" if spec["corrupt"] == "text" else data[: len(data) // 3])
                corrupt.append(f)
        for name in spec["extras"]:
            if name.endswith("/"):
                (frames_dir / name).mkdir()
            else:
                (frames_dir / name).write_bytes(bytes(rng.integers(0, 256, 40, dtype=np.uint8)))
            skipped.append(frames_dir / name.rstrip("/"))
        if spec["refused_extra"]:
            Image.fromarray(np.zeros((size, size, 3), np.uint8)).save(frames_dir / REFUSED_EXTRA)
        numbers = spec["numbers"]
        span = numbers[-1] - numbers[0]
        rows = {"span": span, "present": len(numbers) - 1, "one more": span + 1, "one fewer": span - 1}[spec["rows"]]
        du = spec["du"] or layout["du"]
        actions = rng.uniform(-1, 1, (max(rows, 0), du)).astype(np.float32)
        if spec["csv"]:
            np.savetxt(folder / "actions.csv", actions, delimiter=",", fmt="%.9g")  # float32 round-trips
        else:
            np.save(folder / "actions.npy", actions)
        out.append((spec, numbers, expected, actions))
    return out, skipped, corrupt[0] if len(corrupt) == 1 else None


def _expected(layout, written) -> tuple[list | None, list[str]]:
    """``([(frames, actions)] of the import, [])`` or ``(None, reasons)`` for a layout to refuse."""
    reasons = []
    for spec, numbers, _, actions in written:
        gap = numbers[-1] - numbers[0] + 1 != len(numbers)
        reasons += ["corrupt"] * bool(spec["corrupt"]) + ["unnumbered image"] * spec["refused_extra"]
        reasons += ["another size"] * spec["odd_size"] + ["gap"] * (gap and not layout["split"])
        if len(actions) != numbers[-1] - numbers[0] or len(actions) == 0:
            reasons.append("action count")
    if len({a.shape[1] for *_, a in written}) > 1:
        reasons.append("action sizes")
    if reasons:
        return None, reasons
    episodes = []
    for _, numbers, frames, actions in written:
        cuts = [0] + [k for k in range(1, len(numbers)) if numbers[k] != numbers[k - 1] + 1] + [len(numbers)]
        for i, j in pairwise(cuts):
            if j - i >= 2:
                a, b = numbers[i], numbers[j - 1]
                episodes.append((np.stack([frames[n] for n in numbers[i:j]]), actions[a - numbers[0] : b - numbers[0]]))
    if not episodes:
        return None, ["no episode"]
    length = layout["length"]
    if length is not None:
        if length < 2:
            return None, ["length"]
        episodes = [
            (f[k * length : (k + 1) * length + 1], a[k * length : (k + 1) * length])
            for f, a in episodes
            for k in range(len(a) // length)
        ]
        if not episodes:
            return None, ["length"]
    if len({len(a) for _, a in episodes}) > 1:
        return None, ["lengths"]
    return episodes, []


def _missing(numbers: list[int]) -> str:
    missing = sorted(set(range(numbers[0], numbers[-1] + 1)) - set(numbers))
    runs, out = [], []
    for m in missing:
        if runs and m == runs[-1][1] + 1:
            runs[-1][1] = m
        else:
            runs.append([m, m])
    for a, b in runs:
        out.append(f"{a}" if a == b else f"{a}-{b}")
    return ", ".join(out)


def _ep(numbers, **changes):
    spec = dict(name="{}", ext=".png", rows="span", csv=False, du=None, extras=[], refused_extra=False)
    return {**spec, "corrupt": None, "corrupt_at": 0, "odd_size": False, "numbers": numbers, **changes}


#: always tried: a split at gaps that imports (frames 3-5 and 7-9, a lone 11; skipped files beside)
SPLIT = dict(folder_name="ep{}", size=32, du=2, split=True, length=2, stray=True, seed=5, folders=[2, 10])
SPLIT["episodes"] = [_ep([3, 4, 5, 7, 8, 9, 11], extras=["Thumbs.db", "._0.png"]), _ep([0, 1, 2], csv=True)]


@examples(100)
@example(SPLIT)
@example({**SPLIT, "split": False})
@given(layouts())
def test_an_import_is_exact_or_a_one_line_refusal(layout):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        written, skipped, corrupt = _write(root, layout)
        want, reasons = _expected(layout, written)
        notes = []
        try:
            got = import_folder(root, length=layout["length"], split_at_gaps=layout["split"], notes=notes)
        except UserError as e:
            message = str(e)
            event(f"refused: {'+'.join(sorted(set(reasons))) or 'UNEXPECTED'}")
            assert want is None, f"refused a good layout: {message}"
            assert message and "\n" not in message
            if set(reasons) == {"corrupt"} and corrupt is not None:
                assert f"{corrupt}:" in message
            if set(reasons) == {"gap"}:  # the first folder with a gap is the one named
                gapped = [n for _, n, *_ in written if n[-1] - n[0] + 1 != len(n)]
                assert f"missing frame numbers {_missing(gapped[0])} " in message
            return
        event("imported" + (" after a split" if any(n[-1] - n[0] + 1 != len(n) for _, n, *_ in written) else ""))
        assert want is not None, f"imported a layout to refuse ({', '.join(reasons)})"
        assert got.frames.shape == (len(want), len(want[0][0]), 64, 64, 3) and got.frames.dtype == np.uint8
        tolerance = 1.0 if layout["size"] > 64 else 0.0
        for e, (frames, actions) in enumerate(want):
            assert np.abs(got.frames[e].astype(float) - frames).max() <= tolerance
            assert np.array_equal(got.actions[e], actions)
        assert got.states.shape == (*got.frames.shape[:2], 0) and got.dt == 0.05
        skip_notes = [n for n in notes if n.startswith("skipped")]
        if skipped:
            assert len(skip_notes) == 1 and f"skipped {len(skipped)} entr" in skip_notes[0]
            for p in skipped if len(skipped) <= 8 else []:
                assert str(p.relative_to(root)) in skip_notes[0]
        else:
            assert not skip_notes
        assert all("\n" not in n for n in notes)


@examples(300)
@given(
    st.lists(st.integers(0, 10**9), min_size=1, max_size=30, unique=True),
    st.sampled_from(FRAME_NAMES),
    st.lists(st.text("ab_1.-0", max_size=6).map(lambda s: s + ".png"), max_size=2),
    st.randoms(use_true_random=False),
)
def test_frames_are_ordered_by_their_number_or_refused(numbers, pattern, intruders, random):
    names = [pattern.format(n) + ".png" for n in numbers]
    files = [Path("frames", n) for n in names + [i for i in intruders if i not in names]]
    random.shuffle(files)
    try:
        ordered = frame_numbers(Path("frames"), files)
    except UserError as e:
        assert "\n" not in str(e) and str(e).startswith("frames: ")
        assert len(files) > len(names), f"refused names that differ only in their number: {e}"
        return
    assert sorted(f.name for _, f in ordered) == sorted(f.name for f in files)
    got = [n for n, _ in ordered]
    assert all(n in [int(d) for d in re.findall(r"\d+", f.name)] for n, f in ordered)
    if len(files) > 1:
        assert all(a < b for a, b in pairwise(got))
    if len(files) == len(names) and len(names) > 1:
        assert got == sorted(numbers) and [f.name for _, f in ordered] == [pattern.format(n) + ".png" for n in got]


@examples(300)
@given(st.lists(st.integers(0, 10**12), min_size=1, max_size=40, unique=True))
def test_missing_numbers_are_named_compactly_and_completely(numbers):
    numbers = sorted(numbers)
    text = _ranges(numbers)
    gaps = [(a + 1, b - 1) for a, b in pairwise(numbers) if b - a > 1]
    if len(gaps) <= 8:
        parsed = [re.fullmatch(r"(\d+)(?:-(\d+))?", t).groups() for t in text.split(", ")] if text else []
        assert [(int(a), int(b or a)) for a, b in parsed] == gaps
        assert all(b is None or int(b) > int(a) for a, b in parsed)  # a lone number is not written a-a
    else:
        assert text.endswith(f"({len(gaps)} gaps, {sum(b - a + 1 for a, b in gaps)} numbers in all)")


def _header_only(spec) -> tuple[str, bytes]:
    """An .npy header that claims ``n`` values, with almost no data."""
    n, descr = spec
    header = repr({"descr": descr, "fortran_order": False, "shape": (n,)}).encode()
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    return "npy", b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header + b"\0" * 16


@examples(200)
@given(
    st.one_of(
        st.binary(max_size=200).map(lambda b: ("npy", b)),
        st.binary(max_size=200).map(lambda b: ("npy", b"\x93NUMPY\x01\x00" + b)),
        st.binary(max_size=200).map(lambda b: ("npy", b"PK\x03\x04" + b)),  # what np.load takes for a .npz
        st.tuples(st.integers(0, 2**62), st.sampled_from(["<f8", "<f4", "|u1"])).map(_header_only),
        st.text("0123456789.,-+eEnaif \n", max_size=80).map(lambda t: ("csv", t.encode())),
        hnp.arrays(
            st.sampled_from(["f4", "f8", "i2", "u1", "?", "c8", "U3", "S2", "m8[s]"]),
            hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
        ).map(lambda a: ("array", a)),
    )
)
def test_actions_files_are_a_table_of_finite_numbers_or_refused(content):
    kind, value = content
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if kind == "array":
            np.save(folder / "actions.npy", value)
        else:
            (folder / f"actions.{kind}").write_bytes(value)
        try:
            actions, source = _read_actions(folder)
        except UserError as e:
            assert "\n" not in str(e) and str(e).startswith(f"{folder / 'actions.'}")
            return
    assert actions.dtype == np.float32 and actions.ndim == 2 and actions.size and np.isfinite(actions).all()
    if kind == "array":
        assert value.dtype.kind in "biuf", f"read {value.dtype} values as numbers"
        assert np.array_equal(actions, np.asarray(value, np.float32).reshape(len(actions), -1))
