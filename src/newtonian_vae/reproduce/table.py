"""README's results table, written from the committed result files with the verdict rules of
:mod:`.verdicts`: ``python -m newtonian_vae.reproduce.table --write README.md`` (``--check`` fails when
README differs; the suite runs the check).

Each :class:`Row` names its result files (paths from the repository root), what its seeds were used
for, the departures from the paper its figure depends on (keys of docs/model.md's departures table)
and a function that reads the files and returns the figure's text and the verdict. A row over several
files (one per training seed) takes :func:`combined`: the verdict they share, else "partly".
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..reports import CompareReport, DmpReport, ImitationReport, StandinReport, load
from .verdicts import (
    FIG2_BAR,
    FIG4_BAR,
    INCOMPLETE,
    dmp_verdict,
    env_verdict,
    goals_verdict,
    min_corr,
    pid_success,
    report_verdict,
    standin_verdict,
    table1_verdict,
)

ROOT = Path(__file__).resolve().parents[3]
BEGIN = "<!-- results table: written by `python -m newtonian_vae.reproduce.table --write README.md`; do not edit -->"
END = "<!-- end of the results table -->"
MODEL_NAMES = {"newtonian": "NVAE", "full-newtonian": "Full-NVAE", "e2c": "E2C", "vae": "VAE"}


@dataclass(frozen=True)
class Row:
    item: str
    env: str
    files: tuple[str, ...]
    #: what the seeds were used for, with the seeds: "test data 5151, seeds 51-53, goals 5252"
    seeds: str
    #: keys of docs/model.md's departures table
    depends_on: tuple[str, ...]
    paper: str
    doc: str
    #: ``read(paths) -> (figure, verdict)``
    read: Callable[[list[Path]], tuple[str, str]]


def _json(path: Path) -> dict:
    return json.loads(path.read_text())


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.0f}%"


def _rates(values: list[float | None]) -> str:
    """Shares as ``"100 / 95 / n/a%"`` (one per on one ``%``)."""
    return " / ".join("n/a" if v is None else f"{100 * v:.0f}" for v in values) + "%"


def combined(verdicts: list[str]) -> str:
    """One verdict of a row over several result files: the one they share; incomplete where one is;
    else partly."""
    if INCOMPLETE in verdicts:
        return INCOMPLETE
    return verdicts[0] if len(set(verdicts)) == 1 else "partly"


def _contrast(metric, bar: tuple[float, float], controllers: tuple[str, ...]):
    """Figs. 2 / 4 from one ``nvae compare`` report: the rule on ``metric``, every model's numbers."""

    def read(paths: list[Path]) -> tuple[str, str]:
        report = load(paths[0], CompareReport)
        verdict, _, _ = report_verdict(report, metric, *bar)
        seeds = "-".join(str(s) for s in (report.seeds[0], report.seeds[-1]))
        parts = []
        for name, m in report.models.items():
            if controllers:
                rates = _rates([_mean(m.aggregate.success.get(c)) for c in controllers])
                parts.append(f"{MODEL_NAMES.get(name, name)} {rates}")
            else:
                parts.append(f"{MODEL_NAMES.get(name, name)} {_mean(m.aggregate.min_abs_correlation):.3f}")
        head = f"{' / '.join(controllers)} success" if controllers else "min \\|corr\\|"
        return f"{head}, mean of seeds {seeds}: " + ", ".join(parts), verdict

    return read


def _mean(stat) -> float | None:
    return None if stat is None else stat.mean


def _sweep_runs(paths: list[Path]) -> list[dict]:
    """The per-seed rows of ``nvae sweep`` JSONs or of its single-row files (``{"key", "result"}``)."""
    runs = []
    for path in paths:
        data = _json(path)
        runs += data["runs"] if "runs" in data else [data["result"]]
    return runs


