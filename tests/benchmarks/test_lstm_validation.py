"""The LSTM's validation study (benchmarks/lstm_validation.py) end to end on a tiny reacher run: every
setting of the grid is scored, and the best is the one with the highest mean of its cells."""

import importlib.util
import json
from pathlib import Path

import pytest

from newtonian_vae.cli import main as nvae

_spec = importlib.util.spec_from_file_location(
    "lstm_validation", Path(__file__).parents[2] / "benchmarks" / "lstm_validation.py"
)
lv = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lv)


@pytest.mark.slow
def test_every_setting_is_scored_and_the_best_is_the_highest(tmp_path):
    data, run, demos = tmp_path / "data", tmp_path / "run", tmp_path / "demos"
    assert nvae(["collect", "reacher", "--episodes", "4", "--steps", "10", "--out", str(data), "--no-progress"]) == 0
    train = ["train", str(data), "--out", str(run), "--epochs", "1", "--batch-size", "4", "--window", "5"]
    assert nvae([*train, "--no-progress"]) == 0
    assert nvae(["collect", "reacher", "--demos", "2", "--steps", "30", "--out", str(demos), "--no-progress"]) == 0
    out = tmp_path / "study.json"
    argv = [str(run), str(demos), "--counts", "1,2", "--rollouts", "1", "--iterations", "5,10", "--lr", "3e-3"]
    assert lv.main([*argv, "--input-noise", "0,0.1", "--out", str(tmp_path / "work"), "--json", str(out)]) == 0
    study = json.loads(out.read_text())
    settings = [s["setting"] for s in study["studies"]]
    assert settings == [{"iterations": i, "lr": 3e-3, "input_noise": n} for i in (5, 10) for n in (0.0, 0.1)]
    for s in study["studies"]:
        assert {(c["demos"], c["regime"]) for c in s["cells"]} == {(n, r) for n in (1, 2) for r in ("clean", "noisy")}
        assert s["score"] == pytest.approx(sum(c["mean"] for c in s["cells"]) / 4)
    assert study["best_score"] == max(s["score"] for s in study["studies"])
    assert study["default_score"] is None  # 2,000 steps are not in this grid
