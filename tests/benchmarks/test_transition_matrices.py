"""The transition-matrix report (benchmarks/transition_matrices.py) on models whose A, B, C are set by hand."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from newtonian_vae.models.newtonian import NewtonianConfig, NewtonianVAE

_spec = importlib.util.spec_from_file_location(
    "transition_matrices", Path(__file__).parents[2] / "benchmarks" / "transition_matrices.py"
)
tm = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tm)

DT = 0.5
A = np.array([[-0.2, 0.1], [0.0, -0.4]])
B = np.array([[-1.0, 3.0], [-1.0, -2.0]])  # symmetric part [[-1, 1], [1, -2]]: eigenvalues (-3 +- sqrt 5) / 2
C = np.array([[2.0, 1.0], [0.0, 1.0]])


def _constant_full(a, b, c, **config) -> NewtonianVAE:
    """A Full-NewtonianVAE whose ``f`` outputs ``a, b, c`` whatever its input."""
    model = NewtonianVAE(2, NewtonianConfig(transition="full", dt=DT, **config), image_size=16)
    with torch.no_grad():
        model.transition.f[-1].weight.zero_()
        model.transition.f[-1].bias.copy_(torch.as_tensor(np.concatenate([a.ravel(), b.ravel(), c.ravel()])))
    return model


def _episodes(steps=9, episodes=3, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(episodes, steps + 1, 2)), rng.uniform(-1, 1, size=(episodes, steps, 2))


def test_a_full_model_set_by_hand_gives_its_ratios_eigenvalues_and_damping():
    x, u = _episodes()
    stats = {"axes": [1, 0], "signs": [1, -1], "low": [-2.0, -1.0], "high": [2.0, 1.0]}
    r = tm.matrix_stats(_constant_full(A, B, C), x, u, DT, stats)
    assert r["steps"] == 3 * 8  # t = 1 .. T - 1 of each episode
    off = r["offdiag"]
    assert off["C"]["median"] == pytest.approx(1 / np.sqrt(5))
    assert off["B"]["median"] == pytest.approx(np.sqrt(10) / np.sqrt(5))
    assert off["A"]["median"] == pytest.approx(0.1 / np.sqrt(0.2))
    assert r["eig_C"]["real"]["median"] == pytest.approx([1.0, 2.0])
    assert r["eig_dt2C"]["real"]["median"] == pytest.approx([0.25, 0.5])
    assert r["eig_symB"]["median"] == pytest.approx([(-3 - np.sqrt(5)) / 2, (-3 + np.sqrt(5)) / 2])
    assert r["share_symB_negative"] == 1.0
    # B's eigenvalues: -1.5 +- i sqrt(11) / 2 (a rotation the diagonal model cannot have)
    assert r["eig_dtB"]["real"]["median"] == pytest.approx([DT * -1.5] * 2)
    assert sorted(r["eig_dtB"]["imag"]["median"]) == pytest.approx([-DT * np.sqrt(11) / 2, DT * np.sqrt(11) / 2])
    # loop gain: rows (axis 1, sign +1), (axis 0, sign -1); columns over h of axes 1, 0 (1 and 2)
    gain = np.array([[0.0 / 1, 1.0 / 2], [-2.0 / 1, -1.0 / 2]])
    expected = np.sort_complex(np.linalg.eigvals(gain))
    assert r["eig_gain"]["real"]["median"] == pytest.approx(expected.real.tolist())
    assert r["share_gain_stable"] == 0.0  # that sign on axis 0 makes P-control drive it away
    assert r["floor"]["applied"] is False


def test_a_diagonal_full_model_reads_zero_off_diagonal_and_positive_loop_gain():
    x, u = _episodes()
    stats = {"axes": [0, 1], "signs": [1, 1], "low": [-1.0, -1.0], "high": [1.0, 1.0]}
    r = tm.matrix_stats(_constant_full(np.zeros((2, 2)), -np.eye(2), 4 * np.eye(2)), x, u, DT, stats)
    assert [r["offdiag"][k]["median"] for k in "ABC"] == [0.0, 0.0, 0.0]
    assert r["eig_C"]["real"]["median"] == pytest.approx([4.0, 4.0])
    assert r["share_gain_stable"] == 1.0


def test_the_floor_is_read_as_applied_on_the_diagonal_model_and_not_on_the_full_one():
    x, u = _episodes()
    floor = 0.5
    diag = NewtonianVAE(2, NewtonianConfig(dt=DT, action_gain_min=floor), image_size=16)
    with torch.no_grad():  # log(C - c_min) at its lower bound: C = c_min + e^-8, on the floor
        diag.transition.f[-1].weight.zero_()
        diag.transition.f[-1].bias[4:] = -20.0
    r = tm.matrix_stats(diag, x, u, DT, {})
    assert r["floor"]["applied"] is True
    assert r["floor"]["share_on_floor"] == 1.0
    assert r["floor"]["diag_dt2C_over_floor"]["median"] == pytest.approx([1.0, 1.0], abs=1e-3)
    assert r["offdiag"]["C"]["median"] == 0.0
    full = tm.matrix_stats(_constant_full(A, B, C, action_gain_min=floor), x, u, DT, {})
    assert full["floor"]["applied"] is False and full["floor"]["action_gain_min"] == floor
    # dt^2 C's diagonal, 0.5 and 0.25, against the floor of 0.5 that it does not apply
    assert full["floor"]["diag_dt2C_over_floor"]["median"] == pytest.approx([1.0, 0.5])
    assert full["floor"]["share_on_floor"] == 0.5 and full["floor"]["share_below_floor"] == 0.5  # axis 1 is below it


def test_a_trained_run_is_read_through_the_library_and_its_steps_match_the_model(tiny_pm_run, tmp_path):
    out = tmp_path / "m.json"
    assert tm.main([str(tiny_pm_run), "--episodes", "2", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert "code_version" in doc and doc["runs"][0]["settings"]["model"] == "newtonian"
    row = doc["runs"][0]
    assert row["data_is_training_data"] and row["episodes"] == 2 and row["steps"] == 2 * 9
    # the first episode's mean C against the model's own summary of the same steps
    from newtonian_vae.api import load_run
    from newtonian_vae.data.episodes import load

    run = load_run(tiny_pm_run)
    eps = load(run.config.data)
    x = torch.as_tensor(run.encode(eps.frames[0]))
    expected = run.model.dynamics_summary(x, torch.as_tensor(eps.actions[0], dtype=torch.float32))["C"]
    one = tm.matrix_stats(run.model, x.numpy()[None].astype(np.float64), eps.actions[:1], run.config.dt, {})
    assert np.diagonal(np.asarray(one["mean"]["C"])) == pytest.approx(expected, rel=1e-5)
