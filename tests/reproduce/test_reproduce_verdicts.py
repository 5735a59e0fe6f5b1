"""``nvae reproduce``'s verdict rules, one table per row of docs/reproduce.md's verdict table.

Each case writes fake step records and result files (no training) and reads the verdict that
``build_sections`` gives the item; the failure cases (a failed, skipped or missing step, a missing
environment, model, row or cell, an empty summary) must read "incomplete", never a better verdict.
"""

import json

import pytest

from newtonian_vae import reproduce
from newtonian_vae.reports import CompareReport, DmpReport, ImitationReport, StandinReport

from ..fakes import compare_report, dmp_report, imitation_report, standin_report

GOOD = {"newtonian": (0.99, 1.0), "full-newtonian": (0.80, 0.5), "e2c": (0.80, 0.5), "vae": (0.70, 0.4)}


def _compare(env, models=None, **change):
    """An ``nvae compare`` report: ``models`` maps each model to (min |correlation|, PID success), either
    ``None`` for a missing number (a missing correlation: a report that does not read)."""
    return compare_report(env, dict(GOOD if models is None else models, **change))


def _without(result, model):
    return {**result, "models": {m: v for m, v in result["models"].items() if m != model}}


FULL_CONTRAST = {f"contrast_{env}": _compare(env) for env in ("point_mass", "reacher", "fetch")}
QUICK_CONTRAST = {
    "contrast_point_mass": _compare("point_mass"),
    "contrast_reacher": _compare("reacher", {"newtonian": GOOD["newtonian"]}),
}


def _but(base: dict, **steps) -> dict:
    """``base`` with these steps' results (or statuses) replaced; ``None`` drops a step (not run yet)."""
    return {k: v for k, v in {**base, **steps}.items() if v is not None}


def _sections(tmp_path, budget, results):
    """The sections of ``budget`` ("quick", "full", "two_envs": the point mass and the reacher with every
    model) where ``results`` maps a step to its result (status ok), or to a status ("failed",
    "skipped"); a step not named has not run yet."""
    out = tmp_path
    if budget == "two_envs":
        models = ("newtonian", "full-newtonian", "e2c", "vae")
        b = reproduce.Budget(
            "quick", [reproduce.steps._compare(env, out, 0, 1.0, models) for env in ("point_mass", "reacher")]
        )
    else:
        b = reproduce.budget(budget, out)
    records = {}
    for st in b.steps:
        r = results.get(st.name, "not run yet")
        records[st.name] = {"command": st.command(), "status": "ok" if isinstance(r, dict) else r, "seconds": 1.0}
        if isinstance(r, dict):
            (out / "results").mkdir(exist_ok=True)
            (out / "results" / f"{st.name}.json").write_text(json.dumps(r))
    return {s["title"].split(":")[0]: s for s in reproduce.build_sections(out, b, records)}


CONTRAST_CASES = {
    "reproduced in all three environments": ("full", FULL_CONTRAST, "reproduced"),
    "nothing run yet": ("full", {}, "not run"),
    "a failed environment": ("full", _but(FULL_CONTRAST, contrast_fetch="failed"), "incomplete"),
    "an environment not run yet": ("full", _but(FULL_CONTRAST, contrast_reacher=None), "incomplete"),
    "a skipped environment": ("full", _but(FULL_CONTRAST, contrast_reacher="skipped"), "incomplete"),
    "a baseline's row missing": (
        "full",
        _but(FULL_CONTRAST, contrast_fetch=_without(_compare("fetch"), "e2c")),
        "incomplete",
    ),
    "the NewtonianVAE's numbers missing": (
        "full",
        _but(FULL_CONTRAST, contrast_reacher=_compare("reacher", newtonian=(None, None))),
        "incomplete",
    ),
    "the quick budget's reacher failed": ("quick", _but(QUICK_CONTRAST, contrast_reacher="failed"), "incomplete"),
    "the quick budget: no baseline on the reacher": ("quick", QUICK_CONTRAST, "partly"),
    "every environment run passes, fetch not in the budget": (
        "two_envs",
        _but(FULL_CONTRAST, contrast_fetch=None),
        "partly",
    ),
}
FIG2_CASES = {
    **CONTRAST_CASES,
    "best, below the 0.95 bar": (
        "full",
        _but(FULL_CONTRAST, contrast_point_mass=_compare("point_mass", newtonian=(0.90, 1.0))),
        "partly",
    ),
    "a baseline as good everywhere": (
        "full",
        {k: _compare(v["env"], e2c=(0.99, 0.5)) for k, v in FULL_CONTRAST.items()},
        "not",
    ),
}
FIG4_CASES = {
    **CONTRAST_CASES,
    "best, below the 90% bar": (
        "full",
        _but(FULL_CONTRAST, contrast_fetch=_compare("fetch", newtonian=(0.99, 0.85))),
        "partly",
    ),
    "no PID cell for the NewtonianVAE": (
        "full",
        _but(FULL_CONTRAST, contrast_fetch=_compare("fetch", newtonian=(0.99, None))),
        "incomplete",
    ),
    "a baseline as good everywhere": (
        "full",
        {k: _compare(v["env"], vae=(0.7, 1.0)) for k, v in FULL_CONTRAST.items()},
        "not",
    ),
}


