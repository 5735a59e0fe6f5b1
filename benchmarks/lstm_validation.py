"""The LSTM baseline's validation study (Table 1): its training budget chosen on validation
demonstrations, as switching-P's settings were, before it is compared on the test ones.

Every combination of the grid's LSTM settings (full-batch Adam steps, learning rate, noise injected
into the normalised latent inputs) is fitted on the first 1 and the first 10 demonstrations of DEMOS
and scored clean and noisy on the same rollout starts (``nvae imitate --methods lstm --no-ceiling``
through the library); a setting's score is the mean of its four cells, and the best is reported::

    python benchmarks/lstm_validation.py RUN DEMOS --out DIR --json PATH [--rollouts 30] [--jobs 2]

RUN and DEMOS must be validation ones (here: NewtonianVAE data 31 / seed 32, demonstrations of seed
100, rollouts of seed 0); the chosen setting is then run on the test demonstrations with
``nvae imitate ... --lstm-iterations N --lstm-lr LR --lstm-input-noise S``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from newtonian_vae.data.episodes import load
from newtonian_vae.imitation.lstm import LSTMConfig
from newtonian_vae.imitation.table import ImitateConfig, run_imitation
from newtonian_vae.io import write_json
from newtonian_vae.provenance import code_version

GRID = {"iterations": (500, 2000, 6000), "lr": (1e-3, 3e-3), "input_noise": (0.0, 0.1)}


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(","))


def score_setting(run: Path, demos_dir: Path, out: Path, setting: dict, counts, rollouts: int, seed: int) -> dict:
    """Fit the LSTM with ``setting`` on each of ``counts`` demonstrations and score it clean and noisy."""
    episodes = load(demos_dir)
    demos = episodes.subset(np.flatnonzero(episodes.demonstration))
    cfg = ImitateConfig(demos=list(counts), methods=["lstm"], rollouts=rollouts, seed=seed, ceiling=False)
    cfg = replace(cfg, lstm=replace(LSTMConfig(), **setting))
    name = "_".join(f"{k}{v:g}" for k, v in setting.items())
    result = run_imitation(run, demos, cfg, out / name, progress=False, log=lambda *_: None)
    cells = [
        {"demos": r["demos"], "regime": "noisy" if r["noise"] > 0 else "clean", "mean": r["mean"], "ci95": r["ci95"]}
        for r in result["rows"]
    ]
    fits = {k: v for k, v in result["fits"].items() if k.startswith("lstm")}
    return {"setting": setting, "cells": cells, "score": float(np.mean([c["mean"] for c in cells])), "fits": fits}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a trained reacher run (a validation one)")
    p.add_argument("demos", type=Path, help="validation demonstrations ('nvae collect reacher --demos 10 --seed 100')")
    p.add_argument("--counts", default="1,10", help="demonstration counts to fit on")
    p.add_argument("--rollouts", type=int, default=30, help="rollouts per cell")
    p.add_argument("--seed", type=int, default=0, help="seed of the rollout starts and noise (validation: 0)")
    p.add_argument("--iterations", default=",".join(map(str, GRID["iterations"])), help="Adam steps to try")
    p.add_argument("--lr", default=",".join(map(str, GRID["lr"])), help="learning rates to try")
    p.add_argument("--input-noise", default=",".join(map(str, GRID["input_noise"])), help="input noise stds to try")
    p.add_argument("--out", type=Path, required=True, help="working directory")
    p.add_argument("--json", type=Path, required=True, help="where to write the study")
    p.add_argument("--jobs", type=int, default=1, help="settings scored at a time, one thread each")
    a = p.parse_args(argv)
    version = code_version()  # the code that runs, taken before a long study lets HEAD move
    counts = [int(c) for c in a.counts.split(",")]
    grid = {
        "iterations": [int(v) for v in _floats(a.iterations)],
        "lr": _floats(a.lr),
        "input_noise": _floats(a.input_noise),
    }
    settings = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    a.out.mkdir(parents=True, exist_ok=True)
    calls = [(a.run, a.demos, a.out, s, counts, a.rollouts, a.seed) for s in settings]
    if a.jobs == 1:
        studies = [score_setting(*c) for c in calls]
    else:
        with ProcessPoolExecutor(a.jobs) as pool:
            studies = list(pool.map(score_setting, *zip(*calls, strict=True)))
    for st in studies:
        cells = " ".join(f"{c['demos']}{c['regime'][0]} {c['mean']:.2f}" for c in st["cells"])
        print(f"{st['setting']}: score {st['score']:.2f} ({cells})")
    best = max(studies, key=lambda st: st["score"])
    default = next((st for st in studies if st["setting"] == {k: getattr(LSTMConfig(), k) for k in grid}), None)
    report = {
        "command": "python benchmarks/lstm_validation.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "run": str(a.run),
        "demos": str(a.demos),
        "counts": counts,
        "rollouts": a.rollouts,
        "seed": a.seed,
        "grid": grid,
        "studies": studies,
        "best": best["setting"],
        "best_score": best["score"],
        "default_score": default["score"] if default else None,
        "code_version": version,
    }
    write_json(a.json, report)
    print(f"best {best['setting']}: {best['score']:.2f}" + (f" (default: {default['score']:.2f})" if default else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
