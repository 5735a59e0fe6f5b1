"""``nvae reproduce``: every figure and table of the paper from one command, in one report.

Each step is one of the project's own commands (``nvae compare``, ``nvae collect``, ``nvae imitate``,
``nvae dmp``, the PR2 stand-in), run as a child process with ``--json``; a step that finished is
recorded in ``OUT/steps/NAME.json`` with a key (a hash of its command and the code version,
:func:`step_key`) and reused by the next call with the same key, and a step that stopped resumes
where its command resumes (training resumes from its checkpoint). A step made by other code is run
again, or with ``reuse_stale`` reused and marked stale. Then ``OUT/report.md`` and
``OUT/report.html`` (figures inline, viewable offline) hold one section per paper item: the paper's
claim, our figure beside it, the commands, the wall time and a verdict from the item's rule (the
pure functions :func:`contrast_verdict`, :func:`table1_verdict`, :func:`goals_verdict`,
:func:`standin_verdict`, :func:`dmp_verdict`), "incomplete" where anything the rule reads is missing::

    OUT/point_mass/ OUT/reacher/ OUT/fetch/   nvae compare reports (Figs. 2 and 4)
    OUT/reacher_demos/ OUT/table1/            demonstrations and nvae imitate (Table 1, Fig. 5)
    OUT/standin/                              the PR2 stand-in (Fig. 6)
    OUT/dmp_*/                                nvae dmp (Fig. 7)
    OUT/results/NAME.json  OUT/logs/NAME.log  each step's numbers and output
"""

from __future__ import annotations

import base64
import html
import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import UserError
from .io import write_json, write_text
from .protocol import (
    PATH_TOLERANCE_M,
    STANDIN_TEST_SEED,
    TEST_CONTROL_SEED,
    TEST_DEMO_SEED,
    TEST_ROLLOUT_SEED,
    run_dir,
)
from .provenance import code_version, settings_key

PAPER = "Jaques, Burke, Hospedales, CVPR 2021"


@dataclass(frozen=True)
class Step:
    """One command of the reproduction. ``minutes``: its expected wall time on a 2-core CPU."""

    name: str
    argv: tuple[str, ...]
    minutes: float
    module: str = "newtonian_vae.cli"
    needs: tuple[str, ...] = ()

    def command(self) -> str:
        prog = "nvae" if self.module == "newtonian_vae.cli" else f"python -m {self.module}"
        return " ".join([prog, *self.argv])

    def flag(self, name: str) -> list[str] | None:
        """The words after ``name`` in ``argv``, up to the next flag; ``None`` where it is not given."""
        if name not in self.argv:
            return None
        words = []
        for word in self.argv[self.argv.index(name) + 1 :]:
            if word.startswith("--"):
                break
            words.append(word)
        return words


def _same_results(command: str) -> str:
    """A step's command less ``--jobs N``, which changes its wall time and its runs' thread count,
    not its settings: a step finished with one number of jobs is reused with another."""
    words = command.split()
    for i in range(len(words) - 1, -1, -1):
        if words[i] == "--jobs":
            del words[i : i + 2]
    return " ".join(words)


@dataclass
class Budget:
    name: str
    steps: list[Step] = field(default_factory=list)
    #: The environment of the run the DMP uses (its ``contrast_ENV`` step's NewtonianVAE).
    dmp_env: str = "point_mass"

    @property
    def contrast(self) -> tuple[str, ...]:
        """Environments of the controllability contrast, each an ``nvae compare`` report in OUT/ENV."""
        return tuple(s.name.removeprefix("contrast_") for s in self.steps if s.name.startswith("contrast_"))


def _compare(
    env: str, out: Path, seed: int, minutes: float, models=(), epochs=None, seeds=1, episodes=None, jobs: int = 1
) -> Step:
    argv = ["compare", env, "--seed", str(seed), "--seeds", str(seeds), "--control-seed", str(TEST_CONTROL_SEED)]
    argv += ["--jobs", str(jobs)] if jobs > 1 else []
    argv += ["--epochs", str(epochs)] if epochs else []
    argv += ["--episodes", str(episodes)] if episodes else []
    argv += ["--models", *models] if models else []
    argv += ["--out", str(out / env), "--json", str(out / "results" / f"contrast_{env}.json")]
    return Step(f"contrast_{env}", tuple(argv), minutes)