@pytest.mark.parametrize("budget, results, verdict", FIG2_CASES.values(), ids=FIG2_CASES.keys())
def test_fig2_rule(tmp_path, budget, results, verdict):
    assert _sections(tmp_path, budget, results)["Fig. 2"]["verdict"] == verdict


@pytest.mark.parametrize("budget, results, verdict", FIG4_CASES.values(), ids=FIG4_CASES.keys())
def test_fig4_rule(tmp_path, budget, results, verdict):
    assert _sections(tmp_path, budget, results)["Fig. 4"]["verdict"] == verdict


def _imitate(clean=3.0, noisy=2.2, lstm=0.8, gail=0.6, goals=((0, 0.004), (1, 0.004), (2, 0.01))):
    """An ``nvae imitate`` report: rows from one demonstration (``None``: the row is missing), GAIL's
    from 100, and the goals (ball, final finger error in m) read from one demonstration."""
    cells = [
        (1, "switching-p", 0.0, clean),
        (1, "switching-p", 0.3, noisy),
        (1, "lstm", 0.0, lstm),
        (100, "gail", 0.0, gail),
    ]
    config = {"demos": [1, 10, 100], "methods": ["switching-p", "lstm", "gail"], "rollouts": 2}
    rows = [cell for cell in cells if cell[-1] is not None]
    return imitation_report(rows, [(1, ball, e) for ball, e in goals], config)


def _t1(result) -> dict:
    """Steps for Table 1 and Fig. 5: the reacher's contrast and demonstrations finished, and ``result``."""
    return {"contrast_reacher": _compare("reacher"), "reacher_demos": {}, "table1": result}


TABLE1_CASES = {
    "reproduced, GAIL run": ("full", _t1(_imitate()), "reproduced"),
    "no GAIL at this budget": ("quick", _t1(_imitate(gail=None)), "partly"),
    "GAIL asked for, no GAIL row": ("full", _t1(_imitate(gail=None)), "incomplete"),
    "no LSTM row (full)": ("full", _t1(_imitate(lstm=None)), "incomplete"),
    "no LSTM row (quick)": ("quick", _t1(_imitate(lstm=None, gail=None)), "incomplete"),
    "no noisy cell": ("full", _t1(_imitate(noisy=None)), "incomplete"),
    "no clean cell": ("full", _t1(_imitate(clean=None)), "incomplete"),
    "noisy below 2.0": ("full", _t1(_imitate(noisy=1.5)), "partly"),
    "the LSTM as good": ("full", _t1(_imitate(lstm=3.0)), "partly"),
    "GAIL as good": ("full", _t1(_imitate(gail=3.0)), "partly"),
    "below 2.0 clean": ("full", _t1(_imitate(clean=1.5)), "not"),
    "the step failed": ("full", _t1("failed"), "incomplete"),
    "a step it needs failed, its result reused": ("full", _but(_t1(_imitate()), reacher_demos="failed"), "incomplete"),
}
FIG5_CASES = {
    "three balls, each goal within 1.5 cm": ("full", _t1(_imitate()), "reproduced"),
    "three balls, one goal 2 cm off": ("full", _t1(_imitate(goals=((0, 0.004), (1, 0.004), (2, 0.02)))), "partly"),
    "two balls": ("full", _t1(_imitate(goals=((0, 0.004), (1, 0.004), (1, 0.01)))), "partly"),
    "one ball": ("full", _t1(_imitate(goals=((0, 0.004),))), "not"),
    "no goals read": ("full", _t1(_imitate(goals=())), "incomplete"),
    "the step failed": ("full", _t1("failed"), "incomplete"),
}


@pytest.mark.parametrize("budget, results, verdict", TABLE1_CASES.values(), ids=TABLE1_CASES.keys())
def test_table1_rule(tmp_path, budget, results, verdict):
    assert _sections(tmp_path, budget, results)["Table 1"]["verdict"] == verdict


def _noisy(std, mean):
    """A noise-curve step's report: switching-P from one demonstration and the demonstrator at ``std``."""
    rows = [(1, "switching-p", 0.0, 3.0), (1, "switching-p", std, mean), (0, "demonstrator", std, 3.0)]
    return imitation_report(rows, [], {"demos": [1], "methods": ["switching-p"], "rollouts": 2})


