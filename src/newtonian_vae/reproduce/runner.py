"""Running the steps as child processes, reusing finished ones, and writing the report."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from ..io import claim_folder, recorded_in, write_json, write_text
from ..provenance import code_version
from .render import markdown, to_html
from .sections import build_sections
from .steps import Budget, Step, budget, made_by, same_results, step_key


def _finished(out: Path, step: Step, key: str) -> tuple[dict | None, bool]:
    """The record of ``step`` in ``OUT/steps`` and whether it is stale (the same command, other or
    unrecorded code); ``(None, False)`` where there is none or it ran other settings."""
    marker = out / "steps" / f"{step.name}.json"
    if not marker.exists():
        return None, False
    record = json.loads(marker.read_text())
    if record.get("key") == key:
        return record, False
    if same_results(record.get("command", "")) == same_results(step.command()):
        return record, True
    return None, False


def run_steps(
    out: Path, b: Budget, log=print, run: bool = True, reuse_stale: bool = False, version: dict | None = None
) -> dict[str, dict]:
    """Run (or reuse) every step of ``b``; returns ``{name: record}`` with ``status`` ok, failed,
    skipped (a step it needs did not finish) or, with ``run=False``, "not run yet" or "stale" (made by
    other code, not reused). Every record holds the step's ``key`` and the ``code`` that made it
    (``version``, default :func:`code_version`); a reused one has ``reused`` true and ``stale`` true
    where other code made it (only with ``reuse_stale``)."""
    version = version or code_version()
    records: dict[str, dict] = {}
    keys = {s.name: step_key(s, version) for s in b.steps}
    found = {s.name: _finished(out, s, keys[s.name]) for s in b.steps}
    usable = {n for n, (r, stale) in found.items() if r is not None and (reuse_stale or not stale)}
    fresh = {"reused": False, "stale": False}
    left = sum(s.minutes for s in b.steps if s.name not in usable)
    for k, step in enumerate(b.steps, 1):
        head = f"[{k}/{len(b.steps)}] {step.name}"
        base = {"command": step.command(), "key": keys[step.name], "code": version}
        record, stale = found[step.name]
        if step.name in usable:
            mark = f", stale: made by {made_by(record)}, this is {version['version']}" if stale else ""
            log(f"{head}: reusing ({record['seconds'] / 60:.1f} min when it ran{mark})")
            records[step.name] = {**record, "reused": True, "stale": stale}
            continue
        if record is not None:
            action = "running it again" if run else "not reused"
            log(f"{head}: made by {made_by(record)}, this is {version['version']}: {action} (--reuse-stale reuses it)")
        if not run:
            status = "stale" if record is not None else "not run yet"
            records[step.name] = {**base, "status": status, "seconds": 0.0, **fresh}
            if record is not None:
                records[step.name]["made_by"] = record.get("code")
            continue
        missing = [n for n in step.needs if records.get(n, {}).get("status") != "ok"]
        if missing:
            log(f"{head}: skipped, it needs {', '.join(missing)}")
            records[step.name] = {**base, "status": "skipped", "needs": missing, "seconds": 0.0, **fresh}
            left -= step.minutes
            continue
        # A stale record goes before its step reruns: the rerun rewrites what it made, failed or not.
        (out / "steps" / f"{step.name}.json").unlink(missing_ok=True)
        log_path = out / "logs" / f"{step.name}.log"
        log_path.parent.mkdir(parents=True, exist_ok=True)
        log(f"{head}: {step.command()}")
        log(f"    about {step.minutes:.0f} min for this step, {left:.0f} min left in all; output: {log_path}")
        t0 = time.time()
        with open(log_path, "w") as f:
            rc = _run_child(step, f, log_path, t0, log)
        seconds = time.time() - t0
        left -= step.minutes
        if rc == 0 and "--json" in step.argv and not Path(step.argv[step.argv.index("--json") + 1]).exists():
            rc = -1  # exited cleanly without its result
        record = {
            **base,
            "status": "ok" if rc == 0 else "failed",
            "seconds": seconds,
            "returncode": rc,
            "log": str(log_path),
        }
        if rc == 0:
            write_json(out / "steps" / f"{step.name}.json", record)
            log(f"    done in {seconds / 60:.1f} min")
        else:
            tail = log_path.read_text().strip().splitlines()[-1:] or [""]
            log(f"    failed (exit {rc}) after {seconds / 60:.1f} min: {tail[0][:200]}")
        records[step.name] = {**record, **fresh}
    return records


#: Seconds between the progress lines printed while a step runs.
HEARTBEAT_S = 120.0


def _last_line(path: Path) -> str:
    """The last line of a child's output, progress bars included (they end in carriage returns)."""
    with open(path, "rb") as f:
        f.seek(max(0, path.stat().st_size - 4096))
        tail = f.read().decode(errors="replace")
    lines = [line.strip() for line in tail.replace("\r", "\n").splitlines() if line.strip()]
    return lines[-1][:110] if lines else ""