def _first_run(out: Path, env: str, model: str, seed: int) -> Path:
    return run_dir(out / env, model, seed)


def budget(name: str, out: Path, seed: int = 0, preset: str = "default", jobs: int = 1) -> Budget:
    """The steps of budget ``quick`` (about 75 minutes on an idle 2-core CPU, from a fresh clone: 44.9
    measured before the point mass trained 3 starts per run), ``full``
    (the demo budgets on every environment and model, the paper's 1,000 sequences on the point mass
    and the reacher: many hours), or ``tiny`` (seconds, for tests). ``jobs``: runs at a time in each
    ``nvae compare`` step (``--jobs``)."""
    out = Path(out)
    if name not in ("quick", "full", "tiny"):
        raise UserError(f"--budget must be quick or full, got {name!r}")
    tiny = name == "tiny"
    b = Budget(name)
    all_models = ("newtonian", "full-newtonian", "e2c", "vae")
    if name == "full":
        contrast = [
            _compare("point_mass", out, seed, 600, all_models, seeds=3, episodes=1000, jobs=jobs),
            _compare("reacher", out, seed, 900, all_models, episodes=1000, jobs=jobs),
            _compare("fetch", out, seed, 360, all_models, jobs=jobs),
        ]
        demos, counts, methods, rollouts, standin_epochs = 100, "1,10,100", "switching-p,lstm,gail", 100, 300
        b.dmp_env = "fetch"
    else:
        epochs_pm, epochs_reacher = (1, 1) if tiny else (10, 20)
        contrast = [
            _compare("point_mass", out, seed, 57, all_models, epochs=epochs_pm, jobs=jobs),
            _compare("reacher", out, seed, 14, ("newtonian",), epochs=epochs_reacher, jobs=jobs),
        ]
        demos, counts, methods, rollouts, standin_epochs = 10, "1,10", "switching-p,lstm", 20, 100
        if tiny:
            demos, counts, rollouts, standin_epochs = 2, "1,2", 2, 1
    if tiny:
        contrast = [Step(s.name, (*s.argv, "--preset", "tiny"), 0.2) for s in contrast]
    b.steps += contrast
    reacher_run = _first_run(out, "reacher", "newtonian", seed)
    b.steps.append(
        Step(
            "reacher_demos",
            (
                "collect",
                "reacher",
                "--demos",
                str(demos),
                "--steps",
                "100",
                "--seed",
                str(TEST_DEMO_SEED + seed),
                "--out",
                str(out / "reacher_demos"),
            ),
            0.1 if tiny else demos * 0.02,
        )
    )
    imitate = [
        "imitate",
        str(reacher_run),
        str(out / "reacher_demos"),
        "--demos",
        counts,
        "--methods",
        methods,
        "--rollouts",
        str(rollouts),
        "--seed",
        str(TEST_ROLLOUT_SEED + seed),
        "--out",
        str(out / "table1"),
        "--json",
        str(out / "results" / "table1.json"),
        "--no-progress",
    ]
    imitate += ["--preset", "tiny"] if tiny else []
    b.steps.append(
        Step(
            "table1",
            tuple(imitate),
            0.3 if tiny else (15 if name == "full" else 2),
            needs=("contrast_reacher", "reacher_demos"),
        )
    )
    b.steps.append(
        Step(
            "standin",
            (
                "--seed",
                str(STANDIN_TEST_SEED + seed),
                "--epochs",
                str(standin_epochs),
                "--out",
                str(out / "standin"),
                "--json",
                str(out / "results" / "standin.json"),
            ),
            0.3 if tiny else standin_epochs * 0.035,
            module="newtonian_vae.standin",
        )
    )
    dmp_run = _first_run(out, b.dmp_env, "newtonian", seed)
    for demo in ("visual", "latent") if name == "full" else ("visual",):
        argv = [
            "dmp",
            str(dmp_run),
            "--demo",
            demo,
            "--path",
            "g",
            "--start-offsets",
            "0,0.05",
            "--rollouts",
            "2" if tiny else "10",
            "--seed",
            str(seed),
            "--out",
            str(out / f"dmp_{demo}"),
            "--json",
            str(out / "results" / f"dmp_{demo}.json"),
        ]
        argv += ["--preset", "tiny"] if tiny else []
        b.steps.append(Step(f"dmp_{demo}", tuple(argv), 0.2 if tiny else 1, needs=(f"contrast_{b.dmp_env}",)))
    return b