def test_the_noise_curve_adds_rows_beside_table1_and_never_changes_its_verdict(tmp_path):
    base = _t1(_imitate(gail=None))
    for name in "abc":
        (tmp_path / name).mkdir()
    curve = {**base, "table1_noise_0.5": _noisy(0.5, 2.04), "table1_noise_1": _noisy(1.0, 1.1)}
    t1 = _sections(tmp_path / "a", "quick", curve)["Table 1"]
    assert ["1", "switching-p, noise std 0.5", "", "2.04 ± 0.10", "", ""] in t1["rows"]
    assert ["ceiling", "scripted demonstrator, noise std 1", "", "3.00 ± 0.10", "", ""] in t1["rows"]
    assert sum("--noise-std" in c for c in t1["commands"]) == 2
    failed = _sections(tmp_path / "b", "quick", {**base, "table1_noise_0.5": "failed"})["Table 1"]
    plain = _sections(tmp_path / "c", "quick", base)["Table 1"]
    assert t1["verdict"] == failed["verdict"] == plain["verdict"] == "partly"
    assert any("noise curve not measured" in n and "table1_noise_0.5` failed" in n for n in failed["notes"])
    assert not any("noise std" in row[1] for row in failed["rows"] + plain["rows"])


@pytest.mark.parametrize("budget, results, verdict", FIG5_CASES.values(), ids=FIG5_CASES.keys())
def test_fig5_rule(tmp_path, budget, results, verdict):
    assert _sections(tmp_path, budget, results)["Fig. 5"]["verdict"] == verdict


def _standin(errors=(0.01,) * 6, accuracy=0.95):
    return standin_report(errors, accuracy)


FIG6_CASES = {
    "six goals, 95% segmented": (_standin(), "reproduced"),
    "six goals, 80% segmented": (_standin(accuracy=0.8), "partly"),
    "four goals, 50% segmented": (_standin(errors=(0.01,) * 4 + (0.05,) * 2, accuracy=0.5), "partly"),
    "three goals, 50% segmented": (_standin(errors=(0.01,) * 3 + (0.05,) * 3, accuracy=0.5), "not"),
    "five goal errors of six": (_standin(errors=(0.01,) * 5), "incomplete"),
    "no segmentation": (_standin(accuracy=None), "incomplete"),
    "the step failed": ("failed", "incomplete"),
}


@pytest.mark.parametrize("result, verdict", FIG6_CASES.values(), ids=FIG6_CASES.keys())
def test_fig6_rule(tmp_path, result, verdict):
    assert _sections(tmp_path, "full", {"standin": result})["Fig. 6"]["verdict"] == verdict


@pytest.mark.parametrize("unit, named", [("recorded", "largest recorded action"), ("bound", "action bound")])
def test_fig6_names_the_unit_of_the_mdns_gain_floor(tmp_path, unit, named):
    notes = _sections(tmp_path, "full", {"standin": {**_standin(), "min_gain_unit": unit}})["Fig. 6"]["notes"]
    assert sum(named in n for n in notes) == 1


@pytest.mark.parametrize(
    "own, paper, verdict", [((0.01, 0.95), (0.05, 0.4), "reproduced"), ((0.05, 0.4), (0.01, 0.95), "not")]
)
def test_fig6_shows_the_papers_fit_beside_its_verdict_and_never_judges_it(tmp_path, own, paper, verdict):
    fit = {"chart": "latent", "min_gain_unit": "bound", "restarts": 8}
    paper_fit = {"goal_errors_m": [paper[0]] * 6, "segment_accuracy": paper[1], "figure": "paper.png", **fit}
    result = {**_standin((own[0],) * 6, own[1]), "chart": "action", "restarts": 32, "paper_fit": paper_fit}
    fig6 = _sections(tmp_path, "full", {"standin": result})["Fig. 6"]
    assert fig6["verdict"] == verdict
    assert fig6["rows"][0] == ["0", f"{100 * own[0]:.1f}", f"{100 * paper[0]:.1f}"]
    assert fig6["rows"][-1][1:] == [f"{100 * own[1]:.0f}%", f"{100 * paper[1]:.0f}%"]
    assert sum("the paper's fit, beside the verdict" in n and "in the latent," in n for n in fig6["notes"]) == 1
    assert any("action-aligned chart" in n and "32 starts" in n for n in fig6["notes"])


def _dmp(env="fetch", demo="visual", rms=(0.01, 0.01)):
    return dmp_report(env, demo, list(zip((0.0, 0.05), rms, strict=True)))


