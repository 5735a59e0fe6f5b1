"""``nvae reproduce``: every budget's commands are valid, a run writes every section, a second call
reuses every finished step, and a failed step is reported without a marker."""

import json
import subprocess

import pytest

from newtonian_vae import reproduce
from newtonian_vae.cli import _parser
from newtonian_vae.errors import UserError
from newtonian_vae.standin import parser as standin_parser

TITLES = ("Fig. 2", "Fig. 4", "Table 1", "Fig. 5", "Fig. 6", "Fig. 7")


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
    if name == "full":
        assert b.contrast == ("point_mass", "reacher", "fetch") and "dmp_latent" in names


def test_jobs_reach_every_compare_step_and_do_not_stop_a_finished_step_being_reused(tmp_path):
    one, two = reproduce.budget("quick", tmp_path), reproduce.budget("quick", tmp_path, jobs=2)
    for a, b in zip(one.steps, two.steps, strict=True):
        if a.name.startswith("contrast_"):
            assert "--jobs" not in a.argv and b.argv[b.argv.index("--jobs") + 1] == "2"
            _parser().parse_args(list(b.argv))
        else:
            assert a == b
    step = one.steps[0]
    (tmp_path / "steps").mkdir()
    (tmp_path / "steps" / f"{step.name}.json").write_text(json.dumps({"command": step.command(), "seconds": 1.0}))
    assert reproduce._done(tmp_path, two.steps[0]) is not None
    other = reproduce.Step(step.name, (*step.argv, "--epochs", "3"), 1.0)
    assert reproduce._done(tmp_path, other) is None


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


def test_report_has_every_section_and_a_second_call_reuses_everything(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    monkeypatch.setattr(reproduce, "HEARTBEAT_S", 1.0)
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
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page and "http" not in page.split("<body>")[1]

    def no_child(*args, **kwargs):
        raise AssertionError("a finished step ran again")

    monkeypatch.setattr(subprocess, "Popen", no_child)
    again = reproduce.run_reproduce(out, seed=0, log=lambda *_: None, steps=_small(out))
    assert again["sections"] == report["sections"]
    partial = reproduce.budget("tiny", out)  # the same two steps plus four never run
    partial.steps = [s if s.name != "contrast_point_mass" else _small(out).steps[0] for s in partial.steps]
    listed = reproduce.run_reproduce(out, log=lambda *_: None, steps=partial, report_only=True)
    assert listed["steps"]["table1"]["status"] == "not run yet" and listed["steps"]["dmp_visual"]["status"] == "ok"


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
    assert fig2["verdict"] == "not run" and any("failed" in n for n in fig2["notes"])
    assert json.loads((out / "report.json").read_text())["steps"]["dmp_visual"]["needs"] == ["contrast_point_mass"]
