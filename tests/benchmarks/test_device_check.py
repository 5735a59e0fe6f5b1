"""benchmarks/device_check.py, the prepared GPU check, run through on the CPU (every step but the
device's name): train, eval and control on the device, the CPU baseline, the run read on the CPU, the
export."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

_path = Path(__file__).parents[2] / "benchmarks" / "device_check.py"
sys.path.insert(0, str(_path.parent))
_spec = importlib.util.spec_from_file_location("device_check", _path)
dc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(dc)


@pytest.mark.slow
def test_the_check_runs_every_step_and_records_its_figures(tmp_path):
    out = tmp_path / "result.json"
    argv = ["--out", str(tmp_path / "w"), "--device", "cpu", "--episodes", "4", "--steps", "12", "--epochs", "1"]
    assert dc.main([*argv, "--control-episodes", "2", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["train_device"]["epochs"] == 1 and r["train_device"]["frames_per_s"] > 0 and r["speedup"] > 0
    assert set(r["control"]) == {"P", "PID"} and 0 <= r["eval"]["min_abs_correlation"] <= 1
    assert r["cpu_vs_device_max_abs_diff"] == 0.0  # the same device: the same means
    assert r["export"] == "ok" and r["code_version"]["commit"]


def test_cuda_is_refused_in_one_line_without_a_gpu(tmp_path, monkeypatch):
    monkeypatch.setattr(dc.torch.cuda, "is_available", lambda: False)
    with pytest.raises(SystemExit, match="no CUDA device here"):
        dc.main(["--out", str(tmp_path / "w")])
    assert not (tmp_path / "w").exists()
