"""What every section of the report is built from: a step's result read through its schema, the
section's skeleton (claim, commands, time), its verdict from the rule and the steps' statuses, and
the cells' number formats."""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from ..reports import Report, load
from .steps import made_by
from .verdicts import INCOMPLETE, NOT_RUN


def read_result(out: Path, name: str, records: dict, schema: type[Report], unreadable: list[str]) -> Report | None:
    """The result of step ``name`` read through ``schema``; ``None`` where the step did not finish, its
    result is not there or does not read (the reason appended to ``unreadable``)."""
    path = out / "results" / f"{name}.json"
    if records.get(name, {}).get("status") != "ok" or not path.exists():
        return None
    try:
        return load(path, schema)
    except UserError as e:
        unreadable.append(f"`{name}`'s result does not read: {e}")
        return None


def missing_steps(records: dict, names) -> str:
    why = []
    for n in names:
        r = records.get(n)
        if r is None:
            why.append(f"`{n}` is not part of this budget")
        elif r["status"] == "stale":
            why.append(f"`{n}` was made by {made_by({'code': r.get('made_by')})}: rerun it, or `--reuse-stale`")
        elif r["status"] != "ok":
            why.append(f"`{n}` {r['status']}" + (f" (log: {r['log']})" if r.get("log") else ""))
    return "; ".join(why)


def not_run(records: dict, names) -> bool:
    """Every one of ``names`` is outside the budget or has not run yet (none failed, was skipped or is stale)."""
    return all(records.get(n, {}).get("status", "not run yet") == "not run yet" for n in names)


def new_section(title, claim, records, names, **kw) -> dict:
    steps = [records[n] for n in names if n in records]
    notes = [
        f"`{n}` is stale: made by {made_by(records[n])}, reused with --reuse-stale"
        for n in names
        if records.get(n, {}).get("stale")
    ]
    return {
        "title": title,
        "claim": claim,
        "needs": list(names),
        "commands": [s["command"] for s in steps],
        "seconds": sum(s["seconds"] for s in steps),
        "rows": [],
        "figures": [],
        "notes": notes,
        **kw,
    }


def judge(s: dict, records: dict, verdict: tuple[str, list[str]]) -> dict:
    """Set the section's verdict: "not run" where none of its steps is in the budget or has run yet;
    "incomplete" where one of them did not finish (a result reused from before it included); else the
    rule's. The steps that did not finish are named."""
    if not_run(records, s["needs"]):
        s["verdict"] = NOT_RUN
    else:
        finished = all(records.get(n, {}).get("status") == "ok" for n in s["needs"])
        s["verdict"] = verdict[0] if finished else INCOMPLETE
        s["notes"] += verdict[1]
    if missing := missing_steps(records, s["needs"]):
        s["notes"].append("not measured: " + missing)
    return s


def cm(metres) -> str:
    return "n/a" if metres is None else f"{100 * metres:.2f}"


def stat(a, scale=1.0, fmt="{:.3f}") -> str:
    if not a:
        return "n/a"
    text = fmt.format(scale * a.mean)
    return text + (f" ± {fmt.format(scale * a.sd)}" if a.sd else "")


def cell(c) -> str:
    return f"{c.mean:.2f} ± {c.ci95:.2f}" if c else "n/a"
