"""Speed and memory of the pipeline on this machine.

    python benchmarks/bench.py                 # collection and training per env, memory, encoder latency
    python benchmarks/bench.py --controllable  # also: minutes until the point-mass latent is PID-controllable

Writes ``benchmarks/results.json`` and ``docs/benchmarks.md`` (with the machine it ran on).
Run it on an otherwise idle machine: the figures are wall-clock rates.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from newtonian_vae.control.evaluate import ControlConfig, run_control  # noqa: E402
from newtonian_vae.control.pid import PIDGains  # noqa: E402
from newtonian_vae.data.collect import random_rollouts  # noqa: E402
from newtonian_vae.envs import make  # noqa: E402
from newtonian_vae.eval.latent import latent_summary  # noqa: E402
from newtonian_vae.eval.true_state import latent_stats  # noqa: E402
from newtonian_vae.models import build_model  # noqa: E402
from newtonian_vae.pipeline import PRESETS, run_config  # noqa: E402
from newtonian_vae.train.windows import WindowSampler  # noqa: E402


def machine() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "ram_gib": round(mem, 1),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "date": time.strftime("%Y-%m-%d"),
    }


def bench_collect(name: str, episodes: int = 20, steps: int = 100) -> float:
    env = make(name)
    t = time.perf_counter()
    random_rollouts(env, episodes, steps, seed=0, progress=False)
    rate = episodes * steps / (time.perf_counter() - t)
    env.close()
    return rate


def bench_train(data, batches: int = 30) -> tuple[float, float]:
    """Training frames/s over ``batches`` batches of the default config, and this process's
    peak RSS (GiB) so far."""
    preset = PRESETS[data.env]["default"]
    cfg = run_config(data, Path("bench"), preset, 0, "cpu")
    model = build_model(cfg)
    frames = torch.from_numpy(data.frames.reshape(-1, 64, 64, 3))
    model.prepare(frames)
    opt = torch.optim.Adam(model.parameters(), lr=3e-4)
    sampler = WindowSampler(data, cfg.train.window, cfg.train.batch_size)
    rng = np.random.default_rng(0)
    it = (b for _ in range(1000) for b in sampler.epoch(rng))
    n = 0
    for i, batch in enumerate(it):
        if i == 3:
            t, n = time.perf_counter(), 0
        loss, _ = model.loss(batch, 0.5)
        opt.zero_grad()
        loss.backward()
        opt.step()
        n += batch.frames.shape[0] * batch.frames.shape[1]
        if i == 3 + batches:
            break
    return n / (time.perf_counter() - t), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def bench_world_models_nets(batches: int = 4, batch: int = 192) -> float:
    """Training frames/s of World-Models-sized nets (Ha & Schmidhuber 2018: conv 32-64-128-256,
    4x4 stride 2; dense 1024; deconv 128-64-32-3 with 5, 5, 6, 6 kernels) on one batch of
    ``batch`` frames, encoder and decoder, for comparison with the default nets."""
    from torch import nn

    enc = nn.Sequential(
        nn.Conv2d(3, 32, 4, 2),
        nn.ReLU(),
        nn.Conv2d(32, 64, 4, 2),
        nn.ReLU(),
        nn.Conv2d(64, 128, 4, 2),
        nn.ReLU(),
        nn.Conv2d(128, 256, 4, 2),
        nn.ReLU(),
        nn.Flatten(),
        nn.Linear(1024, 4),
    )
    dec = nn.Sequential(
        nn.Linear(2, 1024),
        nn.Unflatten(1, (1024, 1, 1)),
        nn.ConvTranspose2d(1024, 128, 5, 2),
        nn.ReLU(),
        nn.ConvTranspose2d(128, 64, 5, 2),
        nn.ReLU(),
        nn.ConvTranspose2d(64, 32, 6, 2),
        nn.ReLU(),
        nn.ConvTranspose2d(32, 3, 6, 2),
    )
    opt = torch.optim.Adam([*enc.parameters(), *dec.parameters()])
    x = torch.rand(batch, 3, 64, 64)
    for i in range(batches + 1):
        if i == 1:
            t = time.perf_counter()
        loss = ((dec(enc(x)[:, :2]) - x) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return batch * batches / (time.perf_counter() - t)


def bench_encoder(data) -> tuple[float, float]:
    cfg = run_config(data, Path("bench"), PRESETS["point_mass"]["default"], 0, "cpu")
    model = build_model(cfg).eval()
    one = torch.from_numpy(data.frames[0, :1])
    batch = torch.from_numpy(data.frames[:3].reshape(-1, 64, 64, 3)[:256])
    for _ in range(20):
        model.encode_mean(one)
    t = time.perf_counter()
    for _ in range(300):
        model.encode_mean(one)
    single = (time.perf_counter() - t) / 300 * 1e3
    model.encode_mean(batch)
    t = time.perf_counter()
    for _ in range(10):
        model.encode_mean(batch)
    return single, (time.perf_counter() - t) / 10 * 1e3


def bench_controllable(data, seed: int = 0) -> dict:
    """Train the default demo config; after every epoch score the latent (held-out
    correlation, PID success on 20 episodes); report the first epoch meeting the targets."""
    from newtonian_vae.train.trainer import train

    preset = PRESETS["point_mass"]["default"]
    env = make("point_mass")
    held = random_rollouts(env, 10, 100, seed=12345, progress=False)
    hf = torch.from_numpy(held.frames.reshape(-1, 64, 64, 3))
    hp = held.states[..., :2].reshape(-1, 2)
    history, reached = [], None
    t0 = time.perf_counter()
    eval_seconds = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for epoch in range(1, preset.epochs + 1):
            cfg = run_config(data, Path("bench"), preset, seed, "cpu")
            cfg.train.epochs = epoch
            model, _ = train(Path(tmp), data, cfg, progress=False, log=lambda *_: None)
            te = time.perf_counter()
            corr = latent_summary(model.encode_mean(hf).numpy(), hp, ("x", "y"))["min_abs_correlation"]
            positions = data.states[..., :2].reshape(-1, 2)
            stats = latent_stats(model, torch.from_numpy(data.frames.reshape(-1, 64, 64, 3)), positions)
            pid = run_control(model, env, ControlConfig(20, 50, PIDGains(), seed=777), stats)["success_rate"]
            eval_seconds += time.perf_counter() - te
            minutes = (time.perf_counter() - t0 - eval_seconds) / 60
            history.append({"epoch": epoch, "train_minutes": minutes, "min_abs_corr": corr, "pid_success": pid})
            print(json.dumps(history[-1]), flush=True)
            if reached is None and corr >= 0.99 and pid >= 0.95:
                reached = history[-1]
    env.close()
    return {"first_controllable": reached, "history": history}


def markdown(r: dict) -> str:
    m = r["machine"]
    lines = [
        "# Benchmarks",
        "",
        "Regenerate with `python benchmarks/bench.py --controllable` on an idle machine.",
        f"Machine: {m['cpu']}, {m['cores']} cores, {m['ram_gib']} GiB RAM; Python {m['python']}, "
        f"torch {m['torch']} ({m['torch_threads']} threads); measured {m['date']}.",
        "",
        "| measure | value |",
        "|---|---|",
    ]
    for env, rate in r["collect_steps_renders_per_s"].items():
        lines.append(f"| {env}: collection, steps + renders per second (64x64) | {rate:.0f} |")
    for env, rate in r["train_frames_per_s"].items():
        lines.append(f"| {env}: training frames per second (batch 32 x 6 frames, default model) | {rate:.0f} |")
    lines += [
        f"| peak RSS with 20,000 point-mass frames, training (GiB) | {r['peak_rss_gib_20k_frames']:.2f} |",
        f"| World-Models-sized encoder + decoder, training frames per second (one reconstruction per frame) "
        f"| {r['world_models_nets_frames_per_s']:.0f} |",
        f"| encoder latency, one frame (ms) | {r['encoder_ms_one_frame']:.2f} |",
        f"| encoder latency, batch of 256 frames (ms) | {r['encoder_ms_batch_256']:.1f} |",
    ]
    c = r.get("controllable")
    if c:
        first = c["first_controllable"]
        value = (
            f"{first['train_minutes']:.1f} min (epoch {first['epoch']}: min abs corr {first['min_abs_corr']:.3f}, "
            f"PID {100 * first['pid_success']:.0f}% of 20)"
            if first
            else "not reached in the default budget"
        )
        lines.append(f"| point mass: training time to a controllable latent (corr >= 0.99, PID >= 95%) | {value} |")
        when = f", measured {c['measured']} by an earlier run" if "measured" in c else ""
        lines += ["", f"Per epoch (point mass, seed 0{when}):", ""]
        lines += ["| epoch | train min | min abs corr | PID success |", "|---|---|---|---|"]
        for h in c["history"]:
            lines.append(
                f"| {h['epoch']} | {h['train_minutes']:.1f} | {h['min_abs_corr']:.3f} | {100 * h['pid_success']:.0f}% |"
            )
    lines += scale_section()
    lines += profile_section()
    lines += [""]
    return "\n".join(lines)


def scale_section() -> list[str]:
    """The entries of ``benchmarks/scale_results.json`` (``benchmarks/scale.py``), each with its machine."""
    path = Path(__file__).with_name("scale_results.json")
    if not path.exists():
        return []
    r = json.loads(path.read_text())
    lines = [
        "",
        "Deployment and scale-out (`python benchmarks/scale.py latency|ddp|memory ...`):",
        "",
        "| measure | value | command | measured on |",
        "|---|---|---|---|",
    ]

    def on(entry):
        m = entry["machine"]
        return f"{m['cpu']}, {m['cores']} cores, {m['date']}" + (f"; {entry['note']}" if entry.get("note") else "")

    if "export_latency" in r:
        e = r["export_latency"]
        value = f"{e['median_ms']:.3f} / {e['p99_ms']:.3f} ms ({e['loop_hz']:.0f} Hz loop)"
        lines.append(
            f"| frame -> action, exported {e['format']} policy, one thread: median / p99 | {value} "
            f"| `{e['command']}` | {on(e)} |"
        )
    if "ddp" in r:
        e = r["ddp"]
        cells = ", ".join(
            f"{k} process{'es' if k != '1' else ''}: {v['epoch_seconds']:.0f} s of epochs"
            for k, v in e["processes"].items()
        )
        lines.append(f"| point-mass training, 200 x 100 frames, `torchrun` | {cells} | `{e['command']}` | {on(e)} |")
    if "memory" in r:
        e = r["memory"]
        lines.append(
            f"| peak RSS, one training epoch on {e['frames']:,} point-mass frames (memory-mapped) | "
            f"{e['peak_rss_gib']:.2f} GiB | `{e['command']}` | {on(e)} |"
        )
    return lines


def profile_section() -> list[str]:
    """The section of ``benchmarks/profile_step.json`` (``benchmarks/profile_step.py``), which that
    script also writes into the doc."""
    path = Path(__file__).with_name("profile_step.json")
    if not path.exists():
        return []
    from profile_step import markdown as profile_markdown

    return ["", *profile_markdown(json.loads(path.read_text()))[:-1]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllable", action="store_true", help="also measure time to a controllable latent")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("results.json"))
    ap.add_argument("--doc", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    results = {"machine": machine(), "collect_steps_renders_per_s": {}, "train_frames_per_s": {}}
    for name in ("point_mass", "reacher", "fetch"):
        results["collect_steps_renders_per_s"][name] = bench_collect(name)
        print(f"{name}: {results['collect_steps_renders_per_s'][name]:.0f} steps+renders/s", flush=True)
    for name in ("reacher", "fetch"):
        env = make(name)
        small = random_rollouts(env, 40, 30, seed=0, progress=False)
        env.close()
        results["train_frames_per_s"][name] = bench_train(small)[0]
    env = make("point_mass")
    data = random_rollouts(env, 200, 100, seed=0, progress=False)
    env.close()
    single, batch = bench_encoder(data)
    results.update(encoder_ms_one_frame=single, encoder_ms_batch_256=batch)
    print(f"encoder: {single:.2f} ms for one frame, {batch:.1f} ms for 256", flush=True)
    # Peak RSS of this process: the 20,000-frame data set as collected plus training on it,
    # i.e. what ``nvae train`` holds.
    fps, rss = bench_train(data)
    results["train_frames_per_s"]["point_mass"] = fps
    results["peak_rss_gib_20k_frames"] = rss
    print(f"training: {fps:.0f} frames/s; peak RSS {rss:.2f} GiB with 20,000 frames", flush=True)
    results["world_models_nets_frames_per_s"] = bench_world_models_nets()
    print(f"World-Models-sized nets: {results['world_models_nets_frames_per_s']:.0f} frames/s", flush=True)
    if args.controllable:
        results["controllable"] = bench_controllable(data, args.seed)
    elif args.out.exists():  # keep the last measured time-to-controllable, with its date
        previous = json.loads(args.out.read_text())
        if "controllable" in previous:
            c = previous["controllable"]
            results["controllable"] = {**c, "measured": c.get("measured", previous["machine"]["date"])}
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    args.doc.write_text(markdown(results))
    print(args.doc.read_text())


if __name__ == "__main__":
    main()