# ---------------------------------------------------------------- running


def step_key(step: Step, version: dict) -> str:
    """The key a finished step is reused on: its command less ``--jobs`` and the code version
    (:func:`provenance.code_version`)."""
    return settings_key({"command": _same_results(step.command())}, version)


def _finished(out: Path, step: Step, key: str) -> tuple[dict | None, bool]:
    """The record of ``step`` in ``OUT/steps`` and whether it is stale (the same command, other or
    unrecorded code); ``(None, False)`` where there is none or it ran other settings."""
    marker = out / "steps" / f"{step.name}.json"
    if not marker.exists():
        return None, False
    record = json.loads(marker.read_text())
    if record.get("key") == key:
        return record, False
    if _same_results(record.get("command", "")) == _same_results(step.command()):
        return record, True
    return None, False


def _made_by(record: dict) -> str:
    return (record.get("code") or {}).get("version") or "unrecorded code"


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
            mark = f", stale: made by {_made_by(record)}, this is {version['version']}" if stale else ""
            log(f"{head}: reusing ({record['seconds'] / 60:.1f} min when it ran{mark})")
            records[step.name] = {**record, "reused": True, "stale": stale}
            continue
        if record is not None:
            action = "running it again" if run else "not reused"
            log(f"{head}: made by {_made_by(record)}, this is {version['version']}: {action} (--reuse-stale reuses it)")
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
) -> dict:
    """Run or reuse the steps of budget ``budget_name`` (or ``steps``) and write the report; with
    ``report_only``, write it from the steps finished so far and run none; with ``reuse_stale``, reuse a
    finished step made by other code (the report marks it) instead of running it again."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    b = steps or budget(budget_name, out, seed, jobs=jobs)
    budget_name = b.name
    version = code_version()
    t0 = time.time()
    log(f"reproducing the paper's figures and tables ({budget_name} budget) in {out}, code {version['version']}")
    records = run_steps(out, b, log, run=not report_only, reuse_stale=reuse_stale, version=version)
    sections = build_sections(out, b, records)
    command = f"nvae reproduce --budget {budget_name} --seed {seed} --out {out}"
    command += f" --jobs {jobs}" if jobs > 1 else ""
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


# ---------------------------------------------------------------- verdict rules
#
# One pure function per paper item: the parsed results in, ``(verdict, notes)`` out. A rule first
# checks that everything it reads is there (the environments, models, methods and rows its budget
# asked for); anything missing, including a result of a step that failed, gives "incomplete", never
# a better verdict. docs/reproduce.md's verdict table states the same rules.

INCOMPLETE, NOT_RUN = "incomplete", "not run"
#: The environments of the paper's Figs. 2 and 4; a contrast on fewer is at best "partly".
PAPER_ENVS = ("point_mass", "reacher", "fetch")
#: Table 1's rule reads the rows of one demonstration (the paper's claim).
ONE_DEMO = 1
#: Fig. 5: a goal is at its ball when its P-law ends this close to it (the reward's radius).
GOAL_RADIUS_M = 0.015
#: Fig. 6: a goal is found when it lies this close to its target.
STANDIN_GOAL_M = 0.03


def contrast_verdict(
    results: dict[str, dict | None], models: dict[str, tuple[str, ...]], metric, what: str, bar: float, margin: float
) -> tuple[str, list[str]]:
    """Figs. 2 and 4. ``models``: the environments the budget runs, each with the models its step
    trains; ``results``: each one's ``nvae compare`` report, ``None`` where its step did not finish;
    ``metric(aggregate) -> number or None`` (``what`` names it in the notes).

    incomplete: an environment without a result, or a model (the NewtonianVAE always) or its number
    missing from it. Else, per environment: reproduced where the NewtonianVAE reaches ``bar`` and
    beats every baseline by ``margin``; partly where it is the best but misses the bar or the margin,
    or reaches the bar with no baseline run; not otherwise. Overall: reproduced where every
    environment is and they are all of the paper's; not where every environment is not; else partly."""
    missing, notes = [], []
    for env, wanted in models.items():
        r = results.get(env)
        if r is None:
            missing.append(f"{env}: no result")
            continue
        for m in dict.fromkeys(("newtonian", *wanted)):
            if m not in r["models"]:
                missing.append(f"{env}: no {m} row")
            elif metric(r["models"][m]["aggregate"]) is None:
                missing.append(f"{env}: no {what} for {m}")
    if not models:
        missing.append("no environment run")
    if missing:
        return INCOMPLETE, missing
    verdicts = []
    for env in models:
        r = results[env]["models"]
        own = metric(r["newtonian"]["aggregate"])
        best = max((metric(v["aggregate"]) for m, v in r.items() if m != "newtonian"), default=None)
        if best is None:
            notes.append(f"{env}: no baseline at this budget (`--budget full` runs them)")
            verdicts.append("partly" if own >= bar else "not")
        elif own >= bar and own - best >= margin:
            verdicts.append("reproduced")
        else:
            verdicts.append("partly" if own > best else "not")
    if all(v == "not" for v in verdicts):
        return "not", notes
    absent = [env for env in PAPER_ENVS if env not in models]
    if all(v == "reproduced" for v in verdicts):
        if not absent:
            return "reproduced", notes
        notes.append(f"reproduced where run; {', '.join(absent)} not run, so partly")
    return "partly", notes


