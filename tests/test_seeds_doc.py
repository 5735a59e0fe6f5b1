"""docs/seeds.md against the docs: no seed that chose or rejected a setting is called "test".

docs/seeds.md holds one table, ``| env | kind | seed | role | used for | where |``, one row per
(env, kind, seed), role one of screening / validation / test. The scan reads every ``*.md`` under
docs/ (and README.md) and recognises these ways of calling seeds test (case-insensitive):

1. ``test`` + a noun + the seeds right after it: ``test seed(s) N``, ``test data N``, ``test goals N``,
   ``test run(s) N``, ``test demonstrations N``, ``test starts N`` (also ``test-data``), with an
   optional ``(``, ``:``, ``of`` / ``on``, ``data`` / ``goal`` / ``training`` and ``seed(s)`` between
   (``test goals (seed 2718``, ``test demonstrations of seed 2026``), then continued by ``, seeds N``,
   ``(seeds N``, ``/ seed N``, ``(goals N`` (``test data 31, seeds 31-33``: data 31, training 31-33).
2. A table cell or line that starts with seeds and then ``(test``: ``| 9090 / 200-204 (test) |``,
   ``| **7 (test, revision 3)** |``.
3. A sentence that says ``no setting was chosen``, ``no setting had been chosen``, ``nothing was
   chosen on``, ``used for no setting``, ``nobody chose a setting`` or ``no setting was ever chosen``:
   every ``seed(s) N``, ``data N``, ``goals N`` in it (not a ``--flag N``, not ``chosen on N``, not
   followed by ``(validation``) is called test.

Seeds are ``N``, ranges ``N-M`` (expanded), and lists joined by ``/``, ``,``, ``and``, ``or``. A noun
names the seed's kind (data, goals, demos, rollouts, training or run; ``seed(s)`` any kind), so a
seed that is test in one kind and validation in another is judged by the kind the phrase names.
Environments are not read from the text: a seed passes where some row of the named kind calls it
test. Result files' own names (``row_test_data5151_...``) are not phrases: the patterns need a space.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SEEDS_MD = DOCS / "seeds.md"
ROLES = {"screening", "validation", "test"}
KINDS = {"data", "training", "goals", "demos", "rollouts", "eval", "run"}

NUM = r"\d+"
_NOT_A_SEED = r"(?![\d.]|\s*(?:epochs?|cm|mm|steps?|episodes|min|degrees)\b|\s*%)"
NUMS = rf"{NUM}{_NOT_A_SEED}(?:\s*(?:-|–|/|,|\band\b|\bor\b)\s*{NUM}{_NOT_A_SEED})*"
NOUNS = {
    "seed": None,
    "seeds": None,
    "data": {"data"},
    "goals": {"goals"},
    "run": {"training", "run"},
    "runs": {"training", "run"},
    "demonstration": {"demos"},
    "demonstrations": {"demos"},
    "demos": {"demos"},
    "starts": {"rollouts"},
    "rollouts": {"rollouts"},
}
_FILLER = r"[\s(:]*(?:(?:of|on)\s+)?(?:(?:data|goal|training|demonstration)\s+)?(?:seeds?\s+)?"
_NOUN = "|".join(sorted(NOUNS, key=len, reverse=True))
TEST_NOUN = re.compile(rf"\btest[- ](?P<noun>{_NOUN})\b{_FILLER}(?P<nums>{NUMS})", re.I)
CONTINUED = re.compile(
    rf"\s*(?:,|\(|/)?\s*(?:and\s+)?(?:(?P<adj>training|goal|control|data)\s+)?"
    rf"(?P<noun>seeds?|goals|data)\s+(?P<nums>{NUMS})",
    re.I,
)
CELL_TEST = re.compile(rf"(?:^|\|)\s*\**\s*(?P<nums>{NUMS}(?:\s*/\s*{NUMS})*)\s*\**\s*\(test\b", re.I | re.M)
CLAIMS = re.compile(
    r"no setting (?:was|had been|was ever) chosen|nothing was chosen on|used for no\s+setting|nobody chose a setting",
    re.I,
)
IN_CLAIM = re.compile(rf"(?<![-\w])(?P<noun>seeds?|data|goals)\s+(?P<nums>{NUMS})(?!\s*\(validation)", re.I)
CHOSEN_ON = re.compile(rf"chosen on\s+(?:seeds?\s+)?{NUMS}", re.I)


def seeds(text: str) -> list[int]:
    """``31-33 / 40, 41 and 42`` -> [31, 32, 33, 40, 41, 42]."""
    out: list[int] = []
    for part in re.split(r"\s*(?:/|,|\band\b|\bor\b)\s*", text.strip()):
        lo, _, hi = part.replace("–", "-").partition("-")
        if lo.strip().isdigit() and (not hi or hi.strip().isdigit()):
            a, b = int(lo), int(hi or lo)
            out += list(range(a, b + 1)) if 0 <= b - a <= 50 else [a, b]
    return out


def read_table(path: Path = SEEDS_MD) -> dict[tuple[str, str, int], str]:
    """{(env, kind, seed): role} from the table of docs/seeds.md; a malformed row fails the test."""
    table: dict[tuple[str, str, int], str] = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not line.startswith("|") or len(cells) != 6 or not cells[2].isdigit():
            continue
        env, kind, seed, role = cells[0], cells[1], int(cells[2]), cells[3]
        assert kind in KINDS and role in ROLES, f"docs/seeds.md: bad row {line!r}"
        assert (env, kind, seed) not in table, f"docs/seeds.md: {env} {kind} {seed} listed twice"
        table[(env, kind, seed)] = role
    return table


def _sentences(text: str):
    """Paragraphs joined across line breaks, split at sentence ends; table rows and list items alone."""
    for block in re.split(r"\n\s*\n", text):
        lines, para = [], []
        for line in block.splitlines():
            if line.lstrip().startswith(("|", "- ", "#")):
                lines.append(line)
            else:
                para.append(line)
        yield from lines
        yield from re.split(r"(?<=[.!?])\s+(?=[A-Z*(`])", " ".join(para))


def _kind(noun: str, adj: str = "") -> set[str] | None:
    if noun == "goals" or adj in ("goal", "control"):
        return {"goals"}
    return {"data"} if "data" in (noun, adj) else None


def called_test(text: str) -> list[tuple[set[str] | None, int, str]]:
    """Every (kinds or None for any kind, seed, phrase) the text calls test, by the module's patterns."""
    hits = []
    for m in TEST_NOUN.finditer(text):
        kinds = NOUNS[m["noun"].lower()]
        hits += [(kinds, s, m[0]) for s in seeds(m["nums"])]
        end = m.end()
        while c := CONTINUED.match(text, end):
            noun, adj = c["noun"].lower(), (c["adj"] or "").lower()
            kind = _kind(noun, adj)
            if kinds == {"data"} and kind is None:
                kind = {"training"}
            hits += [(kind, s, m[0] + c[0]) for s in seeds(c["nums"])]
            end = c.end()
    for m in CELL_TEST.finditer(text):
        hits += [(None, s, m[0].strip()) for s in seeds(m["nums"])]
    for sentence in _sentences(text):
        if not CLAIMS.search(sentence):
            continue
        masked = CHOSEN_ON.sub("", sentence)
        for m in IN_CLAIM.finditer(masked):
            kind = _kind(m["noun"].lower())
            hits += [(kind, s, sentence.strip()[:160]) for s in seeds(m["nums"])]
    return hits


