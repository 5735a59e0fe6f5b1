"""benchmarks/learning_curves.py: the epoch from which a run's min |corr| stays above a threshold."""

import importlib.util
import json
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "learning_curves", Path(__file__).parents[2] / "benchmarks" / "learning_curves.py"
)
lc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lc)


def test_saturation_is_the_epoch_after_the_last_dip_and_only_the_last_attempt_counts(tmp_path):
    rows = [{"epoch": 1, "attempt": 0, "corr_0": 0.99, "corr_1": 0.99, "seconds": 5}]  # a restarted attempt
    curve = [(0.5, 0.9), (0.96, 0.98), (0.99, 0.94), (0.98, -0.975), (0.991, 0.992)]
    rows += [{"epoch": e + 1, "attempt": 1, "corr_0": a, "corr_1": b, "seconds": 10} for e, (a, b) in enumerate(curve)]
    path = tmp_path / "metrics.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    s = lc.summary(path)
    assert s["epochs"] == 5 and s["final_min_corr"] == 0.991
    assert s["epoch_0.95"] == 4 and s["time_share_0.95"] == 0.8  # epoch 3 dips to 0.94 (min over axes)
    assert s["epoch_0.97"] == 4 and s["epoch_0.99"] == 5
    path.write_text("".join(json.dumps({**r, "corr_1": 0.5}) + "\n" for r in rows))
    assert lc.summary(path)["epoch_0.95"] is None