def _sweep_latent(paths: list[Path]) -> tuple[str, str]:
    """Fig. 2 without a baseline: each seed's correlations; the rule with no baseline gives partly at best."""
    runs = _sweep_runs(paths)
    coords = [c["coordinate"] for c in runs[0]["correlations"]]
    cells = " / ".join(str(r["seed"]) for r in runs)
    values = "; ".join(" / ".join(f"{c['correlation']:+.3f}" for c in r["correlations"]) for r in runs)
    verdict = env_verdict(min(r["min_abs_correlation"] for r in runs), None, *FIG2_BAR)
    return f"{', '.join(coords)} \\|corr\\|, seeds {cells}: {values}; no baseline trained", verdict


def _sweep_control(paths: list[Path]) -> tuple[str, str]:
    """Fig. 4 without a baseline: each seed's P and PID success."""
    runs = _sweep_runs(paths)
    cells = " / ".join(str(r["seed"]) for r in runs)
    p = _rates([r["success"].get("P") for r in runs])
    pid = _rates([r["success"].get("PID") for r in runs])
    verdict = env_verdict(min(r["success"]["PID"] for r in runs), None, *FIG4_BAR)
    unit = f"final true distance < {runs[0]['threshold']:g}"
    return f"seeds {cells}: P {p}, PID {pid} ({unit}); no baseline trained", verdict


def _table1(paths: list[Path]) -> tuple[str, str]:
    """Table 1, one ``nvae imitate`` report per run: switching-P and the LSTM from one demonstration."""
    cells, verdicts = [], []
    for path in paths:
        report = load(path, ImitationReport)
        methods = tuple(dict.fromkeys(r.method for r in report.rows if r.method != "demonstrator"))
        verdicts.append(table1_verdict(report, methods)[0])
        one = {(r.method, r.noise > 0): r.mean for r in report.rows if r.demos == 1}
        one.update({("demonstrator", r.noise > 0): r.mean for r in report.rows if r.method == "demonstrator"})
        pair = lambda m, one=one: f"{one.get((m, False), float('nan')):.2f} / {one.get((m, True), float('nan')):.2f}"  # noqa: E731,E501
        cell = f"switching-P {pair('switching-p')}, LSTM {pair('lstm')}"
        if ("demonstrator", False) in one:
            cell += f", the demonstrator {pair('demonstrator')}"
        cells.append(f"run {Path(path).parent.name}: {cell}")
    return "balls reached of 3 from one demonstration, clean / noisy: " + "; ".join(cells), combined(verdicts)


def _goals(paths: list[Path]) -> tuple[str, str]:
    report = load(paths[0], ImitationReport)
    goals = [g for g in report.goals if g.demos == 1]
    worst = max(g.end_effector_error for g in goals)
    balls = len({g.ball for g in goals})
    return (
        f"one demonstration: goals at {balls} of 3 balls, each P-law ends within {100 * worst:.1f} cm of its ball",
        goals_verdict(report)[0],
    )


def _standin(fit: str):
    """Fig. 6 per stand-in seed: ``fit`` "ours" (the action-aligned chart) or "paper" (the paper's fit)."""

    def read(paths: list[Path]) -> tuple[str, str]:
        cells, verdicts = [], []
        for path in paths:
            report = load(path, StandinReport)
            if fit == "paper":
                paper = report.paper_fit
                if paper is None:
                    return "no fit of the paper's kind recorded", INCOMPLETE
                report = report.model_copy(
                    update={"goal_errors_m": paper.goal_errors_m, "segment_accuracy": paper.segment_accuracy}
                )
            within = sum(e < 0.03 for e in report.goal_errors_m)
            cells.append(f"{within} / {_pct(report.segment_accuracy)}")
            verdicts.append(standin_verdict(report)[0])
        seeds = " / ".join(str(load(p, StandinReport).seed) for p in paths)
        return f"goals within 3 cm of 6 / held-out frames segmented, seeds {seeds}: " + ", ".join(cells), combined(
            verdicts
        )

    return read


