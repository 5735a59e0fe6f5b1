"""``nvae reproduce``: every figure and table of the paper from one command, in one report.

Each step is one of the project's own commands (``nvae compare``, ``nvae collect``, ``nvae imitate``,
``nvae dmp``, the PR2 stand-in), run as a child process with ``--json``; a step that finished is
recorded in ``OUT/steps/NAME.json`` and reused by the next call, and a step that stopped resumes
where its command resumes (training resumes from its checkpoint). Then ``OUT/report.md`` and
``OUT/report.html`` (figures inline, viewable offline) hold one section per paper item: the paper's
claim, our figure beside it, the commands, the wall time and a verdict::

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

#: Goals no setting was chosen on (the validation goals are seed 777), and the demonstrations'
#: seed of the reported Table 1 (settings were chosen on demonstrations of seed 100).
TEST_CONTROL_SEED, TEST_DEMO_SEED, TEST_ROLLOUT_SEED = 2718, 2026, 7
#: The stand-in's seed 0 is the one its settings were chosen on; seeds 1 and 2 are test seeds.
STANDIN_TEST_SEED = 1
#: Success distance of a path: the DMP issue's 2 cm.
PATH_TOLERANCE_M = 0.02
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


def _first_run(out: Path, env: str, model: str, seed: int, seeds: int) -> Path:
    return out / env / model if seeds == 1 else out / env / model / f"seed_{seed}"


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
        contrast = [_compare("point_mass", out, seed, 600, all_models, seeds=3, episodes=1000, jobs=jobs),
                    _compare("reacher", out, seed, 900, all_models, episodes=1000, jobs=jobs),
                    _compare("fetch", out, seed, 360, all_models, jobs=jobs)]  # fmt: skip
        demos, counts, methods, rollouts, standin_epochs = 100, "1,10,100", "switching-p,lstm,gail", 100, 300
        b.dmp_env, seeds_pm = "fetch", 3
    else:
        epochs_pm, epochs_reacher = (1, 1) if tiny else (10, 20)
        contrast = [_compare("point_mass", out, seed, 57, all_models, epochs=epochs_pm, jobs=jobs),
                    _compare("reacher", out, seed, 14, ("newtonian",), epochs=epochs_reacher, jobs=jobs)]  # fmt: skip
        demos, counts, methods, rollouts, standin_epochs = 10, "1,10", "switching-p,lstm", 20, 100
        if tiny:
            demos, counts, rollouts, standin_epochs = 2, "1,2", 2, 1
        seeds_pm = 1
    if tiny:
        contrast = [Step(s.name, (*s.argv, "--preset", "tiny"), 0.2) for s in contrast]
    b.steps += contrast
    reacher_run = _first_run(out, "reacher", "newtonian", seed, 1)
    b.steps.append(Step("reacher_demos", ("collect", "reacher", "--demos", str(demos), "--steps", "100",
                                          "--seed", str(TEST_DEMO_SEED + seed), "--out", str(out / "reacher_demos")),
                        0.1 if tiny else demos * 0.02))  # fmt: skip
    imitate = ["imitate", str(reacher_run), str(out / "reacher_demos"), "--demos", counts, "--methods", methods,
               "--rollouts", str(rollouts), "--seed", str(TEST_ROLLOUT_SEED + seed), "--out", str(out / "table1"),
               "--json", str(out / "results" / "table1.json"), "--no-progress"]  # fmt: skip
    imitate += ["--preset", "tiny"] if tiny else []
    b.steps.append(Step("table1", tuple(imitate), 0.3 if tiny else (15 if name == "full" else 2),
                        needs=("contrast_reacher", "reacher_demos")))  # fmt: skip
    b.steps.append(Step("standin", ("--seed", str(STANDIN_TEST_SEED + seed), "--epochs", str(standin_epochs),
                                    "--out", str(out / "standin"), "--json", str(out / "results" / "standin.json")),
                        0.3 if tiny else standin_epochs * 0.035, module="newtonian_vae.standin"))  # fmt: skip
    dmp_run = _first_run(out, b.dmp_env, "newtonian", seed, seeds_pm if b.dmp_env == "point_mass" else 1)
    for demo in ("visual", "latent") if name == "full" else ("visual",):
        argv = ["dmp", str(dmp_run), "--demo", demo, "--path", "g", "--start-offsets", "0,0.05",
                "--rollouts", "2" if tiny else "10", "--seed", str(seed), "--out", str(out / f"dmp_{demo}"),
                "--json", str(out / "results" / f"dmp_{demo}.json")]  # fmt: skip
        argv += ["--preset", "tiny"] if tiny else []
        b.steps.append(Step(f"dmp_{demo}", tuple(argv), 0.2 if tiny else 1, needs=(f"contrast_{b.dmp_env}",)))
    return b


# ---------------------------------------------------------------- running


def _done(out: Path, step: Step) -> dict | None:
    marker = out / "steps" / f"{step.name}.json"
    if not marker.exists():
        return None
    record = json.loads(marker.read_text())
    return record if _same_results(record.get("command", "")) == _same_results(step.command()) else None


def run_steps(out: Path, b: Budget, log=print, run: bool = True) -> dict[str, dict]:
    """Run (or reuse) every step of ``b``; returns ``{name: record}`` with ``status`` ok, failed,
    skipped (a step it needs did not finish) or, with ``run=False``, "not run yet"."""
    records: dict[str, dict] = {}
    todo = [s for s in b.steps if _done(out, s) is None]
    left = sum(s.minutes for s in todo)
    for k, step in enumerate(b.steps, 1):
        head = f"[{k}/{len(b.steps)}] {step.name}"
        record = _done(out, step)
        if record is not None:
            log(f"{head}: reusing ({record['seconds'] / 60:.1f} min when it ran)")
            records[step.name] = record
            continue
        if not run:
            records[step.name] = {"command": step.command(), "status": "not run yet", "seconds": 0.0}
            continue
        missing = [n for n in step.needs if records.get(n, {}).get("status") != "ok"]
        if missing:
            log(f"{head}: skipped, it needs {', '.join(missing)}")
            records[step.name] = {"command": step.command(), "status": "skipped", "needs": missing, "seconds": 0.0}
            left -= step.minutes
            continue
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
        record = {"command": step.command(), "status": "ok" if rc == 0 else "failed", "seconds": seconds,
                  "returncode": rc, "log": str(log_path)}  # fmt: skip
        if rc == 0:
            write_json(out / "steps" / f"{step.name}.json", record)
            log(f"    done in {seconds / 60:.1f} min")
        else:
            tail = log_path.read_text().strip().splitlines()[-1:] or [""]
            log(f"    failed (exit {rc}) after {seconds / 60:.1f} min: {tail[0][:200]}")
        records[step.name] = record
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
            log(f"    {minutes:.0f} min in (about {max(step.minutes - minutes, 0):.0f} min left in this step): "
                f"{_last_line(log_path)}")  # fmt: skip
        except BaseException:
            child.terminate()  # an interrupt stops the step too; the next call resumes it
            child.wait()
            raise


def run_reproduce(
    out: Path, budget_name: str = "quick", seed: int = 0, log=print, steps: Budget | None = None,
    report_only: bool = False, jobs: int = 1,
) -> dict:  # fmt: skip
    """Run or reuse the steps of budget ``budget_name`` (or ``steps``) and write the report; with
    ``report_only``, write it from the steps finished so far and run none."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    b = steps or budget(budget_name, out, seed, jobs=jobs)
    budget_name = b.name
    t0 = time.time()
    log(f"reproducing the paper's figures and tables ({budget_name} budget) in {out}")
    records = run_steps(out, b, log, run=not report_only)
    sections = build_sections(out, b, records)
    command = f"nvae reproduce --budget {budget_name} --seed {seed} --out {out}"
    command += f" --jobs {jobs}" if jobs > 1 else ""
    report = {"budget": budget_name, "seed": seed, "wall_seconds": time.time() - t0,
              "step_seconds": sum(r["seconds"] for r in records.values()), "steps": records,
              "sections": sections, "command": command}  # fmt: skip
    write_json(out / "report.json", report)
    write_text(out / "report.md", markdown(report, out))
    write_text(out / "report.html", to_html(report, out))
    log(f"report: {out / 'report.md'} and {out / 'report.html'}")
    for s in sections:
        log(f"  {s['title']}: {s['verdict']}")
    return report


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
        elif r["status"] != "ok":
            why.append(f"`{n}` {r['status']}" + (f" (log: {r['log']})" if r.get("log") else ""))
    return "; ".join(why)


