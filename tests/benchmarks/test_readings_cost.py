"""benchmarks/readings_cost.py: each reading of an epoch timed on a trained run, beside its training."""

import importlib.util
import json
import sys
from pathlib import Path

_path = Path(__file__).parents[2] / "benchmarks" / "readings_cost.py"
sys.path.insert(0, str(_path.parent))
_spec = importlib.util.spec_from_file_location("readings_cost", _path)
rc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rc)


def test_every_reading_is_timed_against_the_runs_last_epoch(tiny_pm_run, tmp_path):
    out = tmp_path / "cost.json"
    assert rc.main([str(tiny_pm_run), "--repeats", "1", "--json", str(out)]) == 0
    (run,) = json.loads(out.read_text())["runs"]
    assert set(run["readings_seconds"]) == {"response_row", "recon_gain", "latent_stats"}
    assert run["readings_total_seconds"] == sum(run["readings_seconds"].values()) > 0
    rows = (tiny_pm_run / "metrics.jsonl").read_text().splitlines()
    assert run["last_epoch_training_seconds"] == json.loads(rows[-1])["seconds"]
    assert run["frames"] == 4 * 11  # 4 episodes of 10 steps


def test_the_share_is_of_an_epoch_that_trains_and_then_reads():
    assert rc.epoch_share(1.0, 3.0) == "25% of the epoch's wall time"