def _dmp(paths: list[Path]) -> tuple[str, str]:
    """Fig. 7 per run: the RMS path error from the demonstration's start and from starts moved 5 cm."""
    reports = {str(p): load(p, DmpReport) for p in paths}
    offsets = {name: tuple(row.start_offset for row in r.summary) for name, r in reports.items()}
    verdict, _ = dmp_verdict(reports, offsets)
    cells = []
    for r in reports.values():
        rms = " / ".join(f"{100 * row.rms_m_mean:.2f}" for row in r.summary)
        cells.append(rms)
    moved = " / ".join(f"{100 * row.start_offset:g}" for row in next(iter(reports.values())).summary)
    seeds = " / ".join(Path(p).stem.rsplit("seed", 1)[-1] for p in paths)
    return f"RMS path error (cm) from starts moved {moved} cm, runs {seeds}: " + "; ".join(cells), verdict


#: The reacher's test sweep: runs 51 and 52 later chose the FSM's transit rule (docs/seeds.md).
_SEEDS_5151 = "data 5151 and goals 5252 test; training seed 53 test, 51 and 52 validation"

ROWS = (
    Row(
        "Fig. 2 latent",
        "point mass",
        ("docs/compare_point_mass/report.json",),
        "validation data 31, seeds 31-33, goals 2718",
        ("starts", "baselines", "budget"),
        "only the NVAE correlates",
        "docs/compare_point_mass/report.md",
        _contrast(min_corr, FIG2_BAR, ()),
    ),
    Row(
        "Fig. 4 P / PID / MPC",
        "point mass",
        ("docs/compare_point_mass/report.json",),
        "validation data 31, seeds 31-33, goals 2718",
        ("starts", "baselines", "budget"),
        "only the NVAE converges",
        "docs/compare_point_mass/report.md",
        _contrast(pid_success, FIG4_BAR, ("P", "PID", "MPC")),
    ),
    Row(
        "Fig. 2 latent",
        "reacher",
        ("docs/compare_reacher_warmup/report.json",),
        "validation data 31, seeds 31-33, goals 2718",
        ("warmup", "sigma003", "gain-floor", "broadcast-decoder", "damped-reacher", "baselines", "budget"),
        "only the NVAE correlates",
        "docs/compare_reacher_warmup/report.md",
        _contrast(min_corr, FIG2_BAR, ()),
    ),
    Row(
        "Fig. 4 P / PID / MPC",
        "reacher",
        ("docs/compare_reacher_warmup/report.json",),
        "validation data 31, seeds 31-33, goals 2718",
        ("warmup", "sigma003", "gain-floor", "broadcast-decoder", "damped-reacher", "baselines", "budget"),
        "only the NVAE converges",
        "docs/compare_reacher_warmup/report.md",
        _contrast(pid_success, FIG4_BAR, ("P", "PID", "MPC")),
    ),
    Row(
        "Fig. 2 latent",
        "reacher",
        ("docs/reacher_warmup/sweep_test_data5151.json",),
        _SEEDS_5151,
        ("warmup", "sigma003", "gain-floor", "broadcast-decoder", "damped-reacher", "budget"),
        "only the NVAE correlates",
        "docs/reliability.md",
        _sweep_latent,
    ),
    Row(
        "Fig. 4 P / PID",
        "reacher",
        ("docs/reacher_warmup/sweep_test_data5151.json",),
        _SEEDS_5151,
        ("warmup", "sigma003", "gain-floor", "broadcast-decoder", "damped-reacher", "budget"),
        "only the NVAE converges",
        "docs/reliability.md",
        _sweep_control,
    ),
    Row(
        "Fig. 2 latent",
        "fetch",
        tuple(f"docs/fetch_rev3/row_test_data7676_seed{s}.json" for s in (560, 561, 562)),
        "test data 7676, seeds 560-562, goals 9696",
        ("fetch-torso", "fetch-roll-spring", "fetch-action", "budget"),
        "only the NVAE correlates",
        "docs/reliability.md",
        _sweep_latent,
    ),
    Row(
        "Fig. 4 P / PID",
        "fetch",
        tuple(f"docs/fetch_rev3/row_test_data7676_seed{s}.json" for s in (560, 561, 562)),
        "test data 7676, seeds 560-562, goals 9696",
        ("fetch-torso", "fetch-roll-spring", "fetch-action", "budget"),
        "only the NVAE converges (no criterion stated)",
        "docs/reliability.md",
        _sweep_control,
    ),
    Row(
        "Table 1",
        "reacher",
        ("docs/imitation/untuned_seed51/imitation.json", "docs/imitation/untuned_seed52/imitation.json"),
        "validation runs 51, 52 (data 5151; they chose the FSM's transit rule), test demonstrations and rollouts",
        ("warmup", "sigma003", "gain-floor", "broadcast-decoder", "damped-reacher", "budget"),
        "3.0 / 2.17; LSTM 0.81 / 0.27",
        "docs/imitation.md",
        _table1,
    ),
    Row(
        "Fig. 5 goals",
        "reacher",
        ("docs/imitation/imitation.json",),
        "validation run runs/demo_reacher (seed 0)",
        ("damped-reacher", "budget"),
        "goals at the balls",
        "docs/imitation.md",
        _goals,
    ),
    Row(
        "Fig. 6 segmentation, our fit",
        "PR2 stand-in (Fetch)",
        tuple(f"docs/recorded/standin_test_seed{s}_rev3.json" for s in (7, 8, 9)),
        "test seeds 7-9",
        ("action-chart", "fetch-torso", "fetch-roll-spring"),
        "6 goals, segmentation",
        "docs/recorded.md",
        _standin("ours"),
    ),
    Row(
        "Fig. 6 segmentation, the paper's fit",
        "PR2 stand-in (Fetch)",
        tuple(f"docs/recorded/standin_test_seed{s}_rev3.json" for s in (7, 8, 9)),
        "test seeds 7-9",
        ("fetch-torso", "fetch-roll-spring"),
        "6 goals, segmentation",
        "docs/recorded.md",
        _standin("paper"),
    ),
    Row(
        "Fig. 7 DMP, the paper's action",
        "fetch",
        tuple(f"docs/dmp/fetch_rev3_test/latent_raw_seed{s}.json" for s in (560, 562)),
        "test runs 560, 562 (data 7676)",
        ("fetch-torso", "fetch-roll-spring", "fetch-action"),
        "follows the path",
        "docs/dmp.md",
        _dmp,
    ),
    Row(
        "Fig. 7 DMP, the model's action",
        "fetch",
        tuple(f"docs/dmp/fetch_rev3_test/latent_model_seed{s}.json" for s in (560, 562)),
        "test runs 560, 562 (data 7676)",
        ("dmp-model-action", "fetch-torso", "fetch-roll-spring", "fetch-action"),
        "follows the path",
        "docs/dmp.md",
        _dmp,
    ),
)


