"""``nvae reproduce``: every budget's commands are valid, a run writes every section, a second call
reuses every finished step made by the same code, a step made by other code is rerun (or, with
``reuse_stale``, reused and marked), and a failed step is reported without a marker. The verdict
rules are in test_reproduce_verdicts.py."""

import json
import subprocess

import pytest

from newtonian_vae import reproduce
from newtonian_vae.cli import _parser
from newtonian_vae.errors import UserError
from newtonian_vae.protocol import NOISE_CURVE
from newtonian_vae.standin import parser as standin_parser

from ..fakes import compare_report, dmp_report

TITLES = ("Fig. 2", "Fig. 4", "Table 1", "Fig. 5", "Fig. 6", "Fig. 7")
CODE = {"version": "c0de-dirty", "commit": "c0de", "dirty": True}
OTHER = {"version": "0ther", "commit": "0ther", "dirty": False}


@pytest.mark.parametrize("name", ["quick", "full", "tiny"])
def test_every_step_of_every_budget_is_a_valid_command(name, tmp_path):
    b = reproduce.budget(name, tmp_path)
    names = [s.name for s in b.steps]
    assert len(names) == len(set(names))
    for step in b.steps:
        parse = standin_parser() if step.module == "newtonian_vae.standin" else _parser()
        parse.parse_args(list(step.argv))  # exits on an unknown flag
        assert all(n in names[: names.index(step.name)] for n in step.needs), step.name
    assert {"contrast_point_mass", "contrast_reacher", "table1", "standin"} <= set(names)
    table1 = next(s for s in b.steps if s.name == "table1")
    for std in NOISE_CURVE:  # the noise curve: Table 1's rollouts again with more action noise, no GAIL
        step = next(s for s in b.steps if s.name == f"table1_noise_{std:g}")
        assert step.flag("--noise-std") == [f"{std:g}"] and "gail" not in step.flag("--methods")[0]
        assert step.flag("--seed") == table1.flag("--seed") and step.flag("--demo-counts") == table1.flag(
            "--demo-counts"
        )
    if name == "full":
        assert b.contrast == ("point_mass", "reacher", "fetch") and "dmp_latent" in names
        paper = next(s for s in b.steps if s.name == "dmp_latent_raw")  # Fig. 7 the paper's way
        assert paper.flag("--demo") == ["latent"] and paper.flag("--action") == ["raw"]
        assert all(s.flag("--action") is None for s in b.steps if s.name in ("dmp_visual", "dmp_latent"))


def test_jobs_reach_every_compare_step_and_do_not_stop_a_finished_step_being_reused(tmp_path):
    one, two = reproduce.budget("quick", tmp_path), reproduce.budget("quick", tmp_path, jobs=2)
    for a, b in zip(one.steps, two.steps, strict=True):
        if a.name.startswith("contrast_"):
            assert "--jobs" not in a.argv and b.argv[b.argv.index("--jobs") + 1] == "2"
            _parser().parse_args(list(b.argv))
        else:
            assert a == b
    step = one.steps[0]
    assert reproduce.step_key(step, CODE) == reproduce.step_key(two.steps[0], CODE)
    (tmp_path / "steps").mkdir()
    record = {"command": step.command(), "key": reproduce.step_key(step, CODE), "code": CODE, "seconds": 1.0}
    (tmp_path / "steps" / f"{step.name}.json").write_text(json.dumps(record))
    assert reproduce.runner._finished(tmp_path, two.steps[0], reproduce.step_key(two.steps[0], CODE)) == (record, False)
    other = reproduce.Step(step.name, (*step.argv, "--epochs", "3"), 1.0)
    assert reproduce.runner._finished(tmp_path, other, reproduce.step_key(other, CODE)) == (None, False)


def test_the_launcher_reaches_every_compare_step_and_does_not_stop_a_finished_step_being_reused(tmp_path):
    flags = ("--launcher", "slurm", "--partition", "gpu", "--gpus-per-run", "1", "--time-limit", "120")
    one, two = reproduce.budget("quick", tmp_path), reproduce.budget("quick", tmp_path, launcher=flags)
    for a, b in zip(one.steps, two.steps, strict=True):
        if a.name.startswith("contrast_"):
            assert "--launcher" not in a.argv and tuple(b.argv[b.argv.index("--launcher") :][:8]) == flags
            assert _parser().parse_args(list(b.argv)).launcher == "slurm"
            assert reproduce.step_key(a, CODE) == reproduce.step_key(b, CODE)
        else:
            assert a == b


