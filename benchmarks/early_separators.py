"""The early separators of a reacher run (issue 32), read from the ``metrics.jsonl`` of runs.

    python benchmarks/early_separators.py RUN [RUN ...] [--epochs 1,3,5] [--markdown]

Per run and epoch: the latent's spread per axis, the decoder's use of its latent (``recon_gain``,
nats per frame), the largest ``-B``, ``C``, the action responses, the matched axes' correlation
with the joint angles, the folded share and the posterior std. Screening runs are
``nvae train DATA --out RUN --seed S --epochs 5 --restarts 0 --no-reflect-flipped [FLAGS]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def rows(run: Path, epochs: set[int] | None) -> list[dict]:
    out = []
    if not (run / "metrics.jsonl").exists():
        return out
    for line in (run / "metrics.jsonl").read_text().splitlines():
        if not line.strip():
            continue
        r = json.loads(line)
        if epochs and r["epoch"] not in epochs:
            continue
        d = sum(1 for k in r if k.startswith("spread_"))
        out.append(
            {
                "run": run.name,
                "epoch": r["epoch"],
                "spread": [r[f"spread_{i}"] for i in range(d)],
                "recon_gain": r.get("recon_gain"),
                "max_neg_B": max(-r[f"B_{i}"] for i in range(d)),
                "C": [r[f"C_{i}"] for i in range(d)],
                "response": [r.get(f"response_{i}") for i in range(d)],
                "corr": [r.get(f"corr_{i}") for i in range(d)],
                "folded": r.get("folded"),
                "posterior_std": r.get("posterior_std"),
            }
        )
    return out


def _f(values, fmt):
    return " / ".join("n/a" if v is None else fmt.format(v) for v in values)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--epochs", default="", help="comma-separated epochs to show (default: all)")
    p.add_argument("--markdown", action="store_true")
    a = p.parse_args(argv)
    epochs = {int(e) for e in a.epochs.split(",") if e.strip()} or None
    table = [r for run in a.runs for r in rows(run, epochs)]
    head = ["run", "epoch", "spread", "recon gain", "largest -B", "C", "response", "theta corr", "folded", "std"]
    if a.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
    for r in table:
        cells = [
            r["run"],
            str(r["epoch"]),
            _f(r["spread"], "{:.3g}"),
            f"{r['recon_gain']:.1f}",
            f"{r['max_neg_B']:.2f}",
            _f(r["C"], "{:.3g}"),
            _f(r["response"], "{:+.3f}"),
            _f(r["corr"], "{:+.2f}"),
            "n/a" if r["folded"] is None else f"{r['folded']:.2f}",
            f"{r['posterior_std']:.2g}",
        ]
        print(("| " + " | ".join(cells) + " |") if a.markdown else "  ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
