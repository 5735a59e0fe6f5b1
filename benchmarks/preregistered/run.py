"""Run one part of the pre-registered contrast (``contrast.json`` beside this file), reading every seed
and setting from that file: ``python benchmarks/preregistered/run.py point_mass --out DIR`` (an
environment's four-model contrast, ``nvae compare``'s report in ``DIR/ENV``) or ``... ablation --row
no-warmup --out DIR`` (one leave-one-out row, ``nvae sweep``'s table in ``DIR/ablation/ROW``). Every run
resumes from its checkpoint when the same command is given again; the reports carry the code version."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from newtonian_vae.compare import run_compare
from newtonian_vae.errors import UserError
from newtonian_vae.io import write_json
from newtonian_vae.provenance import stamped
from newtonian_vae.reproduce.verdicts import FIG2_BAR, FIG4_BAR, min_corr, pid_success, report_verdict
from newtonian_vae.settings import parse_overrides
from newtonian_vae.sweep import run_sweep

REGISTRATION = Path(__file__).with_name("contrast.json")


def registration() -> dict:
    """The registered file, checked to state the rules :mod:`newtonian_vae.reproduce.verdicts` applies
    (a change of either is refused, so the verdicts stay the registered ones)."""
    reg = json.loads(REGISTRATION.read_text())
    for name, bar in (("fig2", FIG2_BAR), ("fig4", FIG4_BAR)):
        rule = reg["verdict"][name]
        if (rule["bar"], rule["margin"]) != bar:
            raise UserError(
                f"{REGISTRATION}: verdict.{name} registers {rule['bar']} / {rule['margin']}, the code {bar}"
            )
    return reg


def verdicts(report) -> dict:
    """Figs. 2 and 4 of one environment by the registered rule: the NewtonianVAE's mean against the
    best baseline's (min |corr| and PID success over the training seeds)."""
    out = {}
    for name, bar, metric in (("fig2", FIG2_BAR, min_corr), ("fig4", FIG4_BAR, pid_success)):
        verdict, own, baselines = report_verdict(report, metric, *bar)
        out[name] = {"newtonian": own, "baselines": baselines, "verdict": verdict}
    return out


def run_part(part: str, out: Path, row: str | None = None, models=None, jobs: int = 1, log=print):
    """The contrast of environment ``part`` (or, with ``part == "ablation"``, the leave-one-out ``row``)."""
    reg = registration()
    if part == "ablation":
        a = reg["ablation"]
        if row not in a["rows"]:
            raise UserError(f"--row {row!r}: the registered rows are {', '.join(a['rows'])}")
        spec = a["rows"][row]
        overrides = parse_overrides([*spec["set"], f"train.epochs={a['epochs']}"])
        return run_sweep(
            spec["env"],
            a["seeds"],
            out / "ablation" / row,
            overrides=overrides,
            first_seed=a["first_seed"],
            data_seed=a["data_seed"],
            control_seed=a["control_seed"],
            eval_seed=a["eval_seed"],
            goals_role="test",
            model=spec["model"],
            jobs=jobs,
            log=log,
        )
    if part not in reg["contrast"]:
        raise UserError(f"{part!r}: the registered parts are {', '.join(reg['contrast'])} and ablation")
    c = reg["contrast"][part]
    wanted = models or c["models"]
    if set(wanted) - set(c["models"]):
        raise UserError(f"--models: {part} registers {', '.join(c['models'])}")
    report = run_compare(
        part,
        out / part,
        c["preset"],
        c["seed"],
        wanted,
        seeds=c["seeds"],
        control_seed=c["control_seed"],
        eval_seed=c["eval_seed"],
        goals_role="test",
        jobs=jobs,
        log=log,
    )
    write_json(out / part / "verdict.json", stamped({"part": part, "models": list(wanted), **verdicts(report)}))
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("part", help="point_mass, reacher, fetch or ablation")
    ap.add_argument("--out", type=Path, required=True, help="results folder")
    ap.add_argument("--row", help="the ablation's row")
    ap.add_argument("--models", nargs="+", help="a subset of the part's registered models (cheapest first)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time, one thread each")
    args = ap.parse_args(argv)
    try:
        run_part(args.part, args.out, args.row, args.models, args.jobs)
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
