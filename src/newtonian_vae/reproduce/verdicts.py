"""One pure function per paper item: the parsed results in, ``(verdict, notes)`` out."""

from __future__ import annotations

from ..protocol import PATH_TOLERANCE_M
from ..reports import CompareReport, DmpReport, ImitationReport, StandinReport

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
#: Figs. 2 and 4: (bar, margin) of :func:`env_verdict` on min |correlation| and on PID success.
FIG2_BAR = (0.95, 0.03)
FIG4_BAR = (0.9, 0.2)


def env_verdict(own: float, best: float | None, bar: float, margin: float) -> str:
    """Figs. 2 and 4, one environment: reproduced where the NewtonianVAE's ``own`` number reaches
    ``bar`` and beats the best baseline's ``best`` by ``margin``; partly where it is the best but
    misses the bar or the margin, or reaches the bar with no baseline run (``best`` ``None``); not
    otherwise."""
    if best is None:
        return "partly" if own >= bar else "not"
    if own >= bar and own - best >= margin:
        return "reproduced"
    return "partly" if own > best else "not"


def min_corr(aggregate) -> float | None:
    """Fig. 2's number of one model: its min |correlation|, mean over the training seeds."""
    return aggregate.min_abs_correlation.mean if aggregate.min_abs_correlation else None


def pid_success(aggregate) -> float | None:
    """Fig. 4's number of one model: its PID success, mean over the training seeds."""
    pid = aggregate.success.get("PID")
    return pid.mean if pid else None


def report_verdict(report: CompareReport, metric, bar: float, margin: float):
    """One ``nvae compare`` report judged as its environment alone: ``(verdict, the NewtonianVAE's
    number, {baseline: number})`` by :func:`env_verdict`; incomplete where a number is missing."""
    values = {m: metric(r.aggregate) for m, r in report.models.items()}
    own = values.pop("newtonian", None)
    if own is None or None in values.values():
        return INCOMPLETE, own, values
    return env_verdict(own, max(values.values(), default=None), bar, margin), own, values


def contrast_verdict(
    results: dict[str, CompareReport | None],
    models: dict[str, tuple[str, ...]],
    metric,
    what: str,
    bar: float,
    margin: float,
) -> tuple[str, list[str]]:
    """Figs. 2 and 4. ``models``: the environments the budget runs, each with the models its step
    trains; ``results``: each one's ``nvae compare`` report, ``None`` where its step did not finish or
    its report does not read;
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
            if m not in r.models:
                missing.append(f"{env}: no {m} row")
            elif metric(r.models[m].aggregate) is None:
                missing.append(f"{env}: no {what} for {m}")
    if not models:
        missing.append("no environment run")
    if missing:
        return INCOMPLETE, missing
    verdicts = []
    for env in models:
        r = results[env].models
        own = metric(r["newtonian"].aggregate)
        best = max((metric(v.aggregate) for m, v in r.items() if m != "newtonian"), default=None)
        if best is None:
            notes.append(f"{env}: no baseline at this budget (`--budget full` runs them)")
        verdicts.append(env_verdict(own, best, bar, margin))
    if all(v == "not" for v in verdicts):
        return "not", notes
    absent = [env for env in PAPER_ENVS if env not in models]
    if all(v == "reproduced" for v in verdicts):
        if not absent:
            return "reproduced", notes
        notes.append(f"reproduced where run; {', '.join(absent)} not run, so partly")
    return "partly", notes


def table1_verdict(result: ImitationReport | None, methods: tuple[str, ...]) -> tuple[str, list[str]]:
    """Table 1. ``result``: the ``nvae imitate`` report, ``None`` where its step did not finish;
    ``methods``: the methods the step was asked for.

    incomplete: no result, or a row missing: switching-P clean and noisy and the LSTM clean from one
    demonstration, and, where GAIL was asked for, a GAIL row. Else not: switching-P below 2.0 clean
    from one; reproduced: ≥ 2.9 clean and ≥ 2.0 noisy from one, above the LSTM's clean from one, and
    above every GAIL row; partly otherwise (GAIL not asked for included)."""
    if result is None:
        return INCOMPLETE, ["no result"]
    cells = {(row.demos, row.method, row.noise > 0): row for row in result.rows}
    gail = [row.mean for row in result.rows if row.method == "gail"]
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
    clean, noisy, lstm = (cells[key].mean for key in needed.values())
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


def goals_verdict(result: ImitationReport | None) -> tuple[str, list[str]]:
    """Fig. 5. ``result``: the ``nvae imitate`` report, ``None`` where its step did not finish.

    incomplete: no result, or no goal read from one demonstration. Else reproduced: the goals find all
    three balls and every P-law ends within 0.015 of its ball; partly: two balls found; not: fewer."""
    if result is None:
        return INCOMPLETE, ["no result"]
    goals = [g for g in result.goals if g.demos == ONE_DEMO]
    if not goals:
        return INCOMPLETE, [f"no goals read from {ONE_DEMO} demonstration"]
    balls = {g.ball for g in goals}
    if len(balls) == 3 and all(g.end_effector_error < GOAL_RADIUS_M for g in goals):
        return "reproduced", []
    return ("partly" if len(balls) >= 2 else "not"), []


def standin_verdict(result: StandinReport | None) -> tuple[str, list[str]]:
    """Fig. 6. ``result``: the stand-in's report, ``None`` where its step did not finish.

    incomplete: no result (one without a segmentation accuracy does not read), or not six goal errors.
    Else reproduced: six goals within 3 cm and ≥ 90% of held-out frames segmented right; partly: ≥ 4
    goals or ≥ 70%; not."""
    if result is None:
        return INCOMPLETE, ["no result"]
    errors, accuracy = result.goal_errors_m, result.segment_accuracy
    if len(errors) != 6:
        return INCOMPLETE, [f"{len(errors)} goal errors of 6"]
    within = sum(e < STANDIN_GOAL_M for e in errors)
    if within == 6 and accuracy >= 0.9:
        return "reproduced", []
    return ("partly" if within >= 4 or accuracy >= 0.7 else "not"), []


def dmp_verdict(results: dict[str, DmpReport | None], offsets: dict[str, tuple[float, ...]]) -> tuple[str, list[str]]:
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
        have = [row.start_offset for row in r.summary]
        missing += [
            f"`{name}`: no RMS error from a start moved {100 * o:g} cm"
            for o in wanted
            if not any(abs(h - o) < 1e-9 for h in have)
        ]
        if not r.summary:
            missing.append(f"`{name}`: empty summary")
    if missing:
        return INCOMPLETE, missing
    worst = max(row.rms_m_mean for name in offsets for row in results[name].summary)
    envs = {results[name].env for name in offsets}
    if worst >= PATH_TOLERANCE_M:
        return "not", []
    if envs == {"fetch"}:
        return "reproduced", []
    return "partly", [f"on the {', '.join(sorted(envs))} at this budget (the paper's is fetch-3D: `--budget full`)"]
