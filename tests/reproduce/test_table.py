"""README's results table is the one :mod:`newtonian_vae.reproduce.table` writes from the result files."""

import json
import re
import shutil

from newtonian_vae.reproduce import table
from newtonian_vae.reproduce.table import BEGIN, END, ROOT, ROWS, combined, render, splice


def test_the_readme_table_is_the_one_the_result_files_give():
    readme = (ROOT / "README.md").read_text()
    assert splice(readme, render()) == readme, "run: python -m newtonian_vae.reproduce.table --write README.md"


def test_a_cell_edited_by_hand_fails_the_check(tmp_path):
    readme = (ROOT / "README.md").read_text()
    inside = readme.split(BEGIN)[1].split(END)[0]
    edited = readme.replace(inside, inside.replace("| partly |", "| reproduced |", 1))
    assert edited != readme
    path = tmp_path / "README.md"
    path.write_text(edited)
    assert table.main(["--check", str(path)]) == 1
    assert table.main(["--write", str(path)]) == 0 and path.read_text() == readme


def test_a_changed_number_in_a_result_file_changes_its_row(tmp_path):
    row = next(r for r in ROWS if r.files == ("docs/reacher_warmup/sweep_test_data5151.json",) and "4" in r.item)
    copy = tmp_path / row.files[0]
    copy.parent.mkdir(parents=True)
    shutil.copy(ROOT / row.files[0], copy)
    assert render(tmp_path, [row]) == render(ROOT, [row])
    data = json.loads(copy.read_text())
    data["runs"][1]["success"]["PID"] = 0.5
    copy.write_text(json.dumps(data))
    changed = render(tmp_path, [row])
    assert "PID 100 / 50 / 100%" in changed and "| not |" in changed  # the worst seed misses the bar: not
    data["runs"][1]["success"]["PID"] = 0.98
    copy.write_text(json.dumps(data))
    assert render(tmp_path, [row]) == render(ROOT, [row])


def test_every_row_names_its_quantity_and_its_seeds_role():
    text = render()
    for line in text.splitlines()[3:-1]:
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip("|"))]
        assert len(cells) == 8, line
        assert re.search(r"\b(test|validation)\b", cells[2]), cells[2]
        assert cells[5] in ("reproduced", "partly", "not", "incomplete"), cells[5]
        assert cells[6], f"no departures named: {line}"


def test_a_row_over_several_runs_gets_the_verdict_they_share():
    assert combined(["reproduced", "reproduced"]) == "reproduced"
    assert combined(["reproduced", "not"]) == "partly"
    assert combined(["reproduced", "incomplete"]) == "incomplete"


def test_every_departure_a_row_depends_on_is_a_row_of_the_departures_table():
    keys = set(re.findall(r"^\| `([a-z0-9-]+)` \|", (ROOT / "docs" / "model.md").read_text(), flags=re.M))
    named = {d for row in ROWS for d in row.depends_on}
    assert named <= keys, named - keys