def problems(text: str, table: dict[tuple[str, str, int], str]) -> list[str]:
    """One line per seed the text calls test that docs/seeds.md does not list as test in that kind."""
    out = []
    for kinds, seed, phrase in called_test(text):
        rows = {k: r for (_, k, s), r in table.items() if s == seed and (kinds is None or k in kinds)}
        if not rows:
            out.append(f"seed {seed} is called test but docs/seeds.md does not list it: {phrase!r}")
        elif "test" not in rows.values():
            roles = "/".join(sorted(set(rows.values())))
            out.append(f"seed {seed} is {roles} in docs/seeds.md, called test: {phrase!r}")
    return out


def _doc_problems(paths) -> list[str]:
    table = read_table()
    return [f"{p.relative_to(ROOT)}: {line}" for p in paths for line in problems(p.read_text(), table)]


def test_the_patterns_on_known_phrases():
    table = {
        ("reacher", "data", 31): "validation",
        ("reacher", "training", 31): "validation",
        ("reacher", "goals", 2718): "validation",
        ("reacher", "data", 5151): "test",
        ("reacher", "training", 53): "test",
        ("standin", "run", 7): "test",
        ("reacher", "rollouts", 7): "validation",
    }
    assert len(problems("on test data 31, seeds 31-33", table)) == 4  # data 31; training 31 (listed), 32, 33 (not)
    assert problems("test data 5151 (seeds 53)", table) == []
    assert len(problems("Scored on test goals (seed 2718: no setting was chosen on them).", table)) == 2
    assert problems("| **7 (test, revision 3)** |", table) == []
    assert len(problems("the same 100 test starts of seed 7", table)) == 1  # rollouts 7 is validation
    assert len(problems("data seed 31, training seeds 31-33 and goal seed 2718 were used for no setting", table)) == 5
    assert problems("`row_test_data5151_seed53.json`; validation data 31; settings were chosen on 2718", table) == []
    assert problems("`--seeds 3` on data no setting was chosen on", table) == []