def _section(title, claim, records, names, **kw) -> dict:
    steps = [records[n] for n in names if n in records]
    return {"title": title, "claim": claim, "commands": [s["command"] for s in steps],
            "seconds": sum(s["seconds"] for s in steps), "rows": [], "figures": [], "notes": [], **kw}  # fmt: skip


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
        pct = {k: _stat(a["success"][k], 100, "{:.0f}") + " %" if k in a["success"] else "n/a"
               for k in ("P", "PID", "MPC")}  # fmt: skip
        rows.append([env, model + (f" ({n} seeds)" if n > 1 else ""), _stat(a["min_abs_correlation"]),
                     _stat(a["folded_fraction"], 100, "{:.1f}") + " %", pct["P"], pct["PID"], pct["MPC"]])  # fmt: skip
    return rows


def _contrast_verdict(results: dict[str, dict], metric, bar: float, margin: float) -> tuple[str, list[str]]:
    """``metric(aggregate) -> number or None``: reproduced where the NewtonianVAE reaches ``bar`` in
    every environment and beats every baseline by ``margin``; partly where it is the best but misses
    the bar or the margin, or reaches the bar with no baseline run; not otherwise."""
    verdicts, notes = [], []
    for env, r in results.items():
        own = metric(r["models"]["newtonian"]["aggregate"])
        others = [metric(v["aggregate"]) for m, v in r["models"].items() if m != "newtonian"]
        best = max((v for v in others if v is not None), default=None)
        if own is None:
            verdicts.append("not")
        elif best is None:
            notes.append(f"{env}: no baseline at this budget (`--budget full` runs them)")
            verdicts.append("partly" if own >= bar else "not")
        elif own >= bar and own - best >= margin:
            verdicts.append("reproduced")
        else:
            verdicts.append("partly" if own > best else "not")
    if not verdicts:
        return "not run", notes
    if all(v == "reproduced" for v in verdicts):
        return "reproduced", notes
    return ("not" if all(v == "not" for v in verdicts) else "partly"), notes


