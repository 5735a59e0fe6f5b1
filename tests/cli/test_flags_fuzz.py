"""Every numeric flag of every command, fuzzed through the real ``nvae`` entry point (``main(argv)``).

Each example gives one flag one value: a value from the flag's valid range, one outside it (negative,
zero, huge, nan, inf, empty, a float for a whole number, a list with a bad part) or random text. The
command points at a run, data set or environment that does not exist, so a value the parser accepts
ends in that command's own one-line "no such ..." refusal (the real code path, before any work) and a
refused value in a one-line error naming the flag; either way exit status 2, no traceback, nothing
written. Examples per command: 100 in the default suite, 2000 with ``NVAE_FUZZ=long`` (tests/fuzz.py).
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import os
import re
from dataclasses import astuple

import pytest
from hypothesis import given
from hypothesis import strategies as st

from newtonian_vae import cli
from tests.fuzz import examples

SEED_LIMIT = 2**32
BIG = 10**30


def _whole(lo: int, hi: int | None = None):
    """A whole-number flag: accepted values, refused values, and the parsed value's check."""
    hi_ok = BIG if hi is None else hi
    bad = st.integers(max_value=lo - 1).map(str)
    if hi is not None:
        bad = bad | st.integers(min_value=hi + 1).map(str)
    fractional = st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: v != int(v)).map(repr)
    bad = bad | fractional | st.sampled_from(["", "nan", "inf", "-inf", "1e3", "0x10", "one", "1,2", "2.0"])
    return st.integers(lo, hi_ok).map(str), bad, lambda v: isinstance(v, int) and lo <= v <= hi_ok


def _real(lo: float, hi: float | None = None, lo_open: bool = False, hi_open: bool = False):
    """A finite-number flag in [lo, hi] (either end open)."""
    ok = st.floats(lo, 1e12 if hi is None else hi, exclude_min=lo_open, exclude_max=hi_open, allow_nan=False)
    below = st.floats(max_value=lo, allow_nan=False, allow_infinity=False).filter(
        lambda v: v < lo or (lo_open and v == lo)  # -0.0 is not below 0.0
    )
    bad = below.map(repr) | st.sampled_from(["", "nan", "inf", "-inf", "NaN", "x", "1,2", "1..2"])
    if hi is not None:
        bad = bad | st.floats(min_value=hi, exclude_min=not hi_open, allow_nan=False).map(repr)

    def parsed(v):
        return (
            isinstance(v, float)
            and math.isfinite(v)
            and (v > lo if lo_open else v >= lo)
            and (hi is None or (v < hi if hi_open else v <= hi))
        )

    return ok.map(repr), bad, parsed


def _joined(parts, lo=1, hi=4):
    return st.lists(parts, min_size=lo, max_size=hi).map(",".join)


def _with_bad_part(good, bad):
    """A comma-separated list with at least one bad part among good ones."""
    return st.tuples(st.lists(good, max_size=3), bad, st.lists(good, max_size=3)).map(
        lambda t: ",".join([*t[0], t[1], *t[2]])
    )


SEED = _whole(0, SEED_LIMIT - 1)
POSITIVE = _whole(1)
NONNEG = _whole(0)
POSITIVE_REAL = _real(0.0, lo_open=True)
NONNEG_REAL = _real(0.0)

_gain = st.floats(0, 1e6).map(repr)
_bad_gain = st.floats(max_value=-1e-9, allow_infinity=False).map(repr) | st.sampled_from(["nan", "inf", "", "k"])
GAINS = (
    _joined(_gain, 1, 3),
    _with_bad_part(_gain, _bad_gain) | _joined(_gain, 4, 6),
    lambda v: all(math.isfinite(g) and g >= 0 for p in (v if isinstance(v, list) else [v]) for g in astuple(p)),
)
_count, _bad_count = st.integers(1, 10**6).map(str), st.integers(max_value=0).map(str) | st.sampled_from(["", "1.5"])
COUNTS = (_joined(_count), _with_bad_part(_count, _bad_count), lambda v: min(v) >= 1 and v == sorted(set(v)))
_dist = st.floats(0, 10).map(repr)
_bad_dist = st.floats(max_value=-1e-9, allow_infinity=False).map(repr) | st.sampled_from(["nan", "inf", "", "near"])
DISTANCES = (_joined(_dist), _with_bad_part(_dist, _bad_dist), lambda v: all(math.isfinite(d) and d >= 0 for d in v))
COORDINATES = (
    st.lists(st.integers(0, 63), min_size=1, max_size=4, unique=True).map(lambda v: ",".join(map(str, v))),
    _with_bad_part(st.integers(0, 63).map(str), st.integers(max_value=-1).map(str) | st.just("x"))
    | st.integers(0, 63).map(lambda i: f"{i},{i}"),
    lambda v: min(v) >= 0 and len(set(v)) == len(v),
)
COMPONENTS = (
    st.just("auto") | st.integers(1, 10**6).map(str),
    st.integers(max_value=0).map(str) | st.sampled_from(["Auto", "", "3.5", "many"]),
    lambda v: isinstance(v, int) and v >= 0,
)
IMAGE_SIZE = (
    st.integers(1, 4096).map(lambda k: str(16 * k)),
    st.integers(max_value=10**5).filter(lambda v: v < 16 or v % 16).map(str) | st.sampled_from(["64.0", "", "x"]),
    lambda v: v >= 16 and v % 16 == 0,
)
# --crop is checked by the importer when the command runs (before any frame is read), not when parsed
CROP = (
    st.tuples(st.integers(0, 100), st.integers(1, 100), st.integers(0, 100), st.integers(1, 100)).map(
        lambda t: f"{t[0]},{t[2]},{t[0] + t[1]},{t[2] + t[3]}"
    ),
    st.sampled_from(["0,0,0,5", "5,0,1,5", "-1,0,4,4", "0,0,4", "0,0,4,4,4", "a,b,c,d", ""]),
    lambda v: isinstance(v, str),
)
ANY = (st.nothing(), st.nothing(), lambda v: True)  # a flag whose value another part owns: one line only

