"""What an epoch's readings cost beside its training, on a trained run.

    python benchmarks/readings_cost.py RUN [RUN ...] [--repeats 3] [--threads 1] [--json OUT]

After every epoch the trainer takes readings that need no gradient (``trainer._measure``): the
action response on the first episodes (``response_row``), the decoder's use of the latent
(``recon_gain``) and the latent's statistics and match to the true state (``latent_stats``). Each
is timed here on RUN's model and training data (the median of ``--repeats`` calls, on ``--threads``
threads), against the seconds RUN's last epoch trained (``metrics.jsonl``). ``train.measure_every``
takes the readings only every so many epochs (and where they decide): this is what it saves.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from bench import machine  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    from newtonian_vae.io import write_json
    from newtonian_vae.provenance import stamped

    results = [_one(run, a.repeats, a.threads) for run in a.runs]
    if a.json:
        command = " ".join(["python", "benchmarks/readings_cost.py", *(argv or sys.argv[1:])])
        write_json(a.json, stamped({"machine": machine(), "command": command, "runs": results}))
    return 0


def _one(run: Path, repeats: int, threads: int) -> dict:
    from newtonian_vae.data.episodes import load
    from newtonian_vae.eval.true_state import latent_stats
    from newtonian_vae.train.diagnostics import recon_gain, response_row
    from newtonian_vae.train.run_files import load_model

    model, cfg, _ = load_model(run, "cpu")
    model.eval()
    episodes = load(cfg.data, mmap=True)
    frames = torch.from_numpy(episodes.frames.reshape(-1, *episodes.frames.shape[2:]))
    positions = episodes.states[..., : episodes.action_dim].reshape(len(frames), -1)
    cpu = torch.device("cpu")
    parts = {
        "response_row": lambda: response_row(model, episodes, cpu),
        "recon_gain": lambda: recon_gain(model, frames),
        "latent_stats": lambda: latent_stats(model, frames, positions),
    }
    seconds = {}
    for name, call in parts.items():
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            with torch.no_grad():
                call()
            times.append(time.perf_counter() - t)
        seconds[name] = statistics.median(times)
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines() if x]
    epoch, readings = rows[-1]["seconds"], sum(seconds.values())
    print(f"{run} ({cfg.env}, {cfg.model}, {len(frames)} frames):")
    for name, s in seconds.items():
        print(f"  {name:14s} {s:6.2f} s")
    share = epoch_share(readings, epoch)
    print(f"  readings       {readings:6.2f} s against {epoch:.1f} s of training in the run's last epoch ({share})")
    return {
        "run": str(run),
        "env": cfg.env,
        "model": cfg.model,
        "frames": len(frames),
        "threads": threads,
        "readings_seconds": seconds,
        "readings_total_seconds": readings,
        "last_epoch_training_seconds": epoch,
        "last_epoch_frames_per_s": rows[-1]["frames_per_s"],
    }


def epoch_share(readings: float, epoch: float) -> str:
    """The readings as a share of an epoch that trains and then reads."""
    return f"{100 * readings / (readings + epoch):.0f}% of the epoch's wall time"


if __name__ == "__main__":
    raise SystemExit(main())
