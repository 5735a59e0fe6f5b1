"""The experiments: ``nvae demo``, ``nvae compare``, ``nvae sweep`` and ``nvae reproduce``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..configs import ALL_MODELS, MODELS
from ..envs import names
from ..errors import UserError
from ..io import write_result
from ..protocol import EVAL_SEED, GOALS_ROLES, SWEEP_DATA_SEED, VALIDATION_CONTROL_SEED
from ..provenance import stamped
from ..settings import parse_overrides
from .common import (
    add_jobs,
    add_launcher,
    add_seed,
    check_device,
    check_seeds,
    command,
    launcher_argv,
    launcher_of,
    positive_int,
    renamed,
)


def add_demo(sub) -> None:
    d = command(sub, "demo")
    d.add_argument("env", help=f"environment: {', '.join(names())}")
    d.add_argument("--out", type=Path, default=None, help="demo directory (default: runs/demo_ENV)")
    d.add_argument("--preset", default="default", help="default or tiny (seconds-long, for tests)")
    d.add_argument("--epochs", type=positive_int, default=None, help="training epochs in place of the preset's")
    d.add_argument(
        "--measure-every",
        type=positive_int,
        default=5,
        help="take the per-epoch readings every this many epochs and where they decide (the same weights as 1: "
        "nvae train --measure-every)",
    )
    d.add_argument("--json", type=Path, help="write the summary here")
    d.add_argument("--device", default="cpu", help="cpu or cuda")
    add_seed(d)
    d.set_defaults(handler=demo)


def demo(args: argparse.Namespace) -> int:
    from ..demo import run_demo

    device = check_device(args.device)
    summary = run_demo(
        args.env, args.out, args.preset, args.seed, device, epochs=args.epochs, measure_every=args.measure_every
    )
    if args.json:
        write_result(args.json, args.command, stamped(summary))
    return 0


def add_goals_role(parser) -> None:
    parser.add_argument(
        "--goals-role",
        choices=GOALS_ROLES,
        default=None,
        help="what the report calls the control goals: validation (settings were chosen on them) or test (none "
        "was); unset: the recorded role of --control-seed, else none",
    )


def add_compare(sub) -> None:
    m = command(sub, "compare")
    m.add_argument("env", help=f"environment: {', '.join(names())}")
    m.add_argument("--out", type=Path, default=None, help="report directory (default: runs/compare_ENV)")
    m.add_argument("--preset", default="default", help="default or tiny")
    m.add_argument("--epochs", type=positive_int, default=None, help="training epochs in place of the preset's")
    m.add_argument(
        "--train-episodes",
        dest="episodes",
        type=positive_int,
        default=None,
        help="random training episodes in place of the preset's (the paper: 1000)",
    )
    renamed(m, "--episodes", "--train-episodes")
    m.add_argument("--models", nargs="+", default=list(MODELS), choices=ALL_MODELS, help="models to compare")
    m.add_argument(
        "--seed-count",
        dest="seeds",
        type=positive_int,
        default=1,
        help="training seeds per model: --seed, --seed + 1, ...",
    )
    renamed(m, "--seeds", "--seed-count")
    add_seed(
        m,
        VALIDATION_CONTROL_SEED,
        "--control-seed",
        f"seed of the control goals; {VALIDATION_CONTROL_SEED} is the validation seed the settings were chosen on",
    )
    add_seed(m, EVAL_SEED, "--eval-seed", "seed of the held-out rollouts the latent is scored on")
    add_goals_role(m)
    m.add_argument("--json", type=Path, help="also write the report's data here")
    m.add_argument("--device", default="cpu", help="cpu or cuda")
    add_jobs(m)
    add_launcher(m)
    add_seed(m)
    m.set_defaults(handler=compare)


def compare(args: argparse.Namespace) -> int:
    from ..compare import run_compare

    check_seeds("--seed", args.seed, args.seeds)
    launcher = launcher_of(args)
    out = Path(args.out or f"runs/compare_{args.env}")
    result = run_compare(
        args.env,
        out,
        args.preset,
        args.seed,
        args.models,
        check_device(args.device, here=args.launcher != "slurm"),
        seeds=args.seeds,
        control_seed=args.control_seed,
        epochs=args.epochs,
        episodes=args.episodes,
        jobs=args.jobs,
        eval_seed=args.eval_seed,
        goals_role=args.goals_role,
        launcher=launcher,
    )
    print((out / "report.md").read_text())
    if args.json:
        result.write(args.json, args.command)
    return 0


def add_sweep(sub) -> None:
    w = command(sub, "sweep")
    w.add_argument("env", help=f"environment: {', '.join(names())}")
    w.add_argument(
        "--seed-count", dest="seeds", type=positive_int, default=5, help="training seeds: --seed, --seed + 1, ..."
    )
    add_seed(w, 0, "--seed", "first training seed")
    renamed(w, "--seeds", "--seed-count")
    renamed(w, "--first-seed", "--seed")
    add_seed(w, SWEEP_DATA_SEED, "--data-seed", "seed of the shared training data")
    add_seed(w, VALIDATION_CONTROL_SEED, "--control-seed", "seed of the control starts and goals")
    add_goals_role(w)
    w.add_argument("--out", type=Path, default=None, help="sweep directory (default: runs/sweep_ENV)")
    w.add_argument("--preset", default="default", help="default or tiny")
    w.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.NAME=VALUE",
        help="override a setting for every seed, e.g. newtonian.decoder=deconv or train.kl_start=0",
    )
    w.add_argument(
        "--model",
        default="newtonian",
        choices=ALL_MODELS,
        help="the model every seed trains (fixed-newtonian: A = 0, B = 0, constant C)",
    )
    add_seed(w, EVAL_SEED, "--eval-seed", "seed of the held-out rollouts the latent is scored on")
    w.add_argument("--json", type=Path, help="also write the table's data here")
    w.add_argument("--device", default="cpu", help="cpu or cuda")
    add_jobs(w)
    add_launcher(w)
    w.set_defaults(handler=sweep)


def sweep(args: argparse.Namespace) -> int:
    from ..sweep import run_sweep

    check_seeds("--seed", args.seed, args.seeds)
    launcher = launcher_of(args)
    overrides = parse_overrides(args.set)
    out = Path(args.out or f"runs/sweep_{args.env}")
    result = run_sweep(
        args.env,
        args.seeds,
        out,
        args.preset,
        overrides,
        check_device(args.device, here=args.launcher != "slurm"),
        args.seed,
        data_seed=args.data_seed,
        control_seed=args.control_seed,
        model=args.model,
        jobs=args.jobs,
        eval_seed=args.eval_seed,
        goals_role=args.goals_role,
        launcher=launcher,
    )
    print((out / "sweep.md").read_text())
    if args.json:
        write_result(args.json, args.command, stamped(result))
    return 0


def add_reproduce(sub) -> None:
    r = command(sub, "reproduce")
    r.add_argument(
        "--budget",
        default="quick",
        choices=["quick", "full", "tiny"],
        help="quick: about 2 hours on a 2-core CPU (docs/reproduce.md); full: every model on every environment at the "
        "demo budgets (many hours); tiny: seconds, for tests",
    )
    r.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="report directory")
    r.add_argument(
        "--report-only", action="store_true", help="write the report from the steps finished so far, run none"
    )
    r.add_argument("--jobs", type=positive_int, default=1, help="runs at a time in each nvae compare step (its --jobs)")
    r.add_argument(
        "--reuse-stale",
        action="store_true",
        help="reuse a step finished by other code (the report marks it stale), not rerun it",
    )
    add_launcher(r)
    add_seed(r)
    r.set_defaults(handler=reproduce)


def reproduce(args: argparse.Namespace) -> int:
    from ..reproduce import run_reproduce

    launcher_of(args)  # the nvae compare steps take these flags: refused now, not in a step
    report = run_reproduce(
        args.out,
        args.budget,
        args.seed,
        report_only=args.report_only,
        jobs=args.jobs,
        reuse_stale=args.reuse_stale,
        launcher=launcher_argv(args),
    )
    failed = [name for name, r in report["steps"].items() if r["status"] == "failed"]
    if failed:
        raise UserError(
            f"steps failed: {', '.join(failed)} (logs in {args.out / 'logs'}); the report says what is missing"
        )
    return 0
