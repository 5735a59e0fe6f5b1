"""Runs side by side in worker processes (``--jobs``): results in task order, the data loaded in
each worker, one thread each, and a failure raised (``nvae compare --jobs``: tests/cli/test_cli.py)."""

import os

import pytest
import torch

from newtonian_vae.errors import UserError
from newtonian_vae.jobs import map_runs


def frames_of(k: int, episodes, log, fail: bool = False) -> tuple:
    log(f"task {k}")
    if fail:
        raise UserError(f"task {k} failed")
    return k, int(episodes.frames.shape[0]), os.getpid(), torch.get_num_threads()


@pytest.mark.slow
def test_map_runs_keeps_task_order_loads_the_data_in_each_worker_and_raises_the_first_failure(
    tmp_path, tiny_episodes, capfd
):
    data = tmp_path / "episodes.npz"
    tiny_episodes.save(data)
    tasks = [(f"t{k}", (k,), {}) for k in range(3)]
    serial = map_runs(frames_of, tasks, tiny_episodes, data, 1)
    assert [r[:2] for r in serial] == [(k, len(tiny_episodes.frames)) for k in range(3)]
    assert {r[2] for r in serial} == {os.getpid()}
    side_by_side = map_runs(frames_of, tasks, None, data, 2)  # workers load ``data`` themselves
    assert [r[:2] for r in side_by_side] == [r[:2] for r in serial]
    assert os.getpid() not in {r[2] for r in side_by_side} and {r[3] for r in side_by_side} == {1}
    assert "[t2] task 2" in capfd.readouterr().out
    with pytest.raises(UserError, match="task 1 failed"):
        map_runs(frames_of, [("a", (0,), {}), ("b", (1,), {"fail": True})], None, data, 2)