def test_unknown_budget_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="--budget"):
        reproduce.budget("huge", tmp_path)


def _small(out):
    """The tiny budget's point-mass contrast (NewtonianVAE only) and its DMP: the rest is absent."""
    full = reproduce.budget("tiny", out)
    contrast = next(s for s in full.steps if s.name == "contrast_point_mass")
    argv = list(contrast.argv)
    i = argv.index("--models")
    argv[i + 1 : i + 5] = ["newtonian"]
    dmp = next(s for s in full.steps if s.name == "dmp_visual")
    return reproduce.Budget("tiny", [reproduce.Step(contrast.name, tuple(argv), 0.1), dmp])


@pytest.mark.slow
def test_report_has_every_section_and_a_second_call_reuses_everything(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    monkeypatch.setattr(reproduce.runner, "HEARTBEAT_S", 1.0)
    monkeypatch.setattr(reproduce.runner, "code_version", lambda: CODE)  # others may commit while it runs
    lines = []
    report = reproduce.run_reproduce(out, seed=0, log=lines.append, steps=_small(out))
    assert any(" min in (about " in line for line in lines)  # progress while a step runs
    assert [s["title"].split(":")[0] for s in report["sections"]] == list(TITLES)
    by = {s["title"].split(":")[0]: s for s in report["sections"]}
    assert by["Fig. 2"]["rows"] and by["Fig. 2"]["rows"][0][:2] == ["point_mass", "newtonian"]
    assert by["Fig. 7"]["rows"] and by["Fig. 7"]["verdict"] in ("reproduced", "partly", "not")
    for key in ("Table 1", "Fig. 5", "Fig. 6"):  # not part of this budget: said so, no figure
        assert by[key]["verdict"] == "not run" and not by[key]["rows"] and not by[key]["figures"]
        assert any("not part of this budget" in n for n in by[key]["notes"])
    compare_command = json.loads((out / "point_mass" / "report.json").read_text())["command"]
    assert "--epochs 1 --models newtonian --seed 0" in compare_command  # the budget it ran with
    md = (out / "report.md").read_text()
    assert all(f"## {t}" in md for t in TITLES) and "nvae compare point_mass" in md
    assert "Code: `c0de-dirty`" in md and "## Steps" in md
    assert json.loads((out / "report.json").read_text())["code"] == CODE
    for name, record in report["steps"].items():
        assert record["code"] == CODE and record["key"] and not record["reused"], name
        assert json.loads((out / "steps" / f"{name}.json").read_text())["key"] == record["key"]
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page and "http" not in page.split("<body>")[1]

    def no_child(*args, **kwargs):
        raise AssertionError("a finished step ran again")

    monkeypatch.setattr(subprocess, "Popen", no_child)
    again = reproduce.run_reproduce(out, seed=0, log=lambda *_: None, steps=_small(out))
    assert again["sections"] == report["sections"]
    assert all(r["reused"] and not r["stale"] for r in again["steps"].values())
    partial = reproduce.budget("tiny", out)  # the same two steps plus four never run
    partial.steps = [s if s.name != "contrast_point_mass" else _small(out).steps[0] for s in partial.steps]
    listed = reproduce.run_reproduce(out, log=lambda *_: None, steps=partial, report_only=True)
    assert listed["steps"]["table1"]["status"] == "not run yet" and listed["steps"]["dmp_visual"]["status"] == "ok"


@pytest.mark.slow
def test_a_failed_step_leaves_no_marker_and_its_dependents_are_skipped(tmp_path):
    out = tmp_path / "rep"
    bad = reproduce.Step("contrast_point_mass", ("compare", "nowhere", "--json", str(out / "x.json")), 0.1)
    dmp = reproduce.Step("dmp_visual", ("dmp", str(out / "missing")), 0.1, needs=("contrast_point_mass",))
    report = reproduce.run_reproduce(out, log=lambda *_: None, steps=reproduce.Budget("tiny", [bad, dmp]))
    assert report["steps"]["contrast_point_mass"]["status"] == "failed"
    assert report["steps"]["dmp_visual"]["status"] == "skipped"
    assert not (out / "steps").exists()
    assert "unknown environment" in (out / "logs" / "contrast_point_mass.log").read_text().lower()
    fig2 = report["sections"][0]
    assert fig2["verdict"] == "incomplete" and any("failed" in n for n in fig2["notes"])
    assert report["sections"][-1]["verdict"] == "incomplete"  # Fig. 7: its DMP step was skipped
    assert json.loads((out / "report.json").read_text())["steps"]["dmp_visual"]["needs"] == ["contrast_point_mass"]


def _fake_steps(out):
    """Two steps whose child is faked (:func:`_fake_child`): the point-mass contrast and a DMP on it."""
    results = out / "results"
    argv = ("compare", "point_mass", "--models", "newtonian", "--json", str(results / "contrast_point_mass.json"))
    contrast = reproduce.Step("contrast_point_mass", argv, 0.1)
    argv = (
        "dmp",
        str(out / "point_mass" / "newtonian"),
        "--start-offsets",
        "0",
        "--json",
        str(results / "dmp_visual.json"),
    )
    dmp = reproduce.Step("dmp_visual", argv, 0.1, needs=(contrast.name,))
    return reproduce.Budget("tiny", [contrast, dmp])


def _fake_child(ran):
    """A child that writes its step's result at once (no training) and notes that it ran."""

    def child(step, f, log_path, t0, log):
        ran.append(step.name)
        path = step.argv[step.argv.index("--json") + 1]
        if step.name.startswith("contrast_"):
            result = compare_report("point_mass", {"newtonian": (0.99, 1.0)})
        else:
            result = dmp_report("point_mass", "visual", [(0.0, 0.01)])
        reproduce.runner.write_json(path, result)
        return 0

    return child


def _made_by(out, budget, version):
    """Mark every step of ``budget`` finished by code ``version`` (``None``: a record from before keys)."""
    (out / "steps").mkdir(parents=True, exist_ok=True)
    for st in budget.steps:
        record = {"command": st.command(), "status": "ok", "seconds": 60.0}
        if version is not None:
            record |= {"key": reproduce.step_key(st, version), "code": version}
        (out / "steps" / f"{st.name}.json").write_text(json.dumps(record))


@pytest.mark.parametrize("made_by", [OTHER, None], ids=["other code", "no code recorded"])
def test_a_step_made_by_other_code_is_rerun(tmp_path, monkeypatch, made_by):
    out, ran = tmp_path / "rep", []
    monkeypatch.setattr(reproduce.runner, "_run_child", _fake_child(ran))
    monkeypatch.setattr(reproduce.runner, "code_version", lambda: CODE)
    b = _fake_steps(out)
    reproduce.run_reproduce(out, log=lambda *_: None, steps=b)  # the results files
    _made_by(out, b, made_by)
    ran.clear()
    lines = []
    report = reproduce.run_reproduce(out, log=lines.append, steps=b)
    assert ran == ["contrast_point_mass", "dmp_visual"]
    assert any("running it again (--reuse-stale reuses it)" in line for line in lines)
    for name, record in report["steps"].items():
        assert record["code"] == CODE and not record["reused"] and not record["stale"], name
        assert json.loads((out / "steps" / f"{name}.json").read_text())["code"] == CODE
    ran.clear()
    reproduce.run_reproduce(out, log=lambda *_: None, steps=b)
    assert ran == []  # now made by this code: reused


@pytest.mark.parametrize("made_by", [OTHER, None], ids=["other code", "no code recorded"])
def test_reuse_stale_reuses_a_step_made_by_other_code_and_says_so(tmp_path, monkeypatch, made_by):
    out, ran = tmp_path / "rep", []
    monkeypatch.setattr(reproduce.runner, "_run_child", _fake_child(ran))
    monkeypatch.setattr(reproduce.runner, "code_version", lambda: CODE)
    b = _fake_steps(out)
    reproduce.run_reproduce(out, log=lambda *_: None, steps=b)
    _made_by(out, b, made_by)
    ran.clear()
    report = reproduce.run_reproduce(out, log=lambda *_: None, steps=b, reuse_stale=True)
    assert ran == [] and report["code"] == CODE and report["reuse_stale"]
    assert report["command"].endswith("--reuse-stale")
    old = "unrecorded code" if made_by is None else OTHER["version"]
    for record in report["steps"].values():
        assert record["reused"] and record["stale"] and record.get("code") == made_by
    fig2 = report["sections"][0]
    assert any(f"`contrast_point_mass` is stale: made by {old}" in n for n in fig2["notes"])
    md = (out / "report.md").read_text()
    assert f"| `contrast_point_mass` | ok (reused, stale: other code, --reuse-stale) | `{old}`" in md
    assert "stale" in (out / "report.html").read_text()
    # the same settings are what a stale step may differ by: other settings are run again all the same
    wider = reproduce.Budget("tiny", [reproduce.Step(b.steps[0].name, (*b.steps[0].argv, "--epochs", "3"), 0.1)])
    reproduce.run_reproduce(out, log=lambda *_: None, steps=wider, reuse_stale=True)
    assert ran == ["contrast_point_mass"]


def test_report_only_names_a_stale_step_and_gives_no_verdict_from_it(tmp_path, monkeypatch):
    out, ran = tmp_path / "rep", []
    monkeypatch.setattr(reproduce.runner, "_run_child", _fake_child(ran))
    monkeypatch.setattr(reproduce.runner, "code_version", lambda: CODE)
    b = _fake_steps(out)
    reproduce.run_reproduce(out, log=lambda *_: None, steps=b)
    _made_by(out, reproduce.Budget("tiny", b.steps[:1]), OTHER)  # the contrast by other code, the DMP by this
    report = reproduce.run_reproduce(out, log=lambda *_: None, steps=b, report_only=True)
    contrast = report["steps"]["contrast_point_mass"]
    assert contrast["status"] == "stale" and contrast["made_by"] == OTHER and contrast["code"] == CODE
    assert report["steps"]["dmp_visual"]["status"] == "ok" and report["steps"]["dmp_visual"]["reused"]
    by = {s["title"].split(":")[0]: s for s in report["sections"]}
    assert by["Fig. 2"]["verdict"] == "incomplete" and by["Fig. 7"]["verdict"] == "incomplete"
    assert any("was made by 0ther: rerun it, or `--reuse-stale`" in n for n in by["Fig. 2"]["notes"])
    assert (
        reproduce.run_reproduce(out, log=lambda *_: None, steps=b, report_only=True, reuse_stale=True)["sections"][0][
            "verdict"
        ]
        == "partly"
    )


def test_the_cli_takes_reuse_stale():
    assert _parser().parse_args(["reproduce", "--reuse-stale"]).reuse_stale
    assert not _parser().parse_args(["reproduce"]).reuse_stale


def test_a_stale_step_whose_rerun_fails_leaves_no_record_to_reuse(tmp_path, monkeypatch):
    out, ran = tmp_path / "rep", []
    monkeypatch.setattr(reproduce.runner, "_run_child", _fake_child(ran))
    monkeypatch.setattr(reproduce.runner, "code_version", lambda: CODE)
    b = reproduce.Budget("tiny", _fake_steps(out).steps[:1])
    reproduce.run_reproduce(out, log=lambda *_: None, steps=b)
    _made_by(out, b, OTHER)
    monkeypatch.setattr(reproduce.runner, "_run_child", lambda *args: 1)
    report = reproduce.run_reproduce(out, log=lambda *_: None, steps=b)
    assert report["steps"]["contrast_point_mass"]["status"] == "failed"
    assert not (out / "steps" / "contrast_point_mass.json").exists()
    again = reproduce.run_reproduce(out, log=lambda *_: None, steps=b, report_only=True, reuse_stale=True)
    assert again["steps"]["contrast_point_mass"]["status"] == "not run yet"