def _link(path: str) -> str:
    return f"[{Path(path).name}]({path})"


def render(root: Path = ROOT, rows=ROWS) -> str:
    """The table's markdown (between :data:`BEGIN` and :data:`END`) from the result files under ``root``."""
    lines = [
        BEGIN,
        "| item | environment | seeds (role) | our figure | paper | verdict | depends on | evidence |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        figure, verdict = row.read([root / f for f in row.files])
        depends = ", ".join(f"`{d}`" for d in row.depends_on)
        evidence = ", ".join(_link(f) for f in dict.fromkeys((row.doc, *row.files)))
        lines.append(
            f"| {row.item} | {row.env} | {row.seeds} | {figure} | {row.paper} | {verdict} | {depends} | {evidence} |"
        )
    lines.append(END)
    return "\n".join(lines) + "\n"


def splice(readme: str, table: str) -> str:
    """``readme`` with the text from :data:`BEGIN` to :data:`END` replaced by ``table``."""
    if BEGIN not in readme or END not in readme:
        raise ValueError(f"the README has no results table between {BEGIN!r} and {END!r}")
    head, rest = readme.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + table.rstrip("\n") + tail


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m newtonian_vae.reproduce.table", description=__doc__.splitlines()[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, metavar="README", help="write the table into this README")
    group.add_argument("--check", type=Path, metavar="README", help="exit 1 if this README's table differs")
    args = ap.parse_args(argv)
    path = args.write or args.check
    text = path.read_text()
    new = splice(text, render())
    if args.check:
        if new != text:
            print(f"{path}: the results table differs from the result files; run with --write", file=sys.stderr)
            return 1
        return 0
    path.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