def test_seeds_md_lists_each_seed_once_with_a_role():
    table = read_table()
    assert len(table) > 50
    assert table[("reacher", "data", 31)] in ("screening", "validation")
    assert table[("point_mass", "data", 31)] in ("screening", "validation")
    assert {table[("standin", "run", s)] for s in (3, 4, 5)} == {"validation"}


def test_docs_call_no_validation_seed_test():
    """Every docs/**/*.md: no screening or validation seed called test, no test seed missing from seeds.md."""
    paths = sorted(p for p in DOCS.rglob("*.md") if p != SEEDS_MD)
    assert not (found := _doc_problems(paths)), "\n".join(found)


def test_readme_calls_no_validation_seed_test():
    assert not (found := _doc_problems([ROOT / "README.md"])), "\n".join(found)


def _recorded_seeds():
    """(file, env, kind, seed) for every seed the result files under docs/ record in a known field."""
    envs = {"fetch_rev3": "fetch", "fetch_torso": "fetch", "fetch_warmup": "fetch", "reacher_warmup": "reacher"}
    for path in sorted(DOCS.rglob("*.json")):
        d = json.loads(path.read_text())
        name = str(path.relative_to(DOCS))
        if "control_seed" in d and "env" in d:  # compare and sweep reports
            yield name, d["env"], "goals", d["control_seed"]
            yield name, d["env"], "data", d.get("seed", d.get("data_seed"))
            train = d["seeds"] if isinstance(d.get("seeds"), list) else [r["seed"] for r in d.get("runs", [])]
            yield from ((name, d["env"], "training", s) for s in train)
        elif "key" in d and "result" in d:  # a sweep row: the data seed is in its name
            env = envs[path.parent.name]
            yield name, env, "goals", d["key"]["control_seed"]
            yield name, env, "eval", d["key"]["eval_seed"]
            yield name, env, "training", d["result"]["seed"]
            if m := re.search(r"data(\d+)", path.name):
                yield name, env, "data", int(m[1])
        elif "controllers" in d and "env" in d:  # an nvae control report
            yield from ((name, d["env"], "goals", c["seed"]) for c in d["controllers"].values())
        elif "rollout_seed" in d:  # benchmarks/single_demo_spread.py
            yield name, "reacher", "rollouts", d["rollout_seed"]
            yield from ((name, "reacher", "demos", r["demo_seed"]) for r in d["per_seed"])
        elif path.parent.name == "recorded" or path.name == "standin.json":
            yield name, "standin", "run", d["seed"]
        elif "fits" in d and "config" in d:  # nvae imitate
            yield name, "reacher", "rollouts", d["config"]["seed"]
        elif "settings" in d and "env" in d:  # nvae dmp
            yield name, d["env"], "rollouts", d["settings"]["seed"]


def test_seeds_md_lists_every_seed_the_result_files_record():
    table = read_table()
    recorded = _recorded_seeds()
    missing = sorted({f"{e} {k} {s} ({name})" for name, e, k, s in recorded if (e, k, s) not in table})
    assert not missing, "docs/seeds.md lacks: " + "; ".join(missing)


def test_reports_label_goals_by_the_role_given_and_never_test_unasked():
    from newtonian_vae.protocol import goals_label, goals_role_error

    assert goals_label(6161, "reacher", "test").startswith("test goals (seed 6161: no setting was chosen")
    assert goals_label(6161, "reacher", "validation").startswith("validation goals (seed 6161")
    assert goals_label(6161, "reacher") == "goals of seed 6161 (their role not stated: --goals-role validation or test)"
    for env in ("point_mass", "reacher"):  # the contrasts' goals: validation on record
        assert goals_label(2718, env).startswith("validation goals (seed 2718")
        assert "validation" in goals_role_error(2718, env, "test")
    assert goals_label(777, "fetch").startswith("validation goals")
    assert goals_role_error(2718, "fetch", "test") is None


@pytest.mark.parametrize("command", ["compare", "sweep"])
def test_calling_recorded_validation_goals_test_is_a_one_line_error(command, tmp_path, capsys):
    from newtonian_vae.cli import main

    out = tmp_path / "out"
    argv = [command, "reacher", "--preset", "tiny", "--control-seed", "2718", "--goals-role", "test", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--goals-role test" in err and "2718" in err
    assert not out.exists()  # refused before any data was collected
