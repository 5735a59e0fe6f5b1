"""The report as Markdown and as a self-contained HTML page."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from .steps import PAPER, made_by


def _rel(path: str, out: Path) -> str:
    p = Path(path)
    try:
        return str(p.resolve().relative_to(out.resolve()))
    except ValueError:
        return str(p)


def markdown(report: dict, out: Path) -> str:
    budget_name = report["budget"]
    lines = [
        f"# NewtonianVAE: the paper's evidence ({PAPER}), `{budget_name}` budget",
        "",
        f"Regenerate: `{report['command']}` (a second call by the same code reuses every finished step). Steps took "
        f"{report['step_seconds'] / 60:.1f} min in all (a step two items share counts in both rows). Each section's "
        "notes say which of its seeds are validation seeds (settings were chosen on them).",
        "",
        f"Code: `{report['code']['version']}`"
        + (" (uncommitted changes to tracked files)" if report["code"].get("dirty") else "")
        + "; the steps table at the end says the code that made each step.",
        "",
        "| item | verdict | wall time of its steps |",
        "|---|---|---|",
    ]
    for s in report["sections"]:
        lines.append(f"| {s['title']} | {s['verdict']} | {s['seconds'] / 60:.1f} min |")
    for s in report["sections"]:
        lines += ["", f"## {s['title']}", "", f"**Paper:** {s['claim']}", "", f"**Verdict:** {s['verdict']}", ""]
        if s["rows"]:
            lines += ["| " + " | ".join(s["columns"]) + " |", "|" + "---|" * len(s["columns"])]
            lines += ["| " + " | ".join(r) + " |" for r in s["rows"]]
            lines.append("")
        lines += [f"- {n}" for n in s["notes"]]
        lines += [f"- wall time {s['seconds'] / 60:.1f} min"]
        lines += [f"- `{c}`" for c in s["commands"]]
        for f in s["figures"]:
            if Path(f).exists():
                lines += ["", f"![{Path(f).stem}]({_rel(f, out)})"]
    lines += ["", "## Steps", "", "| step | status | made by code | key | minutes |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in step_rows(report)]
    return "\n".join(lines) + "\n"


def step_rows(report: dict) -> list[list[str]]:
    """One row per step: name, status (reused or stale marked), the code that made it, key, minutes."""
    rows = []
    for name, r in report["steps"].items():
        status = r["status"] + (
            " (reused, stale: other code, --reuse-stale)" if r.get("stale") else " (reused)" if r.get("reused") else ""
        )
        code = r.get("made_by") if r["status"] == "stale" else r.get("code")
        rows.append(
            [f"`{name}`", status, f"`{made_by({'code': code})}`", f"`{r.get('key', '')}`", f"{r['seconds'] / 60:.1f}"]
        )
    return rows


def _img(path: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img alt="{html.escape(Path(path).stem)}" src="data:image/png;base64,{data}" style="max-width:100%">'


def to_html(report: dict, out: Path) -> str:
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>NewtonianVAE reproduction</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:3px 8px}code{background:#f3f3f3}</style></head><body>",
        f"<h1>NewtonianVAE: the paper's evidence ({e(PAPER)}), {e(report['budget'])} budget</h1>",
        f"<p>Regenerate: <code>{e(report['command'])}</code>. Steps took {report['step_seconds'] / 60:.1f} min. "
        f"Code: <code>{e(report['code']['version'])}</code>.</p>",
        "<table><tr><th>item</th><th>verdict</th><th>wall time</th></tr>",
    ]
    for s in report["sections"]:
        parts.append(f"<tr><td>{e(s['title'])}</td><td>{e(s['verdict'])}</td><td>{s['seconds'] / 60:.1f} min</td></tr>")
    parts.append("</table>")
    for s in report["sections"]:
        parts += [
            f"<h2>{e(s['title'])}</h2>",
            f"<p><b>Paper:</b> {e(s['claim'])}</p>",
            f"<p><b>Verdict:</b> {e(s['verdict'])}</p>",
        ]
        if s["rows"]:
            parts.append("<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in s["columns"]) + "</tr>")
            parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in s["rows"]]
            parts.append("</table>")
        items = s["notes"] + [f"wall time {s['seconds'] / 60:.1f} min"]
        parts.append(
            "<ul>"
            + "".join(f"<li>{e(n)}</li>" for n in items)
            + "".join(f"<li><code>{e(c)}</code></li>" for c in s["commands"])
            + "</ul>"
        )
        parts += [_img(f) for f in s["figures"] if Path(f).exists()]
    parts += [
        "<h2>Steps</h2>",
        "<table><tr><th>step</th><th>status</th><th>made by code</th><th>key</th><th>minutes</th></tr>",
    ]
    parts += ["<tr>" + "".join(f"<td>{e(c.strip('`'))}</td>" for c in row) + "</tr>" for row in step_rows(report)]
    parts.append("</table>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
