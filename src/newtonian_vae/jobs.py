"""Independent runs (a compare's models and seeds, a sweep's seeds) side by side in worker
processes, one CPU thread each.

A run's epoch does not fill the cores of a small machine, and a multi-seed contrast is a dozen
runs that share nothing but their data file: ``--jobs N`` trains, evaluates and controls N of them
at once. Each worker loads the data itself and logs with its run's name in front. A run made in a
worker is the run ``OMP_NUM_THREADS=1`` gives in one process (the same seed gives the same run on
the same number of threads)."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path

from .data.episodes import load
from .errors import UserError
from .io import write_json


def _worker_init() -> None:
    import torch

    os.environ["TQDM_DISABLE"] = "1"  # two progress bars on one terminal read as noise
    torch.set_num_threads(1)


@lru_cache(maxsize=1)
def _episodes(data_path: str):
    """The data file, read once per worker however many of its tasks the worker runs."""
    return load(Path(data_path))


def _call(fn: Callable, data_path: str, tag: str, args: tuple, kwargs: dict):
    def log(message: str) -> None:
        print(f"[{tag}] {message}", flush=True)

    return fn(*args, episodes=_episodes(data_path), log=log, **kwargs)


def map_runs(
    fn: Callable,
    tasks: Sequence[tuple[str, tuple, dict]],
    episodes,
    data_path: Path,
    jobs: int,
    log=print,
    launcher: Launcher | None = None,
):
    """``[fn(*args, episodes=episodes, log=log, **kwargs) for tag, args, kwargs in tasks]``, with
    ``jobs`` of them at a time in worker processes when ``jobs > 1`` (``fn`` a module-level
    function). The first failure cancels the tasks not yet started and is raised once the
    running ones end; a new run that fails leaves nothing behind (``workflow.run_training``).
    A ``launcher`` other than ``local`` runs each task as a job of its engine (:func:`submit_runs`)."""
    if launcher is not None and launcher.kind != "local":
        return submit_runs(fn, tasks, data_path, launcher, log)
    if jobs <= 1 or len(tasks) <= 1:
        return [fn(*args, episodes=episodes, log=log, **kwargs) for _, args, kwargs in tasks]
    log(f"{len(tasks)} runs, {min(jobs, len(tasks))} at a time (one thread each)")
    with ProcessPoolExecutor(min(jobs, len(tasks)), mp_context=get_context("spawn"), initializer=_worker_init) as pool:
        futures = [pool.submit(_call, fn, str(data_path), tag, args, kwargs) for tag, args, kwargs in tasks]
        done, _ = wait(futures, return_when=FIRST_EXCEPTION)
        failed = [f for f in futures if f in done and f.exception() is not None]
        if failed:
            for f in futures:
                f.cancel()
            raise failed[0].exception()
        return [f.result() for f in futures]


#: ``--launcher``: this process or its ``--jobs`` workers; one Slurm job per run; one job per run as a
#: process on this machine through submitit's local executor (a workstation, and the tests).
LAUNCHERS = ("local", "slurm", "submitit-local")
#: How many times a job that ran out of its time limit is requeued (a preempted job always is).
MAX_TIMEOUTS = 5
#: The jobs submitted from the launcher's folder, by the call each makes (:func:`task_key`):
#: ``{key: {"job_id", "tag"}}`` (experiments that share the folder do not collide).
JOBS_RECORD = "nvae_jobs.json"
#: A job engine's run that asks for no time limit: submitit-local's (a week).
_NO_LIMIT_MIN = 7 * 24 * 60
#: Slurm states of a job that will still write its result.
_SLURM_ALIVE = {"PENDING", "RUNNING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "CONFIGURING", "COMPLETING",
                "RESIZING", "SUSPENDED", "SIGNALING", "STAGE_OUT"}  # fmt: skip


@dataclass(frozen=True)
class Launcher:
    """Where an experiment's runs go (``kind`` one of :data:`LAUNCHERS`): the job engine's logs and
    pickles in ``folder``; Slurm's ``partition`` (``None``: the cluster's default), GPUs per run and
    time limit per job in minutes (a run longer than that goes on from its checkpoint in a requeued job)."""

    kind: str = "local"
    folder: Path | None = None
    partition: str | None = None
    gpus_per_run: int = 0
    time_limit: int = 60

    def under(self, out: Path) -> Launcher:
        """This launcher, its folder ``out/jobs`` unless one was given."""
        return self if self.folder is not None else replace(self, folder=Path(out) / "jobs")


class RunJob:
    """One run as a job: ``fn(*args, episodes=<data_path's episodes>, log=..., **kwargs)`` on one thread,
    the call ``map_runs`` makes locally, returned as ``(key, result)`` (``key``: :func:`task_key`, which
    tells a later call that this result is of its own call). Preempted or out of time, the job is
    requeued with this same call (submitit calls :meth:`checkpoint`): the run resumes from its last checkpoint."""

    def __init__(self, fn: Callable, data_path: Path, tag: str, args: tuple, kwargs: dict):
        self.fn, self.data_path, self.tag, self.args, self.kwargs = fn, str(data_path), tag, args, kwargs
        self.key = task_key(fn, data_path, args, kwargs)

    def __call__(self):
        _worker_init()
        return self.key, _call(self.fn, self.data_path, self.tag, self.args, self.kwargs)

    def checkpoint(self, *args, **kwargs):
        import submitit

        return submitit.helpers.DelayedSubmission(self)


def task_key(fn: Callable, data_path: Path, args: tuple, kwargs: dict) -> str:
    """A digest of the call a task makes: a job's result is collected only for the same call."""
    blob = pickle.dumps((fn.__module__, fn.__qualname__, str(data_path), args, sorted(kwargs.items())))
    return hashlib.sha256(blob).hexdigest()


def _record(path: Path) -> dict:
    """The jobs an earlier call recorded (none where the file is absent or does not read)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) else {}


def slurm_parameters(launcher: Launcher, tag: str) -> dict:
    """The ``SlurmExecutor`` parameters of run ``tag``'s job: one task on one CPU, the GPUs and time limit
    asked for, the partition where one was given."""
    return {
        "job_name": "nvae-" + "-".join(tag.split()),
        "time": launcher.time_limit,
        "gpus_per_node": launcher.gpus_per_run or None,
        "cpus_per_task": 1,
        "ntasks_per_node": 1,
        "nodes": 1,
        **({"partition": launcher.partition} if launcher.partition else {}),
    }


def _executor(launcher: Launcher):
    import submitit

    folder = Path(launcher.folder)  # one folder: submitit names each job's files by its id
    if launcher.kind == "slurm":
        return submitit.SlurmExecutor(folder, max_num_timeout=MAX_TIMEOUTS), submitit.SlurmJob
    ex = submitit.LocalExecutor(folder, max_num_timeout=MAX_TIMEOUTS)
    ex.update_parameters(timeout_min=_NO_LIMIT_MIN)
    return ex, submitit.LocalJob


def _collectable(job, kind: str, key: str) -> bool:
    """Whether an earlier call's ``job`` has the result of call ``key`` or will write it (else the run is
    submitted again)."""
    result = job.paths.result_pickle
    if result.exists():
        try:
            with open(result, "rb") as f:
                status, value = pickle.load(f)
            return status == "success" and value[0] == key
        except Exception:  # an unreadable or foreign result: run the job again (the run resumes from its checkpoint)
            return False
    # an earlier call's local job died with that call; a Slurm job outlives the call that submitted it
    return kind == "slurm" and job.state in _SLURM_ALIVE


def _failure(error: BaseException) -> str:
    """One line of a job's failure: the last line of its traceback (the run's own one-line error, where it
    raised one), or, for a job that ended without a result, the first lines of submitit's message."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    if "with trace:" in str(error):  # submitit's FailedJobError: the traceback between two dashed lines
        dashes = [i for i, line in enumerate(lines) if set(line) == {"-"}]
        if len(dashes) >= 2 and dashes[1] > dashes[0] + 1:
            return lines[dashes[1] - 1].removeprefix("newtonian_vae.errors.UserError: ")
    return " ".join(lines[:2]) if lines else type(error).__name__