def table1_verdict(result: dict | None, methods: tuple[str, ...]) -> tuple[str, list[str]]:
    """Table 1. ``result``: the ``nvae imitate`` report, ``None`` where its step did not finish;
    ``methods``: the methods the step was asked for.

    incomplete: no result, or a row missing: switching-P clean and noisy and the LSTM clean from one
    demonstration, and, where GAIL was asked for, a GAIL row. Else not: switching-P below 2.0 clean
    from one; reproduced: ≥ 2.9 clean and ≥ 2.0 noisy from one, above the LSTM's clean from one, and
    above every GAIL row; partly otherwise (GAIL not asked for included)."""
    if result is None:
        return INCOMPLETE, ["no result"]
    cells = {(row["demos"], row["method"], row["noise"] > 0): row for row in result["rows"]}
    gail = [row["mean"] for row in result["rows"] if row["method"] == "gail"]
    needed = {
        "switching-p clean": (ONE_DEMO, "switching-p", False),
        "switching-p noisy": (ONE_DEMO, "switching-p", True),
        "LSTM clean": (ONE_DEMO, "lstm", False),
    }
    missing = [f"no {name} row from {ONE_DEMO} demonstration" for name, key in needed.items() if key not in cells]
    if "lstm" not in methods:
        missing.append("no LSTM in this budget: nothing to be above")
    if "gail" in methods and not gail:
        missing.append("GAIL was asked for and has no row")
    if missing:
        return INCOMPLETE, missing
    clean, noisy, lstm = (cells[key]["mean"] for key in needed.values())
    notes = [] if "gail" in methods else ["GAIL and the 100-demonstration row are in `--budget full` only"]
    if clean < 2.0:
        return "not", notes
    short = [
        why
        for bad, why in [
            (clean < 2.9, f"clean {clean:.2f} < 2.9"),
            (noisy < 2.0, f"noisy {noisy:.2f} < 2.0"),
            (lstm >= clean, f"the LSTM's {lstm:.2f} is as good"),
            (bool(gail) and max(gail) >= clean, "GAIL is as good"),
            ("gail" not in methods, "no GAIL run"),
        ]
        if bad
    ]
    if short:
        return "partly", notes + ["partly: " + "; ".join(short)]
    return "reproduced", notes


