"""Ablation of the point-mass defaults: one sweep of K training seeds per setting.

    python benchmarks/ablation.py --seeds 3 [--only NAME ...] [--jobs 2]

Each setting is ``nvae sweep point_mass`` with ``--set`` overrides; results go to
``runs/ablation/NAME/`` and the table to ``docs/ablation.md``. A setting whose sweep already
finished is read back, not re-run, so the report can be rebuilt or extended cheaply.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name -> (overrides, what it tests). ``default`` is the shipped configuration.
SETTINGS = {
    "default": (
        {},
        "shipped defaults: mean-image input, broadcast decoder, KL held 3 epochs, ramped to 6, dt^2 C = 1 at init",
    ),
    "default_init": ({"newtonian.action_gain_init": "0"}, "PyTorch's default init of f (C about 1 at the start)"),
    "default_init_kl_from_start": (
        {"newtonian.action_gain_init": "0", "train.kl_start": "0", "train.kl_end": "3"},
        "default init, KL ramped from the first epoch",
    ),
    "raw_pixels": ({"newtonian.input_norm": "none"}, "the paper's raw pixel input (no mean-image normalisation)"),
    "deconv_decoder": ({"newtonian.decoder": "deconv"}, "World-Models-style deconvolution decoder"),
    "horizon_1": ({"newtonian.horizon": "1"}, "1-step prediction in the ELBO (eq. nvae_elbo) instead of 2"),
    "unit_prior_kl": ({"newtonian.standard_normal_kl": "1.0"}, "adds KL(q(x|I) || N(0,1)), weight 1"),
}


#: Measurements that are not a finished sweep, kept with the report.
NOTES = """Not in the table: with the default init and the KL ramped from the first epoch, seed 4 was
stopped at epoch 6 with its axis-0 C decayed from 0.87 to 0.20 (the failure signature), so
that setting fixed one of the two failing seeds of `default_init`, not both. Settings defined
above but without a row have not been run yet.
"""


def run_setting(name: str, seeds: int, threads: int) -> dict:
    out = ROOT / "runs" / "ablation" / name
    result = out / "sweep.json"
    if result.exists():
        data = json.loads(result.read_text())
        if data["seeds"] >= seeds:
            return data
    cmd = [
        sys.executable,
        "-m",
        "newtonian_vae.cli",
        "sweep",
        "point_mass",
        "--seed-count",
        str(seeds),
        "--out",
        str(out),
    ]
    for key, value in SETTINGS[name][0].items():
        cmd += ["--set", f"{key}={value}"]
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    log = out.parent / f"{name}.log"
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as f:
        subprocess.run(cmd, check=True, stdout=f, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
    return json.loads(result.read_text())


def report(results: dict[str, dict], seeds: int) -> str:
    lines = [
        "# Ablation of the point-mass defaults",
        "",
        f"Regenerate with `python benchmarks/ablation.py --seeds {seeds}` (runs in `runs/ablation/`;",
        "`--report-only` rebuilds this table from the finished sweeps). Each row is `nvae sweep point_mass`",
        "(default preset: 200 random episodes x 100 steps, 16 epochs) with the setting's overrides, on the",
        "same data, held-out set and control episodes; the seeds column lists the training seeds run.",
        "Success: final true distance < 0.03 m after 50 steps, 50 episodes per seed. Training times",
        "depend on what else shared the 2 cores (see `docs/reliability.md`).",
        "",
        "| setting | what it tests | seeds | min abs corr per seed | P success per seed | PID success per seed "
        "| PID mean final distance (m) | train s (mean) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, res in results.items():
        runs = res["runs"]
        corr = ", ".join(f"{r['min_abs_correlation']:.3f}" for r in runs)
        p = ", ".join(f"{100 * r['success']['P']:.0f}%" for r in runs)
        pid = ", ".join(f"{100 * r['success']['PID']:.0f}%" for r in runs)
        dist = ", ".join(f"{r['mean_final_distance']['PID']:.3f}" for r in runs)
        secs = sum(r["train_seconds"] for r in runs) / len(runs)
        seeds_run = ", ".join(str(r["seed"]) for r in runs)
        lines.append(f"| `{name}` | {SETTINGS[name][1]} | {seeds_run} | {corr} | {p} | {pid} | {dist} | {secs:.0f} |")
    lines += ["", NOTES]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--only", nargs="*", choices=list(SETTINGS), help="settings to run (default: all)")
    ap.add_argument("--jobs", type=int, default=1, help="settings trained at once (1 thread each when > 1)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "ablation.md")
    ap.add_argument("--report-only", action="store_true", help="rebuild the report from finished sweeps only")
    args = ap.parse_args()
    names = [] if args.report_only else (args.only or list(SETTINGS))
    threads = 2 if args.jobs == 1 else 1
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        done = dict(zip(names, pool.map(lambda n: run_setting(n, args.seeds, threads), names), strict=True))
    # Include every finished setting in the report, in SETTINGS order.
    for name in SETTINGS:
        path = ROOT / "runs" / "ablation" / name / "sweep.json"
        if name not in done and path.exists():
            done[name] = json.loads(path.read_text())
    ordered = {n: done[n] for n in SETTINGS if n in done}
    args.out.write_text(report(ordered, args.seeds))
    print(args.out.read_text())


if __name__ == "__main__":
    main()
