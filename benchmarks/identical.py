"""Bit-identical checkpoints for fixed seeds: the proof that a refactor preserves behaviour.

Trains a few small fixed-seed runs through the CLI (each exercising a different part of the
training loop) and writes a SHA-256 of every checkpoint's tensors (model, optimizer), its
training state (epoch, restarts, mirrored axes, starts, latent statistics) and its metric rows
without wall-clock fields. Record the digests before a refactor, check them after::

    OMP_NUM_THREADS=1 python benchmarks/identical.py --out /tmp/ident --write benchmarks/identical.json
    OMP_NUM_THREADS=1 python benchmarks/identical.py --out /tmp/ident2 --check benchmarks/identical.json

``--check`` exits 1 and names each run whose digest differs. Digests hold for one machine and one
PyTorch build on one thread (floating-point reductions differ across CPUs and thread counts).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import torch

from newtonian_vae.cli import main as nvae
from newtonian_vae.provenance import code_version

#: Keys of a metric row that vary between identical runs.
_CLOCK = {"time", "seconds", "run_seconds", "train_seconds", "epoch_seconds", "frames_per_s", "wall_s"}

#: name -> (environment, collect argv, train argv). Point mass: the start selection (2 starts,
#: chosen after epoch 1) and the early check; reacher: the transition warm-up, the gain floor,
#: sigma 0.03, the early check with mirroring and restarts; the baselines' losses.
RUNS = {
    "point_mass_starts": (
        "point_mass",
        ["--episodes", "12", "--steps", "30"],
        ["--epochs", "3", "--starts", "2", "--select-epoch", "1", "--restart-epoch", "2"],
    ),
    "reacher_warmup": (
        "reacher",
        ["--episodes", "12", "--steps", "30"],
        ["--epochs", "4", "--transition-warmup", "2", "--restart-epoch", "2"],
    ),
    "point_mass_full_newtonian": (
        "point_mass",
        ["--episodes", "12", "--steps", "30"],
        ["--epochs", "2", "--model", "full-newtonian"],
    ),
    "point_mass_e2c": ("point_mass", ["--episodes", "12", "--steps", "30"], ["--epochs", "2", "--model", "e2c"]),
    "point_mass_vae": ("point_mass", ["--episodes", "12", "--steps", "30"], ["--epochs", "2", "--model", "vae"]),
}


def _feed(h, value) -> None:
    """Hash ``value`` (nested dicts, lists, tensors, arrays, scalars) in a fixed order."""
    if isinstance(value, torch.Tensor):
        t = value.detach().cpu().contiguous()
        h.update(f"T{t.dtype}{tuple(t.shape)}".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    elif isinstance(value, np.ndarray):
        h.update(f"A{value.dtype}{value.shape}".encode() + np.ascontiguousarray(value).tobytes())
    elif isinstance(value, dict):
        for k in sorted(value, key=str):
            if k in _CLOCK:
                continue
            h.update(f"K{k}".encode())
            _feed(h, value[k])
    elif isinstance(value, (list, tuple)):
        h.update(f"L{len(value)}".encode())
        for v in value:
            _feed(h, v)
    else:
        h.update(f"V{value!r}".encode())


def digest(run: Path) -> dict[str, str]:
    """SHA-256 of ``run``'s checkpoint tensors, its training state and its metric rows."""
    ckpt = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)
    parts = {
        "model": ckpt["model"],
        "optimizer": ckpt["optimizer"],
        "state": {k: v for k, v in ckpt.items() if k not in ("model", "optimizer", "config", "code")},
        "metrics": [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()],
    }
    out = {}
    for name, value in parts.items():
        h = hashlib.sha256()
        _feed(h, value)
        out[name] = h.hexdigest()
    return out


def run_all(out: Path, names=None, seed: int = 7) -> dict[str, dict[str, str]]:
    torch.set_num_threads(1)
    results = {}
    for name, (env, collect, train) in RUNS.items():
        if names and name not in names:
            continue
        data, run = out / name / "data", out / name / "run"
        if not (data / "episodes.npz").exists():
            assert nvae(["collect", env, *collect, "--seed", str(seed), "--out", str(data)]) == 0, name
        if not run.exists():
            assert nvae(["train", str(data), "--out", str(run), *train, "--seed", str(seed), "--no-progress"]) == 0
        results[name] = digest(run)
    return results


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    p.add_argument("--out", type=Path, required=True, help="folder for the runs (reused when it holds them)")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--only", nargs="*", choices=sorted(RUNS), help="these runs only")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, help="write the digests to this JSON file")
    group.add_argument("--check", type=Path, help="compare the digests with this JSON file; exit 1 if any differs")
    a = p.parse_args(argv)
    if a.check and not a.check.is_file():
        p.error(f"--check: {a.check} is not a file")
    results = run_all(a.out, a.only, a.seed)
    if a.write:
        doc = {
            "code_version": code_version(),
            "torch": torch.__version__,
            "seed": a.seed,
            "threads": 1,
            "runs": results,
        }
        a.write.write_text(json.dumps(doc, indent=1) + "\n")
        print(f"wrote {len(results)} digests to {a.write}")
        return 0
    want = json.loads(a.check.read_text())
    if want.get("seed") != a.seed:
        p.error(f"--check: {a.check} was written with --seed {want.get('seed')}, not {a.seed}")
    bad = [f"{n}: {k}" for n, d in results.items() for k, v in d.items() if want["runs"].get(n, {}).get(k) != v]
    for line in bad:
        print(f"differs: {line}")
    print(f"{len(results) * 4 - len(bad)} of {len(results) * 4} digests identical to {a.check}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