# each command: a base that stops cheaply in the command's own one-line refusal, and its numeric flags
MISSING = "{place}/missing"
COMMANDS = {
    "collect": (
        ["no_such_env", "--out", "{place}/collect"],
        {
            "--episodes": POSITIVE,
            "--steps": POSITIVE,
            "--action-hold": POSITIVE,
            "--limit-margin": NONNEG_REAL,
            "--demos": POSITIVE,
            "--image-size": IMAGE_SIZE,
            "--seed": SEED,
        },
    ),
    "train": (
        [MISSING, "--out", "{place}/run"],
        {
            "--epochs": POSITIVE,
            "--minutes": POSITIVE_REAL,
            "--batch-size": POSITIVE,
            "--window": _whole(4),
            "--lr": POSITIVE_REAL,
            "--kl-start": NONNEG_REAL,
            "--kl-end": NONNEG_REAL,
            "--kl-low": NONNEG_REAL,
            "--restarts": NONNEG,
            "--restart-epoch": POSITIVE,
            "--starts": POSITIVE,
            "--select-epoch": POSITIVE,
            "--restart-weak-ratio": _real(0.0, 1.0, hi_open=True),
            "--decoder-std": POSITIVE_REAL,
            "--transition-std": POSITIVE_REAL,
            "--horizon": POSITIVE,
            "--action-gain-init": NONNEG_REAL,
            "--action-gain-min": NONNEG_REAL,
            "--transition-warmup": NONNEG,
            "--standard-normal-kl": NONNEG_REAL,
            "--val-frames": NONNEG,
            "--test-frames": NONNEG,
            "--seed": SEED,
        },
    ),
    "eval": ([MISSING], {"--episodes": POSITIVE, "--steps": POSITIVE, "--seed": SEED}),
    "control": (
        [MISSING, "--mpc"],  # --mpc: the CEM settings are checked together too
        {
            "--episodes": POSITIVE,
            "--steps": POSITIVE,
            "--gains": GAINS,
            "--cem-horizon": POSITIVE,
            "--cem-population": _whole(50),  # at least the default --cem-elites
            "--cem-elites": _whole(1, 500),  # at most the default --cem-population
            "--cem-iterations": POSITIVE,
            "--seed": SEED,
        },
    ),
    "demo": (["no_such_env", "--out", "{place}/demo"], {"--epochs": POSITIVE, "--seed": SEED}),
    "compare": (
        ["no_such_env", "--out", "{place}/compare"],
        {
            "--epochs": POSITIVE,
            "--train-episodes": POSITIVE,
            "--seed-count": _whole(1, SEED_LIMIT),  # --seed 0 + K seeds: K at most 2^32
            "--control-seed": SEED,
            "--jobs": POSITIVE,
            "--seed": SEED,
        },
    ),
    "sweep": (
        ["no_such_env", "--out", "{place}/sweep"],
        {
            "--seed-count": _whole(1, SEED_LIMIT),
            "--seed": _whole(0, SEED_LIMIT - 5),  # with the default 5 seeds
            "--data-seed": SEED,
            "--control-seed": SEED,
            "--jobs": POSITIVE,
        },
    ),
    "imitate": (
        [MISSING, MISSING, "--out", "{place}/imitate"],
        {
            "--demo-counts": COUNTS,
            "--rollouts": POSITIVE,
            "--components": COMPONENTS,
            "--entropy-weight": NONNEG_REAL,
            "--noise-std": POSITIVE_REAL,
            "--lstm-iterations": POSITIVE,
            "--lstm-lr": POSITIVE_REAL,
            "--lstm-input-noise": NONNEG_REAL,
            "--gail-episodes": POSITIVE,
            "--gail-demos": COUNTS,
            "--seed": SEED,
        },
    ),
    # an --out under a regular file: refused before any step runs, whatever the flags
    "reproduce": (["--out", "{place}/afile/report"], {"--jobs": POSITIVE, "--seed": SEED}),
    "export": ([MISSING, "--out", "{place}/policy"], {"--gains": GAINS, "--seconds": POSITIVE_REAL, "--seed": SEED}),
    "import": (
        [MISSING, "--out", "{place}/import"],
        {"--length": POSITIVE, "--crop": CROP, "--dt": ANY, "--seed": SEED},
    ),
    "dmp": (
        [MISSING, "--out", "{place}/dmp"],
        {
            "--start-offsets": DISTANCES,
            "--rollouts": POSITIVE,
            "--steps": _whole(10),
            "--dims": COORDINATES,
            "--weights": _whole(2),
            "--omega-dt": POSITIVE_REAL,
            "--seed": SEED,
        },
    ),
    "segment": (
        [MISSING, "--out", "{place}/segment"],
        {"--components": POSITIVE, "--fit-starts": POSITIVE, "--entropy-weight": NONNEG_REAL, "--seed": SEED},
    ),
}