def submit_runs(fn: Callable, tasks: Sequence[tuple[str, tuple, dict]], data_path: Path, launcher: Launcher, log=print):
    """``map_runs``'s list through a job engine: one job per task (:class:`RunJob`), all submitted at
    once, waited for, results in task order. The jobs are recorded in ``launcher.folder``
    (:data:`JOBS_RECORD`): a second call collects a task's earlier job (finished, or on Slurm still
    queued or running) when it makes the same call, and submits the others. Failed runs are named in
    one line once every job has ended; the others' results stay for the next call to collect."""
    folder = Path(launcher.folder)
    executor, job_class = _executor(launcher)
    record = _record(folder / JOBS_RECORD)
    jobs = []
    for tag, args, kwargs in tasks:
        key = task_key(fn, data_path, args, kwargs)
        earlier, job = record.get(key), None
        if isinstance(earlier, dict) and "job_id" in earlier:
            job = job_class(folder, str(earlier["job_id"]))
            if _collectable(job, launcher.kind, key):
                log(f"[{tag}] collecting job {job.job_id}")
            else:
                job = None
        if job is None:
            if launcher.kind == "slurm":
                executor.update_parameters(**slurm_parameters(launcher, tag))
            try:
                job = executor.submit(RunJob(fn, data_path, tag, args, kwargs))
            except Exception as e:  # sbatch refused it (a partition, a limit): the jobs already submitted go on
                raise UserError(f"--launcher {launcher.kind}: submitting {tag} failed: {_failure(e)}") from None
            log(f"[{tag}] submitted job {job.job_id} ({launcher.kind}; log {job.paths.stdout})")
            record[key] = {"job_id": job.job_id, "tag": tag}
            write_json(folder / JOBS_RECORD, record)
        jobs.append(job)
    results, failed = [], []
    for (tag, _, _), job in zip(tasks, jobs, strict=True):
        try:
            results.append(job.result()[1])
        except Exception as e:  # the job's error (submitit.core.utils.FailedJobError) or a lost job
            failed.append(f"{tag}: {_failure(e)} (log {job.paths.stderr})")
    if failed:
        raise UserError(f"{len(failed)} of {len(tasks)} runs failed: " + "; ".join(failed))
    return results