def _min_corr(a: dict) -> float | None:
    return (a["min_abs_correlation"] or {}).get("mean")


def _pid_success(a: dict) -> float | None:
    return (a["success"].get("PID") or {}).get("mean")


def build_sections(out: Path, b: Budget, records: dict) -> list[dict]:
    contrast = {env: _result(out, f"contrast_{env}", records) for env in ("point_mass", "reacher", "fetch")}
    measured = {env: r for env, r in contrast.items() if r is not None}
    names = [f"contrast_{env}" for env in b.contrast]
    not_here = [env for env in ("point_mass", "reacher", "fetch") if env not in b.contrast]
    columns = ["environment", "model", "min abs correlation", "folded", "P success", "PID success", "MPC success"]
    rows = [row for env, r in measured.items() for row in _contrast_rows(r, env)]
    sections = []

    fig2 = _section(
        "Fig. 2: latent spaces", "Only the NewtonianVAE's latent space correlates with the true position "
        "(point mass, reacher-2D, fetch-3D); E2C and the VAE mix or fold the coordinates.", records, names,
        columns=columns[:4], rows=[r[:4] for r in rows],
    )  # fmt: skip
    fig2["verdict"], fig2["notes"] = _contrast_verdict(measured, _min_corr, bar=0.95, margin=0.03)
    fig2["figures"] = [str(out / env / "latent_spaces.png") for env in measured]
    if not_here:
        fig2["notes"].append(f"{', '.join(not_here)}: not part of the {b.name} budget")
    if missing := _missing(records, names):
        fig2["notes"].append("not measured: " + missing)
    sections.append(fig2)

    fig4 = _section(
        "Fig. 4: P-control trajectories, PID and MPC convergence", "Only in the NewtonianVAE's latent does a "
        "P-controller (K_p 8) lead the system from the start to the goal image; PID (8, 2, 0.5) converges for it "
        "and not for the baselines; MPC with CEM is the contrast.", records, names,
        columns=columns[:2] + columns[4:], rows=[r[:2] + r[4:] for r in rows],
    )  # fmt: skip
    fig4["verdict"], fig4["notes"] = _contrast_verdict(measured, _pid_success, bar=0.9, margin=0.2)
    for env, r in measured.items():
        seeds = len(r["seeds"])
        fig4["figures"] += [str(out / env / "convergence_PID.png")]
        fig4["figures"] += [str(_first_run(out, env, m, r["seed"], seeds) / "control" / "trajectories_P.png")
                            for m in r["models"]]  # fmt: skip
        fig4["notes"].append(f"{env}: success = final true distance < {r['threshold']:g}, on {r['goals']}")
    if not_here:
        fig4["notes"].append(f"{', '.join(not_here)}: not part of the {b.name} budget")
    if missing := _missing(records, names):
        fig4["notes"].append("not measured: " + missing)
    sections.append(fig4)

    sections += _imitation_sections(out, records)
    sections.append(_standin_section(out, records))
    sections.append(_dmp_section(out, b, records))
    return sections


