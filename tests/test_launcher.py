"""``nvae sweep --launcher submitit-local``: one submitit job per run, run for real (submitit's local
executor starts each job as a process here). The jobs give the numbers ``--launcher local`` gives, a
second call collects the finished jobs without submitting them again, and a job preempted mid-training
(SIGUSR2, the signal Slurm sends before preempting or at the time limit) is requeued with the same call
and resumes its run to the checkpoint an uninterrupted run ends with."""

import importlib.util
import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
import torch

import newtonian_vae
from newtonian_vae.cli import main
from newtonian_vae.errors import UserError
from newtonian_vae.io import LOCK_NAME
from newtonian_vae.jobs import JOBS_RECORD, Launcher, submit_runs

_spec = importlib.util.spec_from_file_location("identical", Path(__file__).parents[1] / "benchmarks" / "identical.py")
ident = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ident)

#: A tiny sweep with one start and no early check: a few seconds a run.
SMALL = ["--preset", "tiny", "--set", "train.starts=1", "--set", "train.restarts=0", "--no-progress"]


@pytest.fixture
def one_thread(monkeypatch):
    """The jobs' conditions for the local baseline: one thread (a job runs on one), and jobs that import
    this checkout's package."""
    monkeypatch.setenv("PYTHONPATH", str(Path(newtonian_vae.__file__).parents[1]))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def sweep(out: Path, seeds: int, *flags: str) -> dict:
    argv = ["sweep", "point_mass", *SMALL, "--seed-count", str(seeds), "--out", str(out), *flags]
    assert main(argv) == 0
    return json.loads((out / "sweep.json").read_text())


def numbers(result: dict) -> dict:
    """The report's numbers, without wall-clock times and the paths of the runs."""
    kept = lambda k: not k.endswith(("seconds", "frames_per_s")) and k not in ("run", "figures")  # noqa: E731
    rows = [{k: v for k, v in r.items() if kept(k)} for r in result["runs"]]
    spread = {k: v for k, v in result["spread"].items() if k != "train_seconds"}
    return {"rows": rows, "spread": spread, "threshold": result["threshold"]}


@pytest.mark.slow
def test_submitit_jobs_give_the_local_numbers_and_a_second_call_collects_them(tmp_path, one_thread, capsys):
    local = sweep(tmp_path / "local", 2)
    jobs = sweep(tmp_path / "jobs", 2, "--launcher", "submitit-local")
    assert numbers(jobs) == numbers(local)
    for k in range(2):
        assert ident.digest(tmp_path / "jobs" / f"seed_{k}") == ident.digest(tmp_path / "local" / f"seed_{k}")
    record = json.loads((tmp_path / "jobs" / "jobs" / JOBS_RECORD).read_text())
    ids = {r["tag"]: r["job_id"] for r in record.values()}
    assert sorted(ids) == ["seed 0", "seed 1"] and len(set(ids.values())) == 2
    pickles = sorted(p.name for p in (tmp_path / "jobs" / "jobs").glob("*_submitted.pkl"))
    capsys.readouterr()
    again = sweep(tmp_path / "jobs", 2, "--launcher", "submitit-local")
    out = capsys.readouterr().out
    assert all(f"[seed {k}] collecting job {ids[f'seed {k}']}" in out for k in range(2)), out
    assert "submitted job" not in out
    assert sorted(p.name for p in (tmp_path / "jobs" / "jobs").glob("*_submitted.pkl")) == pickles
    assert json.loads((tmp_path / "jobs" / "jobs" / JOBS_RECORD).read_text()) == record
    assert numbers(again) == numbers(local)


@pytest.mark.slow
def test_a_preempted_job_is_requeued_and_resumes_its_run_to_the_uninterrupted_checkpoint(tmp_path, one_thread):
    budget = ["--set", "train.epochs=5"]
    local = sweep(tmp_path / "local", 1, *budget)
    out, result = tmp_path / "jobs", {}
    submitter = threading.Thread(
        target=lambda: result.update(sweep(out, 1, *budget, "--launcher", "submitit-local")), daemon=True
    )
    submitter.start()
    run, deadline = out / "seed_0", time.time() + 60
    while not (run / "checkpoint.pt").exists():  # the first epoch is saved: preempt the second
        assert time.time() < deadline and submitter.is_alive(), "the job wrote no checkpoint"
        time.sleep(0.01)
    os.kill(int((run / LOCK_NAME).read_text()), signal.SIGUSR2)  # the lock names the process training the run
    submitter.join(120)
    assert result, "the sweep did not finish"
    (log,) = (out / "jobs").glob("*_0_log.out")
    text = log.read_text()
    assert "this job is preempted" in (out / "jobs" / log.name.replace(".out", ".err")).read_text() + text
    resumed = [line for line in text.splitlines() if "resuming" in line]
    assert len(resumed) == 1 and int(resumed[0].rsplit(" ", 1)[1]) < 5, text  # resumed mid-training
    assert len(json.loads((out / "jobs" / JOBS_RECORD).read_text())) == 1  # requeued, not submitted again
    assert ident.digest(run) == ident.digest(tmp_path / "local" / "seed_0")
    assert numbers(result) == numbers(local)


def refuse(k: int, episodes, log):
    """A run that fails (in the job's process, which imports it from this module)."""
    log(f"{len(episodes.frames)} episodes")
    raise UserError(f"run {k}: refused on purpose")


@pytest.mark.slow
def test_a_failed_job_is_named_in_one_line_with_its_log(tmp_path, tiny_episodes, one_thread, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([os.environ["PYTHONPATH"], str(Path(__file__).parents[1])]))
    data = tmp_path / "episodes.npz"
    tiny_episodes.save(data)
    launcher = Launcher("submitit-local", tmp_path / "jobs")
    with pytest.raises(UserError) as e:
        submit_runs(refuse, [("run 3", (3,), {})], data, launcher, log=lambda _: None)
    (message,) = str(e.value).splitlines()
    assert message.startswith("1 of 1 runs failed: run 3: run 3: refused on purpose (log ") and "_0_log.err" in message
    (log,) = (tmp_path / "jobs").glob("*_0_log.out")
    assert f"[run 3] {len(tiny_episodes.frames)} episodes" in log.read_text()  # the job loaded the data itself
