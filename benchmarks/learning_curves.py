"""Where a run's latent saturates: from each run's ``metrics.jsonl`` (one row per epoch), the first
epoch from which the smallest per-axis |correlation| with the true position (``corr_i``, measured on
training frames each epoch) stays at or above each threshold, and the share of the run's training
seconds spent by then. A budget cut read off these curves is a recipe change: it is to be confirmed on
held-out frames and control, on validation seeds and then on untuned ones (issue 54).

    python benchmarks/learning_curves.py docs/reacher_warmup/metrics_*.jsonl --json PATH
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

THRESHOLDS = (0.95, 0.97, 0.99)


def curve(path: Path) -> list[tuple[int, float, float]]:
    """``(epoch, min |corr_i|, seconds)`` per row of the run's last attempt (a restart starts a new one)."""
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    last = max((r.get("attempt", 0) for r in rows), default=0)
    rows = [r for r in rows if r.get("attempt", 0) == last]
    out = []
    for r in rows:
        corr = [abs(v) for k, v in r.items() if k.startswith("corr_")]
        out.append((int(r["epoch"]), min(corr) if corr else float("nan"), float(r.get("seconds", 0.0))))
    return out


def saturation(points: list[tuple[int, float, float]], threshold: float) -> int | None:
    """The first epoch from which every later epoch's min |corr| is at least ``threshold``."""
    first = None
    for epoch, c, _ in points:
        if c >= threshold:
            first = epoch if first is None else first
        else:
            first = None
    return first


def summary(path: Path) -> dict:
    points = curve(path)
    total = sum(s for _, _, s in points)
    out = {"file": str(path), "epochs": points[-1][0] if points else 0, "final_min_corr": points[-1][1]}
    for t in THRESHOLDS:
        e = saturation(points, t)
        spent = sum(s for ep, _, s in points if e is not None and ep <= e)
        out[f"epoch_{t:g}"] = e
        out[f"time_share_{t:g}"] = None if e is None or not total else spent / total
    return out


def markdown(rows: list[dict]) -> str:
    head = "| run | epochs | final min \\|corr\\| | " + " | ".join(
        f"stays >= {t:g} from epoch (share of time)" for t in THRESHOLDS
    )
    lines = [head + " |", "|---|---|---|" + "---|" * len(THRESHOLDS)]
    for r in rows:
        cells = []
        for t in THRESHOLDS:
            e, share = r[f"epoch_{t:g}"], r[f"time_share_{t:g}"]
            cells.append("never" if e is None else f"{e} ({100 * share:.0f}%)")
        lines.append(
            f"| {Path(r['file']).stem} | {r['epochs']} | {r['final_min_corr']:.3f} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("metrics", nargs="+", type=Path, help="metrics.jsonl files of runs")
    ap.add_argument("--json", type=Path, help="also write the rows here")
    args = ap.parse_args(argv)
    rows = [summary(p) for p in args.metrics]
    print(markdown(rows))
    if args.json:
        from newtonian_vae.io import write_json
        from newtonian_vae.provenance import stamped

        write_json(args.json, stamped({"thresholds": list(THRESHOLDS), "runs": rows, "command": " ".join(sys.argv)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