def _run_child(step: Step, f, log_path: Path, t0: float, log) -> int:
    child = subprocess.Popen([sys.executable, "-m", step.module, *step.argv], stdout=f, stderr=subprocess.STDOUT)
    while True:
        try:
            return child.wait(timeout=HEARTBEAT_S)
        except subprocess.TimeoutExpired:
            minutes = (time.time() - t0) / 60
            log(
                f"    {minutes:.0f} min in (about {max(step.minutes - minutes, 0):.0f} min left in this step): "
                f"{_last_line(log_path)}"
            )
        except BaseException:
            child.terminate()  # an interrupt stops the step too; the next call resumes it
            child.wait()
            raise


def run_reproduce(
    out: Path,
    budget_name: str = "quick",
    seed: int = 0,
    log=print,
    steps: Budget | None = None,
    report_only: bool = False,
    jobs: int = 1,
    reuse_stale: bool = False,
    launcher: tuple[str, ...] = (),
) -> dict:
    """Run or reuse the steps of budget ``budget_name`` (or ``steps``) and write the report; with
    ``report_only``, write it from the steps finished so far and run none; with ``reuse_stale``, reuse a
    finished step made by other code (the report marks it) instead of running it again; ``launcher``: the
    ``--launcher`` flags of each ``nvae compare`` step."""
    out = Path(out)
    b = steps or budget(budget_name, out, seed, jobs=jobs, launcher=launcher)
    budget_name = b.name
    key = {"budget": budget_name, "seed": seed}
    claim_folder(out, "reproduce", key, legacy=recorded_in("report.json", *key))
    version = code_version()
    t0 = time.time()
    log(f"reproducing the paper's figures and tables ({budget_name} budget) in {out}, code {version['version']}")
    records = run_steps(out, b, log, run=not report_only, reuse_stale=reuse_stale, version=version)
    sections = build_sections(out, b, records)
    command = f"nvae reproduce --budget {budget_name} --seed {seed} --out {out}"
    command += f" --jobs {jobs}" if jobs > 1 else ""
    command += "".join(f" {w}" for w in launcher)
    command += " --reuse-stale" if reuse_stale else ""
    report = {
        "budget": budget_name,
        "seed": seed,
        "code": version,
        "reuse_stale": reuse_stale,
        "wall_seconds": time.time() - t0,
        "step_seconds": sum(r["seconds"] for r in records.values()),
        "steps": records,
        "sections": sections,
        "command": command,
    }
    write_json(out / "report.json", report)
    write_text(out / "report.md", markdown(report, out))
    write_text(out / "report.html", to_html(report, out))
    log(f"report: {out / 'report.md'} and {out / 'report.html'}")
    for s in sections:
        log(f"  {s['title']}: {s['verdict']}")
    return report