def _imitation_sections(out: Path, records: dict) -> list[dict]:
    names = ["contrast_reacher", "reacher_demos", "table1"]
    r = _result(out, "table1", records)
    t1 = _section(
        "Table 1: imitation from demonstrations (reacher, reward max 3.0)", "Switching P-controllers found by "
        "the MDN reach all three balls in order from a single demonstration (3.0 clean, 2.17 with action noise); "
        "an LSTM needs 10 (0.81 with one); GAIL with 100 demonstrations reaches 0.62.", records, names,
        columns=["demos", "method", "clean (ours)", "noisy (ours)", "clean (paper)", "noisy (paper)"],
    )  # fmt: skip
    f5 = _section(
        "Fig. 5: the mixture of P-controllers and the rollouts", "From one demonstration the MDN's components "
        "tile the latent space, one goal at each ball, and the FSM over them reproduces the task; "
        "the LSTM's rollouts drift.", records, names, columns=["demos", "component", "ball", "final finger error (cm)"],
    )  # fmt: skip
    if r is None:
        for s in (t1, f5):
            s["verdict"] = "not run"
            s["notes"].append("not measured: " + _missing(records, names))
        return [t1, f5]
    cells = {(row["demos"], row["method"], row["noise"] > 0): row for row in r["rows"]}
    paper = r.get("paper", {})
    for n in r["config"]["demos"]:
        for method in r["config"]["methods"]:
            if method == "gail":
                if (n, "gail", False) in cells:
                    c = cells[(n, "gail", False)]
                    t1["rows"].append([str(n), "gail", f"{c['mean']:.2f} ± {c['ci95']:.2f}", "",
                                       paper.get(str(n), {}).get("gail", ""), ""])  # fmt: skip
                continue
            clean, noisy = cells.get((n, method, False)), cells.get((n, method, True))
            p = paper.get(str(n), {})
            t1["rows"].append([str(n), method] + [f"{c['mean']:.2f} ± {c['ci95']:.2f}" if c else "n/a"
                                                  for c in (clean, noisy)]
                              + [p.get(f"{method} clean", ""), p.get(f"{method} noisy", "")])  # fmt: skip
    one = cells.get((min(r["config"]["demos"]), "switching-p", False))
    lstm_one = cells.get((min(r["config"]["demos"]), "lstm", False))
    if one is None:
        t1["verdict"] = "not run"
    elif one["mean"] >= 2.9 and (lstm_one is None or lstm_one["mean"] < one["mean"]):
        t1["verdict"] = "reproduced" if "gail" in r["config"]["methods"] else "partly"
    else:
        t1["verdict"] = "partly" if one["mean"] >= 2.0 else "not"
    if "gail" not in r["config"]["methods"]:
        t1["notes"].append("GAIL and the 100-demonstration row are in `--budget full` only")
    t1["notes"].append(
        f"{r['config']['rollouts']} rollouts per cell, ± 95% interval; demonstrations of seed "
        f"{TEST_DEMO_SEED} and rollouts of seed {TEST_ROLLOUT_SEED} (settings were chosen on seed 100)"
    )
    t1["figures"] = [f for f in r["figures"] if Path(f).name == "rollouts.png"]
    goals = [g for g in r["goals"] if g["demos"] == min(r["config"]["demos"])]
    f5["rows"] = [[str(g["demos"]), str(g["component"]), str(g["ball"]), f"{100 * g['end_effector_error']:.2f}"]
                  for g in goals]  # fmt: skip
    f5["figures"] = [f for f in r["figures"] if Path(f).name in ("goals.png", "rollouts.png")]
    balls = {g["ball"] for g in goals}
    ok = len(balls) == 3 and all(g["end_effector_error"] < 0.015 for g in goals)
    f5["verdict"] = "reproduced" if ok else ("partly" if len(balls) >= 2 else "not")
    f5["notes"].append("a goal counts where its P-law ends within 0.015 of its ball (the reward's radius)")
    return [t1, f5]


