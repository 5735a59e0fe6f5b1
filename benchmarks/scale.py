"""Scale-out and deployment figures on this machine (issue: vision-speed control and scale-out).

    python benchmarks/scale.py latency RUN          # exported ONNX policy: frame -> action on one thread
    python benchmarks/scale.py ddp                  # torchrun training frames/s, 1 and 2 processes
    python benchmarks/scale.py memory DATA          # peak RSS of one training epoch, frames memory-mapped

Each writes its entry into ``benchmarks/scale_results.json`` with the machine it ran on;
``benchmarks/bench.py`` copies them into ``docs/benchmarks.md``. Time the first two on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).with_name("scale_results.json")
BIN = Path(sys.executable).parent


def machine() -> dict:
    cpu = platform.processor()
    for line in Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").exists() else []:
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "date": time.strftime("%Y-%m-%d")}


def _save(key: str, value: dict) -> None:
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    results[key] = {**value, "machine": machine()}
    RESULTS.write_text(json.dumps(results, indent=1) + "\n")
    print(json.dumps(results[key], indent=1))


def _nvae(*args, env=None, prefix=()) -> subprocess.CompletedProcess:
    cmd = [*prefix, str(BIN / "nvae"), *map(str, args)]
    done = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **(env or {})})
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr[-2000:]}")
    return done


def latency(run: Path, seconds: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "policy"
        _nvae(
            "export",
            run,
            "--out",
            out,
            "--benchmark",
            "--seconds",
            seconds,
            "--json",
            Path(tmp) / "r.json",
            env={"OMP_NUM_THREADS": "1"},
        )
        r = json.loads((Path(tmp) / "r.json").read_text())
    _save(
        "export_latency",
        {
            "command": f"nvae export {run} --out POLICY --benchmark --seconds {seconds}",
            **{k: r[k] for k in ("median_ms", "p99_ms", "loop_hz", "frames", "format")},
        },
    )


def ddp(epochs: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        _nvae("collect", "point_mass", "--episodes", 200, "--steps", 100, "--seed", 3, "--out", data, "--no-progress")
        rates = {}
        for k in (1, 2):
            run = Path(tmp) / f"run{k}"
            prefix = (str(BIN / "torchrun"), "--nproc-per-node", str(k), "--no-python") if k > 1 else ()
            t0 = time.time()
            _nvae(
                "train",
                data,
                "--out",
                run,
                "--epochs",
                epochs,
                "--no-progress",
                env={"OMP_NUM_THREADS": str(2 // k)},
                prefix=prefix,
            )
            rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
            frames = sum(r["seconds"] for r in rows)
            rates[k] = {"epoch_seconds": frames, "wall_seconds": time.time() - t0, "first_epoch_loss": rows[0]["loss"]}
    _save(
        "ddp",
        {
            "command": f"torchrun --nproc-per-node K --no-python nvae train DATA --epochs {epochs} "
            "(K = 1: plain nvae train; 2 threads in all)",
            "processes": rates,
        },
    )


def memory(data: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        done = _nvae(
            "train", data, "--out", Path(tmp) / "run", "--epochs", 1, "--no-progress", prefix=("/usr/bin/time", "-v")
        )
        rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr).group(1))
    from newtonian_vae.data.episodes import load

    shape = load(data, mmap=True).frames.shape
    frames = int(shape[0] * shape[1])
    _save(
        "memory",
        {
            "command": f"/usr/bin/time -v nvae train {data} --out RUN --epochs 1",
            "frames": frames,
            "peak_rss_gib": rss_kb / 2**20,
        },
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    a = sub.add_parser("latency")
    a.add_argument("run", type=Path)
    a.add_argument("--seconds", type=float, default=10.0)
    b = sub.add_parser("ddp")
    b.add_argument("--epochs", type=int, default=2)
    c = sub.add_parser("memory")
    c.add_argument("data", type=Path)
    args = p.parse_args()
    if args.what == "latency":
        latency(args.run, args.seconds)
    elif args.what == "ddp":
        ddp(args.epochs)
    else:
        memory(args.data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
