"""Independent runs (a compare's models and seeds, a sweep's seeds) side by side in worker
processes, one CPU thread each.

A run's epoch does not fill the cores of a small machine, and a multi-seed contrast is a dozen
runs that share nothing but their data file: ``--jobs N`` trains, evaluates and controls N of them
at once. Each worker loads the data itself and logs with its run's name in front. A run made in a
worker is the run ``OMP_NUM_THREADS=1`` gives in one process (the same seed gives the same run on
the same number of threads)."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path

from .data.episodes import load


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


def map_runs(fn: Callable, tasks: Sequence[tuple[str, tuple, dict]], episodes, data_path: Path, jobs: int, log=print):
    """``[fn(*args, episodes=episodes, log=log, **kwargs) for tag, args, kwargs in tasks]``, with
    ``jobs`` of them at a time in worker processes when ``jobs > 1`` (``fn`` a module-level
    function). The first failure cancels the tasks not yet started and is raised once the
    running ones end; a new run that fails leaves nothing behind (``workflow.run_training``)."""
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
