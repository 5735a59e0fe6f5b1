"""The environment revision: data and runs record the simulator's revision, and nothing trains or
controls a run in a revision other than its data's."""

import json
from dataclasses import replace

import numpy as np
import pytest

from newtonian_vae.cli import main
from newtonian_vae.data.episodes import load
from newtonian_vae.envs.point_mass import PointMass
from newtonian_vae.errors import UserError
from newtonian_vae.train.config import load_run_config
from newtonian_vae.workflow import check_env_revision, prepare_run, run_env


def _changed(monkeypatch):
    """Point mass as if a later release had changed its frames (revision 2)."""
    monkeypatch.setattr(PointMass, "revision", 2)
    monkeypatch.setattr(PointMass, "revision_notes", {2: "the ball drawn twice as large"})


def test_data_record_the_revision_and_files_from_before_it_read_without_one(tmp_path, tiny_episodes):
    assert tiny_episodes.env_revision == PointMass.revision == 1
    tiny_episodes.save(tmp_path / "new.npz")
    assert load(tmp_path / "new.npz").env_revision == 1
    with np.load(tmp_path / "new.npz") as z:  # a file written before the field existed
        np.savez(tmp_path / "old.npz", **{k: z[k] for k in z.files if k != "env_revision"})
    assert load(tmp_path / "old.npz").env_revision is None
    with np.load(tmp_path / "new.npz") as z:
        np.savez(tmp_path / "bad.npz", **{**{k: z[k] for k in z.files}, "env_revision": np.float64(1.5)})
    with pytest.raises(UserError, match=r"bad.npz: field 'env_revision' should be a positive integer"):
        load(tmp_path / "bad.npz")


def test_a_run_records_its_datas_revision_and_is_refused_in_another(tmp_path, tiny_episodes, monkeypatch, capsys):
    from newtonian_vae.train.config import NewtonianConfig, RunConfig, TrainConfig

    fresh = RunConfig(
        data="tiny",
        env="point_mass",
        dt=tiny_episodes.dt,
        action_dim=2,
        image_size=64,
        newtonian=NewtonianConfig(channels=8, dt=tiny_episodes.dt),
        train=TrainConfig(epochs=1, batch_size=4, window=5),
    )
    cfg, is_new = prepare_run(tmp_path / "run", tiny_episodes, fresh)
    assert is_new and cfg.env_revision == 1
    run_env(cfg, "RUN").close()  # today's revision: no word
    assert capsys.readouterr().err == ""

    _changed(monkeypatch)
    want = r"collected in point_mass revision 1, but this release simulates revision 2 \(revision 2: the ball drawn"
    with pytest.raises(UserError, match="RUN: " + want):
        run_env(cfg, "RUN")
    with pytest.raises(UserError, match="tiny: " + want):
        prepare_run(tmp_path / "run2", tiny_episodes, fresh)
    assert not (tmp_path / "run2").exists()
    # data from before the record: one warning line, and the work goes on
    run_env(replace(cfg, env_revision=None), "OLD").close()
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("warning: OLD: no point_mass revision recorded") and "revision 2 (the ball" in line
    monkeypatch.undo()
    check_env_revision("point_mass", None, "OLD")  # an environment that never changed: nothing to say
    assert capsys.readouterr().err == ""


def test_control_refuses_a_run_of_another_revision_in_one_line(tiny_pm_run, tmp_path, monkeypatch, capsys):
    assert load_run_config(tiny_pm_run).env_revision == 1
    assert json.loads((tiny_pm_run / "config.json").read_text())["env_revision"] == 1
    _changed(monkeypatch)
    out = tmp_path / "c.json"
    assert main(["control", str(tiny_pm_run), "--episodes", "1", "--steps", "2", "--json", str(out)]) != 0
    (err,) = capsys.readouterr().err.strip().splitlines()
    assert "collected in point_mass revision 1, but this release simulates revision 2" in err
    assert not out.exists()