def goals_verdict(result: dict | None) -> tuple[str, list[str]]:
    """Fig. 5. ``result``: the ``nvae imitate`` report, ``None`` where its step did not finish.

    incomplete: no result, or no goal read from one demonstration. Else reproduced: the goals find all
    three balls and every P-law ends within 0.015 of its ball; partly: two balls found; not: fewer."""
    if result is None:
        return INCOMPLETE, ["no result"]
    goals = [g for g in result["goals"] if g["demos"] == ONE_DEMO]
    if not goals:
        return INCOMPLETE, [f"no goals read from {ONE_DEMO} demonstration"]
    balls = {g["ball"] for g in goals}
    if len(balls) == 3 and all(g["end_effector_error"] < GOAL_RADIUS_M for g in goals):
        return "reproduced", []
    return ("partly" if len(balls) >= 2 else "not"), []


def standin_verdict(result: dict | None) -> tuple[str, list[str]]:
    """Fig. 6. ``result``: the stand-in's report, ``None`` where its step did not finish.

    incomplete: no result, or not six goal errors and a segmentation accuracy. Else reproduced: six
    goals within 3 cm and ≥ 90% of held-out frames segmented right; partly: ≥ 4 goals or ≥ 70%; not."""
    if result is None:
        return INCOMPLETE, ["no result"]
    errors, accuracy = result.get("goal_errors_m") or [], result.get("segment_accuracy")
    if len(errors) != 6 or accuracy is None or any(e is None for e in errors):
        return INCOMPLETE, [f"{len(errors)} goal errors of 6" + ("" if accuracy is not None else ", no segmentation")]
    within = sum(e < STANDIN_GOAL_M for e in errors)
    if within == 6 and accuracy >= 0.9:
        return "reproduced", []
    return ("partly" if within >= 4 or accuracy >= 0.7 else "not"), []


def dmp_verdict(results: dict[str, dict | None], offsets: dict[str, tuple[float, ...]]) -> tuple[str, list[str]]:
    """Fig. 7. ``offsets``: each ``nvae dmp`` step of the budget with the start offsets (m) it was
    asked for; ``results``: each one's report, ``None`` where it did not finish.

    incomplete: no step, a step without a result, or a summary without an RMS error for every start
    asked for (an empty summary included). Else reproduced: every RMS path error < 2 cm, on Fetch;
    partly: every one < 2 cm on another environment; not: one ≥ 2 cm."""
    missing = [] if offsets else ["no DMP step"]
    for name, wanted in offsets.items():
        r = results.get(name)
        if r is None:
            missing.append(f"`{name}`: no result")
            continue
        have = [row["start_offset"] for row in r["summary"] if row.get("rms_m_mean") is not None]
        missing += [
            f"`{name}`: no RMS error from a start moved {100 * o:g} cm"
            for o in wanted
            if not any(abs(h - o) < 1e-9 for h in have)
        ]
        if not r["summary"]:
            missing.append(f"`{name}`: empty summary")
    if missing:
        return INCOMPLETE, missing
    worst = max(row["rms_m_mean"] for name in offsets for row in results[name]["summary"])
    envs = {results[name]["env"] for name in offsets}
    if worst >= PATH_TOLERANCE_M:
        return "not", []
    if envs == {"fetch"}:
        return "reproduced", []
    return "partly", [f"on the {', '.join(sorted(envs))} at this budget (the paper's is fetch-3D: `--budget full`)"]


# ---------------------------------------------------------------- sections


def _result(out: Path, name: str, records: dict) -> dict | None:
    if records.get(name, {}).get("status") != "ok":
        return None
    path = out / "results" / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def _missing(records: dict, names) -> str:
    why = []
    for n in names:
        r = records.get(n)
        if r is None:
            why.append(f"`{n}` is not part of this budget")
        elif r["status"] == "stale":
            why.append(f"`{n}` was made by {_made_by({'code': r.get('made_by')})}: rerun it, or `--reuse-stale`")
        elif r["status"] != "ok":
            why.append(f"`{n}` {r['status']}" + (f" (log: {r['log']})" if r.get("log") else ""))
    return "; ".join(why)


def _not_run(records: dict, names) -> bool:
    """Every one of ``names`` is outside the budget or has not run yet (none failed, was skipped or is stale)."""
    return all(records.get(n, {}).get("status", "not run yet") == "not run yet" for n in names)


