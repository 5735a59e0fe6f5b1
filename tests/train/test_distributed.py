"""``torchrun --nproc-per-node 2 --no-python nvae train``: DistributedDataParallel on CPU (gloo)."""

import json
import os
import subprocess
import sys
from pathlib import Path

from newtonian_vae.cli import main


def test_two_processes_match_one_and_leave_a_run_a_single_process_resumes(tmp_path, tiny_data_file):
    bin_dir = Path(sys.executable).parent
    args = ["train", str(tiny_data_file), "--epochs", "1", "--batch-size", "4", "--window", "5", "--no-progress"]
    args += ["--starts", "1"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(
        [str(bin_dir / "torchrun"), "--nproc-per-node", "2", "--no-python", str(bin_dir / "nvae"), *args,
         "--out", str(tmp_path / "two")],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "trained on 2 processes" in done.stdout
    assert main([*args, "--out", str(tmp_path / "one")]) == 0
    two = json.loads((tmp_path / "two" / "metrics.jsonl").read_text().splitlines()[0])
    one = json.loads((tmp_path / "one" / "metrics.jsonl").read_text().splitlines()[0])
    assert abs(two["loss"] - one["loss"]) <= 0.01 * abs(one["loss"])
    again = [a if a != "1" else "2" for a in args]  # --epochs 2
    assert main([*again, "--out", str(tmp_path / "two")]) == 0  # resumed by a single process
    assert len((tmp_path / "two" / "metrics.jsonl").read_text().splitlines()) == 2


def test_two_processes_choose_one_of_several_starts(tmp_path, tiny_data_file):
    import torch

    bin_dir = Path(sys.executable).parent
    done = subprocess.run(
        [str(bin_dir / "torchrun"), "--nproc-per-node", "2", "--no-python", str(bin_dir / "nvae"), "train",
         str(tiny_data_file), "--epochs", "2", "--batch-size", "4", "--window", "5", "--no-progress",
         "--starts", "2", "--select-epoch", "1", "--out", str(tmp_path / "two")],
        env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    state = torch.load(tmp_path / "two" / "checkpoint.pt", weights_only=True)
    assert state["epoch"] == 2 and len(state["starts"]["candidates"]) == 2
    assert state["starts"]["selected"] in (0, 1) and not list((tmp_path / "two").glob("start*.pt"))
