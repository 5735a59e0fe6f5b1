"""Table 1's one-demonstration row over several single demonstrations: how much the score depends on
which demonstration the switching P-controller is fitted to.

For each demonstration seed, one scripted demonstration is collected (``nvae collect reacher
--demos 1 --seed S``) and ``nvae imitate RUN DEMOS --demo-counts 1 --methods switching-p`` fits and scores
it (clean and noisy rollouts from the same test starts); the report gives every seed's score and
their mean, sample sd, min and max::

    python benchmarks/single_demo_spread.py RUN --seeds 2026-2035 --out runs/spread --json PATH [--jobs 2]

``--no-ordered-start`` fits the mixture from its k-means++ starts alone (``nvae imitate
--no-ordered-start``), as before the start from the time order was added.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from newtonian_vae.io import write_json
from newtonian_vae.protocol import TEST_ROLLOUT_SEED
from newtonian_vae.provenance import code_version


def _seeds(text: str) -> list[int]:
    lo, sep, hi = text.partition("-")
    return list(range(int(lo), int(hi) + 1)) if sep else [int(s) for s in text.split(",")]


#: The CLI of the interpreter running this script (not whichever ``nvae`` is first on PATH).
NVAE = (sys.executable, "-m", "newtonian_vae.cli")


def one(run: Path, out: Path, seed: int, rollouts: int, extra: tuple[str, ...] = ()) -> dict:
    demos, table = out / f"demos_{seed}", out / f"imitate_{seed}"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    if not (demos / "episodes.npz").exists():
        cmd = [*NVAE, "collect", "reacher", "--demos", "1", "--steps", "100", "--seed", str(seed), "--out", str(demos)]
        subprocess.run([*cmd, "--no-progress"], check=True, env=env, capture_output=True)
    result_path = table / "result.json"
    if not result_path.exists():
        cmd = [
            *NVAE,
            "imitate",
            str(run),
            str(demos),
            "--demo-counts",
            "1",
            "--methods",
            "switching-p",
            "--rollouts",
            str(rollouts),
            "--seed",
            str(TEST_ROLLOUT_SEED),
            "--out",
            str(table),
            "--json",
            str(result_path),
            "--no-ceiling",
            *extra,
        ]
        subprocess.run([*cmd, "--no-progress"], check=True, env=env, capture_output=True)
    rows = json.loads(result_path.read_text())["rows"]
    score = {("noisy" if r["noise"] > 0 else "clean"): r["mean"] for r in rows if r["method"] == "switching-p"}
    return {"demo_seed": seed, **score}


def _stats(values) -> dict:
    v = np.asarray(values, float)
    return {
        "mean": float(v.mean()),
        "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
        "min": float(v.min()),
        "max": float(v.max()),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    p.add_argument("run", type=Path, help="a trained reacher run")
    p.add_argument("--seeds", default="2026-2035", help="demonstration seeds: A-B or A,B,C (default: 2026-2035)")
    p.add_argument("--rollouts", type=int, default=100, help="rollouts per regime (default: 100)")
    p.add_argument("--out", type=Path, required=True, help="working folder (finished seeds are reused)")
    p.add_argument("--json", type=Path, required=True, help="where to write the report")
    p.add_argument("--jobs", type=int, default=1, help="seeds at a time, one thread each")
    p.add_argument("--no-ordered-start", action="store_true", help="k-means++ starts only (nvae imitate's flag)")
    a = p.parse_args(argv)
    if not (a.run / "checkpoint.pt").is_file():
        p.error(f"{a.run}: not a trained run (no checkpoint.pt)")
    seeds = _seeds(a.seeds)
    extra = ("--no-ordered-start",) if a.no_ordered_start else ()
    with ThreadPoolExecutor(max(1, a.jobs)) as pool:
        per_seed = list(pool.map(lambda s: one(a.run, a.out, s, a.rollouts, extra), seeds))
    for r in per_seed:
        print(
            f"demonstration seed {r['demo_seed']}: clean {r.get('clean', float('nan')):.2f}, "
            f"noisy {r.get('noisy', float('nan')):.2f}"
        )
    report = {
        "run": str(a.run),
        "rollouts": a.rollouts,
        "rollout_seed": TEST_ROLLOUT_SEED,
        "ordered_start": not a.no_ordered_start,
        "per_seed": per_seed,
        **{regime: _stats([r[regime] for r in per_seed if regime in r]) for regime in ("clean", "noisy")},
        "code_version": code_version(),
        "command": f"python benchmarks/single_demo_spread.py {a.run} --seeds {a.seeds} --rollouts {a.rollouts} "
        f"--out {a.out} --json {a.json} --jobs {a.jobs}" + (" --no-ordered-start" if a.no_ordered_start else ""),
    }
    write_json(a.json, report)
    print(json.dumps({k: report[k] for k in ("clean", "noisy")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
