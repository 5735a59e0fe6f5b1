"""``torchrun --nproc-per-node 2 --no-python nvae train``: DistributedDataParallel on CPU (gloo)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from newtonian_vae.cli import main

#: One rank of a run of the config at ``argv[1]`` on the data at ``argv[2]`` in ``argv[3]``, with
#: the posterior's and the prior's sampling noise set to zero: each rank draws its own noise for its
#: share of the batch, so only without noise is the two-process step the one-process step exactly.
_RANK = """
import json, sys
from pathlib import Path

import torch
import torch.distributed as dist

from newtonian_vae.data.episodes import load
from newtonian_vae.train.config import RunConfig
from newtonian_vae.train.trainer import train

torch.randn_like = torch.zeros_like
dist.init_process_group("gloo")
train(Path(sys.argv[3]), load(sys.argv[2]), RunConfig.from_dict(json.loads(Path(sys.argv[1]).read_text())),
      progress=False)
dist.destroy_process_group()
"""


def _torchrun(*args, timeout=300):
    bin_dir = Path(sys.executable).parent
    return subprocess.run(
        [str(bin_dir / "torchrun"), "--nproc-per-node", "2", *map(str, args)],
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.slow
def test_one_step_on_two_processes_is_the_step_on_one(tmp_path, tiny_data_file, monkeypatch):
    """After one optimizer step (one batch of 4 windows, 2 per rank) the parameters and Adam's moment
    estimates equal a single process's. The moments are ``(1 - beta) g`` and ``(1 - beta2) g^2``: a
    gradient summed instead of averaged over the ranks (or averaged twice) shows in them, where
    Adam's first step ``lr g / |g|`` and the gradient clipping (off here) would hide it."""
    from newtonian_vae.data.episodes import load
    from newtonian_vae.models.newtonian import NewtonianConfig
    from newtonian_vae.train.config import RunConfig, TrainConfig
    from newtonian_vae.train.trainer import train
    from newtonian_vae.train.windows import WindowSampler

    episodes = load(tiny_data_file)
    cfg = RunConfig(
        data=str(tiny_data_file),
        env=episodes.env,
        dt=episodes.dt,
        action_dim=2,
        image_size=64,
        newtonian=NewtonianConfig(channels=8, dt=episodes.dt),
        train=TrainConfig(epochs=1, batch_size=4, window=5, grad_clip=0.0),
    )
    assert WindowSampler(episodes, 5, 4).batches_per_epoch() == 1
    (tmp_path / "config.json").write_text(json.dumps(cfg.to_dict()))
    (tmp_path / "rank.py").write_text(_RANK)
    done = _torchrun(tmp_path / "rank.py", tmp_path / "config.json", tiny_data_file, tmp_path / "two")
    assert done.returncode == 0, done.stderr[-2000:]
    monkeypatch.setattr(torch, "randn_like", torch.zeros_like)
    train(tmp_path / "one", episodes, cfg, progress=False)
    two, one = (torch.load(tmp_path / r / "checkpoint.pt", weights_only=True) for r in ("two", "one"))
    assert two["epoch"] == one["epoch"] == 1
    for k in one["model"]:
        assert torch.allclose(two["model"][k].double(), one["model"][k].double(), rtol=0, atol=1e-7), k
    moments = [(two["optimizer"]["state"][i], s) for i, s in one["optimizer"]["state"].items()]
    assert moments and len(moments) == len(one["optimizer"]["param_groups"][0]["params"])  # every parameter stepped
    for a, b in moments:
        assert a["step"] == b["step"] == 1
        for name in ("exp_avg", "exp_avg_sq"):
            tol = 1e-5 * b[name].abs().max().item()
            assert torch.allclose(a[name], b[name], rtol=1e-4, atol=tol), name


#: A rank whose loss is NaN from the first batch while the other's is finite.
_NAN_ON_RANK_1 = _RANK.replace(
    'dist.init_process_group("gloo")\n',
    'dist.init_process_group("gloo")\n'
    "from newtonian_vae.models.newtonian import NewtonianVAE\n"
    "_loss = NewtonianVAE.loss\n"
    "def _nan_loss(self, batch, beta):\n"
    "    loss, metrics = _loss(self, batch, beta)\n"
    "    return loss * float('nan'), metrics\n"
    "if dist.get_rank() == 1:\n"
    "    NewtonianVAE.loss = _nan_loss\n",
)


@pytest.mark.slow
def test_a_non_finite_loss_on_one_rank_stops_every_rank_with_the_one_line_error(tmp_path, tiny_data_file):
    """Before, rank 1 raised alone and rank 0 was left waiting for its gradient in the all-reduce
    until torchrun tore the job down; now both ranks agree on the loss and stop with the same line."""
    from newtonian_vae.data.episodes import load
    from newtonian_vae.models.newtonian import NewtonianConfig
    from newtonian_vae.train.config import RunConfig, TrainConfig

    episodes = load(tiny_data_file)
    cfg = RunConfig(
        data=str(tiny_data_file),
        env=episodes.env,
        dt=episodes.dt,
        action_dim=2,
        image_size=64,
        newtonian=NewtonianConfig(channels=8, dt=episodes.dt),
        train=TrainConfig(epochs=1, batch_size=4, window=5),
    )
    (tmp_path / "config.json").write_text(json.dumps(cfg.to_dict()))
    (tmp_path / "rank.py").write_text(_NAN_ON_RANK_1)
    done = _torchrun(tmp_path / "rank.py", tmp_path / "config.json", tiny_data_file, tmp_path / "run", timeout=120)
    assert done.returncode != 0
    assert done.stderr.count("non-finite loss") >= 2, done.stderr[-2000:]  # both ranks, not one


@pytest.mark.slow
def test_a_two_process_run_resumes_in_a_single_process(tmp_path, tiny_data_file):
    bin_dir = Path(sys.executable).parent
    args = ["train", str(tiny_data_file), "--epochs", "1", "--batch-size", "4", "--window", "5", "--no-progress"]
    args += ["--starts", "1"]
    done = _torchrun("--no-python", bin_dir / "nvae", *args, "--out", tmp_path / "two")
    assert done.returncode == 0, done.stderr[-2000:]
    assert "trained on 2 processes" in done.stdout
    again = [a if a != "1" else "2" for a in args]  # --epochs 2
    assert main([*again, "--out", str(tmp_path / "two")]) == 0  # resumed by a single process
    assert len((tmp_path / "two" / "metrics.jsonl").read_text().splitlines()) == 2


@pytest.mark.slow
def test_two_processes_choose_one_of_several_starts(tmp_path, tiny_data_file):
    bin_dir = Path(sys.executable).parent
    done = _torchrun(
        "--no-python",
        bin_dir / "nvae",
        "train",
        tiny_data_file,
        "--epochs",
        "2",
        "--batch-size",
        "4",
        "--window",
        "5",
        "--no-progress",
        "--starts",
        "2",
        "--select-epoch",
        "1",
        "--out",
        tmp_path / "two",
    )
    assert done.returncode == 0, done.stderr[-2000:]
    state = torch.load(tmp_path / "two" / "checkpoint.pt", weights_only=True)
    assert state["epoch"] == 2 and len(state["starts"]["candidates"]) == 2
    assert state["starts"]["selected"] in (0, 1) and not list((tmp_path / "two").glob("start*.pt"))
