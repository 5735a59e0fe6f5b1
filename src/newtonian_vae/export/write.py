"""``nvae export``: the encoder of a run as ONNX (checked against PyTorch) or TorchScript, plus
``policy.json``; and the one-thread frame -> action latency benchmark."""

from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..control.evaluate import latent_half_range
from ..control.pid import PIDGains
from .runtime import FORMAT_VERSION, LatentPIDPolicy


class PosteriorMean(nn.Module):
    """uint8 frames ``(N, H, W, 3)`` -> ``x (N, D)``: the preprocessing and the encoder's mean."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.model.encode(frames)[0]


def export_policy(model, run_cfg, state: dict, out: Path, fmt: str = "onnx", gains: PIDGains | None = None,
                  probe: np.ndarray | None = None) -> dict:  # fmt: skip
    """Write ``out/encoder.onnx`` (or ``encoder.pt``) and ``out/policy.json`` atomically (a temporary
    folder renamed into place); returns the check against PyTorch on ``probe`` frames (the run's
    environment's; random pixels push the latent far outside its range, where float32 rounding
    alone exceeds 1e-5)."""
    from ..envs import make

    model = model.eval()
    wrapper = PosteriorMean(model).eval()
    size = run_cfg.image_size
    if probe is None:
        g = torch.Generator().manual_seed(0)
        probe = torch.randint(0, 256, (16, size, size, 3), dtype=torch.uint8, generator=g)
    else:
        probe = torch.from_numpy(np.ascontiguousarray(probe[:16], dtype=np.uint8))
    stats = state["latent_stats"]
    try:
        env = make(run_cfg.env)
        low, high = env.action_low.tolist(), env.action_high.tolist()
        env.close()
    except ValueError:  # recorded data: the bounds of the recorded actions
        low, high = [-1.0] * run_cfg.action_dim, [1.0] * run_cfg.action_dim
    gains = gains or PIDGains()
    meta = {
        "version": FORMAT_VERSION, "format": fmt, "env": run_cfg.env, "model": run_cfg.model,
        "image_size": size, "latent_dim": model.latent_dim, "dt": run_cfg.dt,
        "axes": list(stats.get("axes", range(model.latent_dim))),
        "signs": list(stats.get("signs", [1] * model.latent_dim)),
        "latent_half_range": latent_half_range(stats).tolist(),
        "gains": {"K_p": gains.K_p, "K_i": gains.K_i, "K_d": gains.K_d}, "anti_windup": True,
        "action_low": low, "action_high": high,
        "input": "uint8 frames (N, H, W, 3), RGB", "output": "posterior mean x (N, D)",
    }  # fmt: skip
    out = Path(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent if out.parent.exists() else None))
    try:
        with torch.no_grad():
            expected = wrapper(probe).numpy()
        if fmt == "onnx":
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                torch.onnx.export(
                    wrapper, (probe,), str(tmp / "encoder.onnx"), input_names=["frames"], output_names=["x"],
                    dynamic_shapes={"frames": {0: torch.export.Dim("batch", min=1, max=4096)}}, dynamo=True,
                    verbose=False,
                )  # fmt: skip
        else:
            traced = torch.jit.trace(wrapper, probe)
            traced.save(str(tmp / "encoder.pt"))
        (tmp / "policy.json").write_text(json.dumps(meta, indent=1))
        from .runtime import Encoder

        encoder = Encoder(tmp)
        got, single = encoder(probe.numpy()), encoder(probe.numpy()[:1])
        error = float(max(np.abs(got - expected).max(), np.abs(single - expected[:1]).max()))
        check = {"max_abs_error_vs_pytorch": error, "frames_checked": int(len(probe))}
        if not error <= 1e-5:
            raise ValueError(f"the exported encoder differs from PyTorch by {error:.2e} (> 1e-5)")
        (tmp / "policy.json").write_text(json.dumps({**meta, "check": check}, indent=1))
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return check


def benchmark(policy_dir: Path, frames: np.ndarray, seconds: float = 10.0) -> dict:
    """One-thread frame -> action latency over ``frames`` (cycled) for ``seconds``: uint8 frame in,
    action out, preprocessing included; plus the loop rate of that closed loop."""
    policy = LatentPIDPolicy(policy_dir, goal_frame=frames[0], threads=1)
    for f in frames[:50]:  # warm-up
        policy(f)
    times = []
    start = time.perf_counter()
    i = 0
    while time.perf_counter() - start < seconds:
        t0 = time.perf_counter()
        policy(frames[i % len(frames)])
        times.append(time.perf_counter() - t0)
        i += 1
    total = time.perf_counter() - start
    ms = 1e3 * np.asarray(times)
    return {
        "median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)), "loop_hz": float(len(ms) / total),
        "frames": len(ms), "seconds": total, "format": policy.encoder.format, "threads": 1,
        "machine": {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count()},
    }  # fmt: skip
