"""The pre-registered contrast (benchmarks/preregistered/): its file states runnable settings and the
rules the code applies, and its verdicts are those rules."""

import importlib.util
import json
from pathlib import Path

import pytest

from newtonian_vae.envs import names
from newtonian_vae.errors import UserError
from newtonian_vae.pipeline import check_overrides, get_preset
from newtonian_vae.reports import CompareReport
from newtonian_vae.settings import parse_overrides
from tests.fakes import compare_report

_path = Path(__file__).parents[2] / "benchmarks" / "preregistered" / "run.py"
_spec = importlib.util.spec_from_file_location("preregistered_run", _path)
prereg = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(prereg)


def test_the_registration_names_distinct_fresh_seeds_and_runnable_settings():
    reg = prereg.registration()
    seeds = []
    for env, c in reg["contrast"].items():
        assert env in names() and c["models"][0] == "newtonian"
        seeds += [*range(c["seed"], c["seed"] + c["seeds"]), c["eval_seed"], c["control_seed"]]
    assert len(seeds) == len(set(seeds))
    a = reg["ablation"]
    assert a["data_seed"] == reg["contrast"][a["env"]]["seed"]  # the same data as the reacher's contrast
    for row, spec in a["rows"].items():
        assert spec["env"] in names(), row
        overrides = parse_overrides([*spec["set"], f"train.epochs={a['epochs']}"])
        check_overrides(get_preset(spec["env"], "default"), overrides, env=spec["env"])


def test_a_registered_rule_that_differs_from_the_code_is_refused(tmp_path, monkeypatch):
    reg = json.loads(prereg.REGISTRATION.read_text())
    reg["verdict"]["fig4"]["margin"] = 0.1
    changed = tmp_path / "contrast.json"
    changed.write_text(json.dumps(reg))
    monkeypatch.setattr(prereg, "REGISTRATION", changed)
    with pytest.raises(UserError, match="verdict.fig4 registers 0.9 / 0.1"):
        prereg.registration()


def test_the_verdicts_are_the_registered_rule_on_the_models_means():
    report = CompareReport.model_validate(
        compare_report("point_mass", {"newtonian": (0.99, 1.0), "full-newtonian": (0.98, 0.95), "vae": (0.5, 0.2)})
    )
    v = prereg.verdicts(report)
    assert v["fig2"]["verdict"] == "partly" and v["fig2"]["baselines"] == {"full-newtonian": 0.98, "vae": 0.5}
    assert v["fig4"]["verdict"] == "partly"  # PID 100% against 95%: the margin of 20 points is missed
    alone = CompareReport.model_validate(compare_report("point_mass", {"newtonian": (0.99, 1.0), "vae": (0.5, 0.2)}))
    assert prereg.verdicts(alone)["fig4"]["verdict"] == "reproduced"