@pytest.fixture(scope="module")
def place(tmp_path_factory):
    """A folder holding one regular file; nothing else may appear in it."""
    root = tmp_path_factory.mktemp("flags_fuzz")
    (root / "afile").write_text("a user's file\n")
    return root


@pytest.fixture(scope="module", autouse=True)
def one_parser():
    """``main`` builds its (real) parser once per process; here once per module, not per example."""
    with pytest.MonkeyPatch.context() as m:
        m.setattr(cli, "_parser", functools.cache(cli._parser))
        yield


def _run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(argv)
    return code, err.getvalue()


def _dest(command: str, flag: str) -> str:
    """Where ``flag`` of ``command`` lands in the parsed arguments (``--seed-count``: ``seeds``)."""
    sub = next(a for a in cli._parser()._actions if a.dest == "command").choices[command]
    return next(a.dest for a in sub._actions if flag in a.option_strings)


def _names(flag: str, line: str) -> bool:
    return re.search(re.escape(flag) + r"(?![\w-])", line) is not None


def _value(command: str, flag: str):
    """A strategy of ``(flag, text, expected)``: expected ``ok``, ``bad`` or ``any`` (random text)."""
    ok, bad, _ = COMMANDS[command][1][flag]
    return st.one_of(
        ok.map(lambda t: (t, "ok")),
        bad.map(lambda t: (t, "bad")),
        st.text(max_size=12).map(lambda t: (t, "any")),
    ).map(lambda v: (flag, *v))


def _case(command: str):
    return st.sampled_from(sorted(COMMANDS[command][1])).flatmap(functools.partial(_value, command))


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_numeric_flag_is_refused_in_one_line_or_accepted(command, place):
    base, flags = COMMANDS[command]
    base = [str(a).format(place=place) for a in base]
    stop_code, stop = _run([command, *base])  # the command's own refusal, every flag at its default
    assert stop_code == 2 and len(stop.splitlines()) == 1 and "Traceback" not in stop
    before = sorted(os.listdir(place))

    tried = []

    @examples(100)
    @given(case=_case(command), spaced=st.booleans())
    def check(case, spaced):
        tried.append(case)
        flag, text, expected = case
        given_as = [flag, text] if spaced else [f"{flag}={text}"]
        code, err = _run([command, *base, *given_as])
        lines = err.splitlines()
        assert code == 2 and len(lines) == 1 and "Traceback" not in err, (given_as, err)
        accepted = err == stop
        refused = lines[0].startswith(f"nvae {command}: error: ") and _names(flag, lines[0])
        assert accepted or refused, (given_as, err)
        if expected == "ok":
            assert accepted, (given_as, err)
        elif expected == "bad":
            assert refused and not accepted, (given_as, err)
        if accepted and flags[flag] is not ANY:  # what the command got satisfies the flag's range
            parsed = cli._parser().parse_args([command, *base, *given_as])
            assert flags[flag][2](getattr(parsed, _dest(command, flag))), (given_as, err)
        assert sorted(os.listdir(place)) == before

    check()
    print(f"nvae {command}: {len(tried)} examples over {len({c[0] for c in tried})} of {len(flags)} flags")


def test_config_settings_given_with_set_are_checked_in_one_line(place):
    """``nvae config ENV --set SECTION.NAME=VALUE``: a bad value is one line naming the setting (or its
    flag, for a setting checked against another: --window against --horizon)."""
    keys = ["train.epochs", "train.lr", "train.seed", "train.window", "newtonian.horizon", "newtonian.decoder_std"]

    @examples(100)
    @given(key=st.sampled_from(keys), text=st.text(max_size=10) | st.integers(-(2**40), 2**40).map(str))
    def check(key, text):
        code, err = _run(["config", "point_mass", "--set", f"{key}={text}"])
        named = key in err or "--" + key.split(".")[1].replace("_", "-") in err  # the setting, or its flag
        assert code == 0 or (code == 2 and len(err.splitlines()) == 1 and named), (key, text, err)
        assert "Traceback" not in err

    check()