def _section(title, claim, records, names, **kw) -> dict:
    steps = [records[n] for n in names if n in records]
    notes = [
        f"`{n}` is stale: made by {_made_by(records[n])}, reused with --reuse-stale"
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


def _judge(s: dict, records: dict, verdict: tuple[str, list[str]]) -> dict:
    """Set the section's verdict: "not run" where none of its steps is in the budget or has run yet;
    "incomplete" where one of them did not finish (a result reused from before it included); else the
    rule's. The steps that did not finish are named."""
    if _not_run(records, s["needs"]):
        s["verdict"] = NOT_RUN
    else:
        finished = all(records.get(n, {}).get("status") == "ok" for n in s["needs"])
        s["verdict"] = verdict[0] if finished else INCOMPLETE
        s["notes"] += verdict[1]
    if missing := _missing(records, s["needs"]):
        s["notes"].append("not measured: " + missing)
    return s


def _cm(metres) -> str:
    return "n/a" if metres is None else f"{100 * metres:.2f}"


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f}%"


def _stat(a: dict | None, scale=1.0, fmt="{:.3f}") -> str:
    if not a:
        return "n/a"
    text = fmt.format(scale * a["mean"])
    return text + (f" ± {fmt.format(scale * a['sd'])}" if a.get("sd") else "")


def _contrast_rows(result: dict, env: str) -> list[list[str]]:
    rows = []
    for model, m in result["models"].items():
        a, n = m["aggregate"], len(m["per_seed"])
        pct = {
            k: _stat(a["success"][k], 100, "{:.0f}") + " %" if k in a["success"] else "n/a" for k in ("P", "PID", "MPC")
        }
        rows.append(
            [
                env,
                model + (f" ({n} seeds)" if n > 1 else ""),
                _stat(a["min_abs_correlation"]),
                _stat(a["folded_fraction"], 100, "{:.1f}") + " %",
                pct["P"],
                pct["PID"],
                pct["MPC"],
            ]
        )
    return rows


def _min_corr(a: dict) -> float | None:
    return (a["min_abs_correlation"] or {}).get("mean")


def _pid_success(a: dict) -> float | None:
    return (a["success"].get("PID") or {}).get("mean")


def _contrast_models(b: Budget) -> dict[str, tuple[str, ...]]:
    """Each environment of the budget's contrast with the models its ``nvae compare`` step trains."""
    out = {}
    for st in b.steps:
        if st.name.startswith("contrast_"):
            models = st.flag("--models")
            if models is None:
                from .models import MODELS

                models = list(MODELS)
            out[st.name.removeprefix("contrast_")] = tuple(models)
    return out


def build_sections(out: Path, b: Budget, records: dict) -> list[dict]:
    wanted = _contrast_models(b)
    contrast = {env: _result(out, f"contrast_{env}", records) for env in wanted}
    measured = {env: r for env, r in contrast.items() if r is not None}
    names = [f"contrast_{env}" for env in wanted]
    not_here = [env for env in PAPER_ENVS if env not in wanted]
    columns = ["environment", "model", "min abs correlation", "folded", "P success", "PID success", "MPC success"]
    rows = [row for env, r in measured.items() for row in _contrast_rows(r, env)]
    sections = []

    fig2 = _section(
        "Fig. 2: latent spaces",
        "Only the NewtonianVAE's latent space correlates with the true position "
        "(point mass, reacher-2D, fetch-3D); E2C and the VAE mix or fold the coordinates.",
        records,
        names,
        columns=columns[:4],
        rows=[r[:4] for r in rows],
    )
    _judge(fig2, records, contrast_verdict(contrast, wanted, _min_corr, "min |correlation|", bar=0.95, margin=0.03))
    fig2["figures"] = [str(out / env / "latent_spaces.png") for env in measured]
    if not_here:
        fig2["notes"].append(f"{', '.join(not_here)}: not part of the {b.name} budget")
    sections.append(fig2)

    fig4 = _section(
        "Fig. 4: P-control trajectories, PID and MPC convergence",
        "Only in the NewtonianVAE's latent does a "
        "P-controller (K_p 8) lead the system from the start to the goal image; PID (8, 2, 0.5) converges for it "
        "and not for the baselines; MPC with CEM is the contrast.",
        records,
        names,
        columns=columns[:2] + columns[4:],
        rows=[r[:2] + r[4:] for r in rows],
    )
    _judge(fig4, records, contrast_verdict(contrast, wanted, _pid_success, "PID success", bar=0.9, margin=0.2))
    for env, r in measured.items():
        fig4["figures"] += [str(out / env / "convergence_PID.png")]
        fig4["figures"] += [
            str(_first_run(out, env, m, r["seed"]) / "control" / "trajectories_P.png") for m in r["models"]
        ]
        fig4["notes"].append(f"{env}: success = final true distance < {r['threshold']:g}, on {r['goals']}")
    if not_here:
        fig4["notes"].append(f"{', '.join(not_here)}: not part of the {b.name} budget")
    sections.append(fig4)

    sections += _imitation_sections(out, b, records)
    sections.append(_standin_section(out, records))
    sections.append(_dmp_section(out, b, records))
    return sections


