"""Fixed-seed training curves with and without a setting: the check for a change that is not
bit-identical (another summation order) but should give the same run to float rounding.

Trains the small runs of ``benchmarks/identical.py`` twice through the CLI, as they are and with
more ``nvae train`` flags, and prints, per run, the largest relative difference of every metric over the
epochs, ``|a - b| / max(|a|, |b|)``, and the absolute one (for readings that are small differences of
large terms, such as ``recon_gain``), and whether the runs made the same decisions (epochs,
restarts, mirrored axes, the selected start)::

    OMP_NUM_THREADS=1 python benchmarks/same_curves.py --out /tmp/curves -- --channels-last

Writes the table as JSON with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from identical import _CLOCK, RUNS  # noqa: E402

from newtonian_vae.cli import main as nvae  # noqa: E402


def rows(run: Path) -> list[dict]:
    return [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines() if x.strip()]


def _without_floats(value):
    """``value`` with every float left out: what was decided, not the readings behind it."""
    if isinstance(value, dict):
        return {k: _without_floats(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_without_floats(v) for v in value]
    return None if isinstance(value, float) else value


def decisions(run: Path) -> dict:
    """The run's epochs, restarts (seeds, epochs, reasons), mirrored axes and starts (the selected one)."""
    ckpt = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)
    out = _without_floats({k: ckpt.get(k) for k in ("epoch", "restarts", "reflected", "starts")})
    for r in out["restarts"] or []:  # the reasons quote the readings
        r["reasons"] = [reason.split(" (")[0] for reason in r.get("reasons", [])]
    return out


def differences(a: list[dict], b: list[dict]) -> tuple[dict[str, float], dict[str, float]]:
    """Largest relative and absolute difference of each numeric metric over the epochs both runs logged."""
    rel: dict[str, float] = {}
    absolute: dict[str, float] = {}
    for ra, rb in zip(a, b, strict=False):  # a run that stopped early: its epochs
        for k, va in ra.items():
            vb = rb.get(k)
            if k in _CLOCK or not isinstance(va, (int, float)) or not isinstance(vb, (int, float)):
                continue
            scale = max(abs(va), abs(vb))
            rel[k] = max(rel.get(k, 0.0), abs(va - vb) / scale if scale > 0 else 0.0)
            absolute[k] = max(absolute.get(k, 0.0), abs(va - vb))
    return rel, absolute


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    p.add_argument("--out", type=Path, required=True, help="folder for the runs (reused when it holds them)")
    p.add_argument("flags", nargs="+", help="the nvae train flags of the second run of each (after --)")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--only", nargs="*", choices=sorted(RUNS), help="these runs only")
    p.add_argument("--json", type=Path, help="write the differences here")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    report = {"flags": a.flags, "seed": a.seed, "runs": {}}
    for name, (env, collect, train) in RUNS.items():
        if a.only and name not in a.only:
            continue
        data = a.out / name / "data"
        if not (data / "episodes.npz").exists():
            assert nvae(["collect", env, *collect, "--seed", str(a.seed), "--out", str(data)]) == 0, name
        runs = {"default": a.out / name / "run", "flags": a.out / name / "run_flags"}
        for kind, run in runs.items():
            if not run.exists():
                extra = a.flags if kind == "flags" else []
                argv_ = ["train", str(data), "--out", str(run), *train, *extra, "--seed", str(a.seed), "--no-progress"]
                assert nvae(argv_) == 0, (name, kind)
        ra, rb = rows(runs["default"]), rows(runs["flags"])
        diff, absolute = differences(ra, rb)
        worst = max(diff, key=diff.get)
        same = decisions(runs["default"]) == decisions(runs["flags"]) and len(ra) == len(rb)
        report["runs"][name] = {"epochs": len(ra), "same_decisions": same}
        report["runs"][name] |= {"max_rel_diff": diff, "max_abs_diff": absolute}
        print(
            f"{name}: {len(ra)} epochs, same decisions: {same}; largest relative difference {diff[worst]:.2e} ({worst})"
        )
        for k in ("loss", "recon", "kl", "recon_gain"):
            print(f"  {k}: relative {diff.get(k, float('nan')):.2e}, absolute {absolute.get(k, float('nan')):.2e}")
    if a.json:
        a.json.write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