FULL_DMP = {"contrast_fetch": _compare("fetch"), "dmp_visual": _dmp(), "dmp_latent": _dmp(demo="latent")}
QUICK_DMP = {"contrast_point_mass": _compare("point_mass"), "dmp_visual": _dmp("point_mass")}
FIG7_CASES = {
    "on Fetch, every start within 2 cm": ("full", FULL_DMP, "reproduced"),
    "on the point mass, within 2 cm": ("quick", QUICK_DMP, "partly"),
    "on Fetch, a start 3 cm off": ("full", _but(FULL_DMP, dmp_latent=_dmp(demo="latent", rms=(0.01, 0.03))), "not"),
    "an empty summary": ("full", _but(FULL_DMP, dmp_latent={**_dmp(), "summary": []}), "incomplete"),
    "an empty summary, the only DMP step": (
        "quick",
        _but(QUICK_DMP, dmp_visual={**_dmp("point_mass"), "summary": []}),
        "incomplete",
    ),
    "the latent demonstration failed": ("full", _but(FULL_DMP, dmp_latent="failed"), "incomplete"),
    "the latent demonstration not run yet": ("full", _but(FULL_DMP, dmp_latent=None), "incomplete"),
    "the moved start missing": (
        "full",
        _but(FULL_DMP, dmp_visual={**_dmp(), "summary": _dmp()["summary"][:1]}),
        "incomplete",
    ),
    "its contrast run failed": ("full", _but(FULL_DMP, contrast_fetch="failed"), "incomplete"),
    "nothing run yet": ("full", {}, "not run"),
}


@pytest.mark.parametrize("budget, results, verdict", FIG7_CASES.values(), ids=FIG7_CASES.keys())
def test_fig7_rule(tmp_path, budget, results, verdict):
    assert _sections(tmp_path, budget, results)["Fig. 7"]["verdict"] == verdict


@pytest.mark.parametrize("paper", [_dmp(demo="latent", rms=(0.06, 0.05)), "failed", None])
def test_the_papers_dmp_variant_adds_rows_beside_fig7s_verdict_and_never_changes_it(tmp_path, paper):
    """The raw acceleration as the action (the paper's Fig. 7) misses the path on Fetch; its rows are
    shown, named, and the verdict stays the default's; a run that did not finish is named."""
    fig7 = _sections(tmp_path, "full", _but(FULL_DMP, dmp_latent_raw=paper))["Fig. 7"]
    assert fig7["verdict"] == "reproduced"
    rows = [r for r in fig7["rows"] if "the paper" in r[0]]
    if isinstance(paper, dict):
        assert [r[3] for r in rows] == ["6.00", "5.00"] and not fig7["notes"][:-1]
    else:
        assert not rows
        assert any("paper's variant not measured" in n for n in fig7["notes"]) == (paper == "failed")


def test_the_rules_are_pure_functions_of_parsed_results():
    """No files, no records: the same inputs give the same verdict and notes, and missing inputs say what
    is missing."""
    models = {"point_mass": tuple(GOOD), "reacher": ("newtonian",)}
    verdict, notes = reproduce.contrast_verdict(
        {"point_mass": CompareReport.model_validate(_compare("point_mass")), "reacher": None},
        models,
        reproduce.verdicts.min_corr,
        "min |correlation|",
        0.95,
        0.03,
    )
    assert verdict == "incomplete" and notes == ["reacher: no result"]
    table1 = ImitationReport.model_validate
    assert reproduce.table1_verdict(table1(_imitate(lstm=None)), ("switching-p", "lstm"))[0] == "incomplete"
    assert reproduce.table1_verdict(table1(_imitate()), ("switching-p", "lstm", "gail")) == ("reproduced", [])
    assert reproduce.goals_verdict(None) == ("incomplete", ["no result"])
    assert reproduce.standin_verdict(StandinReport.model_validate(_standin())) == ("reproduced", [])
    assert reproduce.dmp_verdict({}, {}) == ("incomplete", ["no DMP step"])
    empty = DmpReport.model_validate({**_dmp(), "summary": []})
    verdict, notes = reproduce.dmp_verdict({"dmp_visual": empty}, {"dmp_visual": (0.0, 0.05)})
    assert verdict == "incomplete" and "`dmp_visual`: empty summary" in notes


def test_a_result_that_does_not_read_is_incomplete_and_the_note_names_its_field(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    fig6 = _sections(tmp_path / "a", "full", {"standin": _standin(accuracy=None)})["Fig. 6"]
    assert fig6["verdict"] == "incomplete"
    assert any("`standin`'s result does not read" in n and "segment_accuracy" in n for n in fig6["notes"])
    broken = _but(FULL_CONTRAST, contrast_reacher=_compare("reacher", newtonian=(None, 1.0)))
    fig2 = _sections(tmp_path / "b", "full", broken)["Fig. 2"]
    assert fig2["verdict"] == "incomplete"
    assert any("min_abs_correlation" in n for n in fig2["notes"])