def _imitation_sections(out: Path, b: Budget, records: dict) -> list[dict]:
    names = ["contrast_reacher", "reacher_demos", "table1"]
    step = next((st for st in b.steps if st.name == "table1"), None)
    methods = tuple(",".join(step.flag("--methods") or []).split(",")) if step else ()
    r = _result(out, "table1", records)
    t1 = _section(
        "Table 1: imitation from demonstrations (reacher, reward max 3.0)",
        "Switching P-controllers found by "
        "the MDN reach all three balls in order from a single demonstration (3.0 clean, 2.17 with action noise); "
        "an LSTM needs 10 (0.81 with one); GAIL with 100 demonstrations reaches 0.62.",
        records,
        names,
        columns=["demos", "method", "clean (ours)", "noisy (ours)", "clean (paper)", "noisy (paper)"],
    )
    f5 = _section(
        "Fig. 5: the mixture of P-controllers and the rollouts",
        "From one demonstration the MDN's components "
        "tile the latent space, one goal at each ball, and the FSM over them reproduces the task; "
        "the LSTM's rollouts drift.",
        records,
        names,
        columns=["demos", "component", "ball", "final finger error (cm)"],
    )
    _judge(t1, records, table1_verdict(r, methods))
    _judge(f5, records, goals_verdict(r))
    if r is None:
        return [t1, f5]
    cells = {(row["demos"], row["method"], row["noise"] > 0): row for row in r["rows"]}
    paper = r.get("paper", {})
    for n in r["config"]["demos"]:
        for method in r["config"]["methods"]:
            if method == "gail":
                if (n, "gail", False) in cells:
                    c = cells[(n, "gail", False)]
                    t1["rows"].append(
                        [
                            str(n),
                            "gail",
                            f"{c['mean']:.2f} ± {c['ci95']:.2f}",
                            "",
                            paper.get(str(n), {}).get("gail", ""),
                            "",
                        ]
                    )
                continue
            clean, noisy = cells.get((n, method, False)), cells.get((n, method, True))
            p = paper.get(str(n), {})
            t1["rows"].append(
                [str(n), method]
                + [f"{c['mean']:.2f} ± {c['ci95']:.2f}" if c else "n/a" for c in (clean, noisy)]
                + [p.get(f"{method} clean", ""), p.get(f"{method} noisy", "")]
            )
    clean, noisy = cells.get((0, "demonstrator", False)), cells.get((0, "demonstrator", True))
    if clean or noisy:  # the ceiling: the scripted demonstrator from the true state, same starts and noise
        scores = [f"{c['mean']:.2f} ± {c['ci95']:.2f}" if c else "n/a" for c in (clean, noisy)]
        t1["rows"].append(["ceiling", "scripted demonstrator (true state)", *scores, "", ""])
    t1["notes"].append(
        f"{r['config']['rollouts']} rollouts per cell, ± 95% interval; demonstrations of seed "
        f"{TEST_DEMO_SEED} and rollouts of seed {TEST_ROLLOUT_SEED} (settings were chosen on seed 100)"
    )
    t1["figures"] = [f for f in r["figures"] if Path(f).name == "rollouts.png"]
    goals = [g for g in r["goals"] if g["demos"] == ONE_DEMO]
    f5["rows"] = [
        [str(g["demos"]), str(g["component"]), str(g["ball"]), f"{100 * g['end_effector_error']:.2f}"] for g in goals
    ]
    f5["figures"] = [f for f in r["figures"] if Path(f).name in ("goals.png", "rollouts.png")]
    f5["notes"].append(f"a goal counts where its P-law ends within {GOAL_RADIUS_M:g} of its ball (the reward's radius)")
    return [t1, f5]


