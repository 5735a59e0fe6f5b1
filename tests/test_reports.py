"""``reports``: the compare report's schema reads every committed report, writes it back unchanged,
and refuses a malformed one in one line naming the file and the field."""

import json
from pathlib import Path

import pytest

from newtonian_vae import compare
from newtonian_vae.errors import UserError
from newtonian_vae.reports import CompareReport, ModelResult, Stat, load

DOCS = Path(__file__).resolve().parents[1] / "docs"
COMMITTED = sorted(p.parent.name for p in DOCS.glob("compare_*/report.json"))


def test_there_are_committed_reports_to_read():
    assert {"compare_point_mass", "compare_reacher_warmup"} <= set(COMMITTED)


@pytest.mark.parametrize("name", COMMITTED)
def test_a_committed_report_reads_and_writes_back_what_it_held(name, tmp_path):
    path = DOCS / name / "report.json"
    report = load(path, CompareReport)
    stored = json.loads(path.read_text())
    for m, result in report.models.items():
        # The aggregate is what the per-seed rows give, to the last digit.
        assert ModelResult.of(result.per_seed).aggregate == result.aggregate, m
        stored["models"][m] = {k: stored["models"][m][k] for k in ("per_seed", "aggregate")}
    report.write(tmp_path / "again.json")
    again = json.loads((tmp_path / "again.json").read_text())
    assert again == {"code_version": None, **stored}
    # The markdown rendered from the typed report is the committed one.
    assert compare.markdown(report) == (DOCS / name / "report.md").read_text()


def _broken(tmp_path, edit) -> Path:
    data = json.loads((DOCS / "compare_reacher_warmup" / "report.json").read_text())
    edit(data)
    path = tmp_path / "report.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.pop("threshold"), "field threshold: Field required"),
        (lambda d: d["models"]["newtonian"]["per_seed"][0].pop("success"), "models.newtonian.per_seed.0.success"),
        (lambda d: d["models"]["newtonian"]["per_seed"][0].update(epochs="sixty"), "per_seed.0.epochs"),
        (lambda d: d["models"]["newtonian"]["aggregate"].update(extra=1), "aggregate.extra"),
    ],
)
def test_a_malformed_report_is_refused_naming_the_file_and_the_field(tmp_path, edit, field):
    path = _broken(tmp_path, edit)
    with pytest.raises(UserError) as e:
        load(path, CompareReport)
    assert str(path) in str(e.value) and field in str(e.value) and "\n" not in str(e.value)


def test_an_unreadable_file_is_refused_in_one_line(tmp_path):
    (tmp_path / "report.json").write_text("{not json")
    with pytest.raises(UserError, match="not a readable report"):
        load(tmp_path / "report.json", CompareReport)
    with pytest.raises(UserError, match="missing.json"):
        load(tmp_path / "missing.json", CompareReport)


def test_stat_is_the_sample_spread_of_the_numbers_there():
    s = Stat.of([1.0, None, 3.0])
    assert (s.mean, s.sd, s.min, s.max) == (2.0, pytest.approx(2**0.5), 1.0, 3.0)
    assert Stat.of([0.5]).sd == 0.0
    assert Stat.of([None, None]) is None