def _standin_section(out: Path, records: dict) -> dict:
    r = _result(out, "standin", records)
    s = _section(
        "Fig. 6: goals and segmentation from recorded frames (PR2 stand-in)", "From 836 recorded frames and "
        "actions, no true state, the small-data model (A = 0, B = 0, C = 1, KL to N(0, 1)) and the MDN with the "
        "entropy term find the six goals of the PR2's hexagon and segment the sequence.", records, ["standin"],
        columns=["target", "goal error (cm)"],
    )  # fmt: skip
    s["notes"].append("no PR2 recording is reachable here: Fetch's arm driven through six targets in a hexagon, "
                      "exported as a Minari dataset without states (docs/recorded.md)")  # fmt: skip
    if r is None:
        s["verdict"] = "not run"
        s["notes"].append("not measured: " + _missing(records, ["standin"]))
        return s
    errors = r["goal_errors_m"]
    s["rows"] = [[str(k), f"{100 * e:.1f}"] for k, e in enumerate(errors)]
    s["rows"].append(["held-out frames segmented correctly", f"{100 * r['segment_accuracy']:.0f}%"])
    within = sum(e < 0.03 for e in errors)
    s["verdict"] = ("reproduced" if within == 6 and r["segment_accuracy"] >= 0.9
                    else "partly" if within >= 4 or r["segment_accuracy"] >= 0.7 else "not")  # fmt: skip
    s["notes"].append(f"{within} of 6 goals within 3 cm of their targets; seed {r['seed']} (a test seed: the "
                      f"settings were chosen on seed 0), {r['epochs']} epochs")  # fmt: skip
    s["figures"] = [r["figure"]]
    return s


def _dmp_section(out: Path, b: Budget, records: dict) -> dict:
    names = [f"contrast_{b.dmp_env}"] + [st.name for st in b.steps if st.name.startswith("dmp_")]
    s = _section(
        "Fig. 7: DMP path following in the latent space", "A DMP fitted to a demonstration in the NewtonianVAE's "
        "latent space follows the path from pixels (fetch-3D), also from a moved start.", records, names,
        columns=["demonstration", "start moved (cm)", "rollouts", "RMS path error (cm)", "final error (cm)"],
    )  # fmt: skip
    found = False
    worst = 0.0
    for st in b.steps:
        r = _result(out, st.name, records) if st.name.startswith("dmp_") else None
        if r is None:
            continue
        found = True
        for row in r["summary"]:
            s["rows"].append([row["demo"], f"{100 * row['start_offset']:g}", str(row["rollouts"]),
                              f"{100 * row['rms_m_mean']:.2f}", f"{100 * row['final_error_m_mean']:.2f}"])  # fmt: skip
            worst = max(worst, row["rms_m_mean"])
        s["figures"] += r["figures"]
        env = r["env"]
    if not found:
        s["verdict"] = "not run"
        s["notes"].append("not measured: " + _missing(records, names))
        return s
    s["verdict"] = ("reproduced" if env == "fetch" and worst < PATH_TOLERANCE_M
                    else "partly" if worst < PATH_TOLERANCE_M else "not")  # fmt: skip
    if env != "fetch":
        s["notes"].append(f"on the {env} at this budget (the paper's is fetch-3D: `--budget full`)")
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
        f"Regenerate: `{report['command']}` (a second call reuses every finished step). Steps took "
        f"{report['step_seconds'] / 60:.1f} min in all (a step two items share counts in both rows). Numbers are on "
        "seeds no setting was chosen on.",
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
    return "\n".join(lines) + "\n"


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
        f"<p>Regenerate: <code>{e(report['command'])}</code>. Steps took {report['step_seconds'] / 60:.1f} min.</p>",
        "<table><tr><th>item</th><th>verdict</th><th>wall time</th></tr>",
    ]
    for s in report["sections"]:
        parts.append(f"<tr><td>{e(s['title'])}</td><td>{e(s['verdict'])}</td><td>{s['seconds'] / 60:.1f} min</td></tr>")
    parts.append("</table>")
    for s in report["sections"]:
        parts += [f"<h2>{e(s['title'])}</h2>", f"<p><b>Paper:</b> {e(s['claim'])}</p>",
                  f"<p><b>Verdict:</b> {e(s['verdict'])}</p>"]  # fmt: skip
        if s["rows"]:
            parts.append("<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in s["columns"]) + "</tr>")
            parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in s["rows"]]
            parts.append("</table>")
        items = s["notes"] + [f"wall time {s['seconds'] / 60:.1f} min"]
        parts.append("<ul>" + "".join(f"<li>{e(n)}</li>" for n in items)
                     + "".join(f"<li><code>{e(c)}</code></li>" for c in s["commands"]) + "</ul>")  # fmt: skip
        parts += [_img(f) for f in s["figures"] if Path(f).exists()]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