def _standin_section(out: Path, records: dict) -> dict:
    r = _result(out, "standin", records)
    s = _section(
        "Fig. 6: goals and segmentation from recorded frames (PR2 stand-in)",
        "From 836 recorded frames and "
        "actions, no true state, the small-data model (A = 0, B = 0, C = 1, KL to N(0, 1)) and the MDN with the "
        "entropy term find the six goals of the PR2's hexagon and segment the sequence.",
        records,
        ["standin"],
        columns=["target", "goal error (cm)"],
    )
    s["notes"].append(
        "no PR2 recording is reachable here: Fetch's arm driven through six targets in a hexagon, "
        "exported as a Minari dataset without states (docs/recorded.md)"
    )
    _judge(s, records, standin_verdict(r))
    if r is None:
        return s
    errors = r.get("goal_errors_m") or []
    s["rows"] = [[str(k), f"{100 * e:.1f}"] for k, e in enumerate(errors) if e is not None]
    if r.get("segment_accuracy") is not None:
        s["rows"].append(["held-out frames segmented correctly", f"{100 * r['segment_accuracy']:.0f}%"])
    within = sum(e is not None and e < STANDIN_GOAL_M for e in errors)
    s["notes"].append(
        f"{within} of 6 goals within 3 cm of their targets; seed {r['seed']} (a test seed: the "
        f"settings were chosen on seed 0), {r['epochs']} epochs"
    )
    s["figures"] = [r["figure"]] if r.get("figure") else []
    return s


def _dmp_section(out: Path, b: Budget, records: dict) -> dict:
    dmp_steps = [st for st in b.steps if st.name.startswith("dmp_")]
    names = [f"contrast_{b.dmp_env}"] + [st.name for st in dmp_steps]
    s = _section(
        "Fig. 7: DMP path following in the latent space",
        "A DMP fitted to a demonstration in the NewtonianVAE's "
        "latent space follows the path from pixels (fetch-3D), also from a moved start.",
        records,
        names,
        columns=["demonstration", "start moved (cm)", "rollouts", "RMS path error (cm)", "final error (cm)"],
    )
    offsets = {
        st.name: tuple(float(v) for v in ",".join(st.flag("--start-offsets") or ["0,0.05"]).split(",") if v)
        for st in dmp_steps
    }
    results = {name: _result(out, name, records) for name in offsets}
    _judge(s, records, dmp_verdict(results, offsets))
    for r in results.values():
        if r is None:
            continue
        for row in r["summary"]:
            s["rows"].append(
                [
                    row["demo"],
                    f"{100 * row['start_offset']:g}",
                    str(row["rollouts"]),
                    _cm(row.get("rms_m_mean")),
                    _cm(row.get("final_error_m_mean")),
                ]
            )
        s["figures"] += r["figures"]
    if any(r is not None for r in results.values()):
        s["notes"].append(
            f"a path counts as followed within {100 * PATH_TOLERANCE_M:g} cm RMS; the G path of "
            "docs/dmp.md, drawn by a scripted tracker (visual) or in latent coordinates (latent)"
        )
    return s


# ---------------------------------------------------------------- rendering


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
        f"{report['step_seconds'] / 60:.1f} min in all (a step two items share counts in both rows). Numbers are on "
        "seeds no setting was chosen on.",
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
            [f"`{name}`", status, f"`{_made_by({'code': code})}`", f"`{r.get('key', '')}`", f"{r['seconds'] / 60:.1f}"]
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
