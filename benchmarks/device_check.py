"""The CUDA path end to end, timed against the CPU: the prepared check for a GPU machine.

    python benchmarks/device_check.py --out DIR [--device cuda] [--episodes 200] [--steps 100]
        [--epochs 2] [--cpu-epochs 1] [--full-budget] [--json OUT]

On ``--device``: ``nvae train`` (the reacher's default recipe on ``--episodes`` x ``--steps`` random
episodes), ``nvae eval`` and ``nvae control``; the same data trained on the CPU for ``--cpu-epochs``
gives the frames/s to compare (one thread per the CPU run's ``OMP_NUM_THREADS``). The run trained on
the device is then read on the CPU (``load_run``), its posterior means against the device's, and
exported (``nvae export``, a CPU bundle). ``--full-budget`` adds the paper's budget on the reacher
(1000 sequences of 100 steps, 300 epochs) as one timed run. Writes one JSON with the machine, the
device's name and every figure; run it where a GPU is lent (it refuses ``--device cuda`` without one).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench import machine  # noqa: E402


def _nvae(*argv) -> None:
    from newtonian_vae.cli import main

    code = main([str(a) for a in argv] + ["--no-progress"])
    if code != 0:
        raise SystemExit(f"nvae {argv[0]} exited {code}")


def _train(data: Path, run: Path, device: str, epochs: int, js: Path) -> dict:
    t = time.perf_counter()
    _nvae("train", data, "--out", run, "--epochs", epochs, "--device", device, "--json", js)
    summary = json.loads(js.read_text())
    return {"wall_s": time.perf_counter() - t, "frames_per_s": summary["frames_per_s"], "epochs": summary["epochs"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--epochs", type=int, default=2)
    ap.add_argument("--cpu-epochs", type=int, default=1)
    ap.add_argument("--control-episodes", type=int, default=10)
    ap.add_argument("--full-budget", action="store_true")
    ap.add_argument("--seed", type=int, default=4040)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    from newtonian_vae import load_run
    from newtonian_vae.io import write_json
    from newtonian_vae.provenance import stamped

    if a.device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit("--device cuda: no CUDA device here; run this where a GPU is lent")
    out = a.out
    data = out / "data"
    _nvae("collect", "reacher", "--episodes", a.episodes, "--steps", a.steps, "--seed", a.seed, "--out", data)
    result = {
        "machine": machine(),
        "device": a.device,
        "device_name": torch.cuda.get_device_name() if a.device.startswith("cuda") else "cpu",
        "command": " ".join(["python", "benchmarks/device_check.py", *(argv or sys.argv[1:])]),
        "data": {"env": "reacher", "episodes": a.episodes, "steps": a.steps, "seed": a.seed},
    }
    run = out / "run_device"
    result["train_device"] = _train(data, run, a.device, a.epochs, out / "train_device.json")
    result["train_cpu"] = _train(data, out / "run_cpu", "cpu", a.cpu_epochs, out / "train_cpu.json")
    result["speedup"] = result["train_device"]["frames_per_s"] / result["train_cpu"]["frames_per_s"]
    _nvae("eval", run, "--episodes", 5, "--steps", a.steps, "--device", a.device, "--json", out / "eval.json")
    result["eval"] = {"min_abs_correlation": json.loads((out / "eval.json").read_text())["min_abs_correlation"]}
    _nvae(
        "control", run, "--episodes", a.control_episodes, "--steps", a.steps, "--device", a.device,
        "--json", out / "control.json",
    )  # fmt: skip
    control = json.loads((out / "control.json").read_text())["controllers"]
    result["control"] = {name: c["success_rate"] for name, c in control.items()}
    # the device's run read on the CPU: the same posterior means to float tolerance
    frames = np.load(data / "episodes.npz")["frames"][0, :16]
    on_cpu = load_run(run).encode(frames)
    model = load_run(run, device=a.device)
    on_device = model.encode(frames)
    result["cpu_vs_device_max_abs_diff"] = float(np.abs(np.asarray(on_cpu) - np.asarray(on_device)).max())
    _nvae("export", run, "--out", out / "policy", "--json", out / "export.json")
    result["export"] = "ok"
    if a.full_budget:
        full = out / "full_data"
        _nvae("collect", "reacher", "--episodes", 1000, "--steps", 100, "--seed", a.seed + 1, "--out", full)
        result["full_budget"] = _train(full, out / "run_full", a.device, 300, out / "train_full.json")
    print(json.dumps({k: v for k, v in result.items() if k != "machine"}, indent=1))
    if a.json:
        write_json(a.json, stamped(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
