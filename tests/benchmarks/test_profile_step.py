"""The step profile (benchmarks/profile_step.py): every part timed, a REF's code imported beside this
checkout's, and its doc section replaced without touching the rest of the file."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from newtonian_vae.data.episodes import Episodes

_bench = Path(__file__).parents[2] / "benchmarks"
sys.path.insert(0, str(_bench))
_spec = importlib.util.spec_from_file_location("profile_step", _bench / "profile_step.py")
prof = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(prof)


def _episodes(n=3, steps=11, dim=2):
    rng = np.random.default_rng(0)
    return Episodes(
        frames=rng.integers(0, 256, (n, steps + 1, 64, 64, 3), dtype=np.uint8),
        actions=rng.uniform(-1, 1, (n, steps, dim)).astype(np.float32),
        states=rng.normal(size=(n, steps + 1, 2 * dim)),
        dt=0.5,
        env="point_mass",
        seed=0,
    )


@pytest.mark.slow
def test_a_round_times_every_part_of_both_versions_and_the_ref_is_its_own_package(tmp_path):
    torch.set_num_threads(1)
    data = _episodes()
    ref = prof.load("HEAD", tmp_path)
    assert ref.__name__ == "nvae_ref_HEAD" and Path(ref.__file__).is_relative_to(tmp_path)
    this = prof.load(None, tmp_path)
    codes = {"HEAD": prof.Code(ref, "point_mass", data), "this": prof.Code(this, "point_mass", data)}
    assert type(codes["HEAD"].model).__module__.startswith("nvae_ref_HEAD.")
    got = prof.one_round(codes, 1)
    assert prof.VARIANTS["foreach-adam"](codes["this"]).opt.defaults["foreach"] is True
    for v in codes:
        assert set(got[v]) == set(prof.PARTS)
        assert all(t > 0 for part in ("encoder", "decoder", "whole step") for t in got[v][part].values())
        assert "backward" in got[v]["encoder"] and "backward" not in got[v]["windows"]
    r = {
        "machine": {"cpu": "c", "cores": 2, "torch": "t", "date": "d"},
        "command": "x",
        "rounds": 1,
        "repeats": 1,
        "batch": "b",
        "recipes": {"point_mass": {v: prof.median_rounds([got[v]]) for v in codes}},
    }
    for v in codes:
        r["recipes"]["point_mass"][v]["whole step"]["frames_per_s"] = 1.0
    table = "\n".join(prof.markdown(r))
    assert "| encoder |" in table and "ratio fwd" in table and "Speed-ups tried" not in table
    r["tried"] = [{"change": "c", "part": "p", "ratio": "1.5", "same": "s", "kept": "k"}]
    assert "| c | p | 1.5 | s | k |" in "\n".join(prof.markdown(r))


def test_the_section_is_replaced_or_appended_and_the_rest_kept():
    section = [prof.HEADING, "", "new table", ""]
    doc = "# Benchmarks\n\n| a | b |\n"
    once = prof.with_section(doc, section)
    assert once == "# Benchmarks\n\n| a | b |\n\n## One training step, by part\n\nnew table\n"
    assert prof.with_section(once, [prof.HEADING, "", "newer", ""]).endswith(f"{prof.HEADING}\n\nnewer\n")
    middle = "# B\n\n" + prof.HEADING + "\n\nold\n\n## Later\n\nkept\n"
    assert prof.with_section(middle, section) == "# B\n\n" + prof.HEADING + "\n\nnew table\n\n## Later\n\nkept\n"
