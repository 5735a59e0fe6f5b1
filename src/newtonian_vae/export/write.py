"""``nvae export``: the encoder of a run as ONNX (checked against PyTorch) or TorchScript, plus
``policy.json``; and the one-thread frame -> action latency benchmark.

An export never leaves a half-written or mixed folder at ``--out``: it is written to a fresh
sibling folder and checked there (the encoder against PyTorch to 1e-5 on the run's recorded
frames, the controller settings by acting on them), then swapped in: an existing export is renamed
aside, the new one renamed in, and only then the old one removed. Only a complete policy folder
written by this tool (``policy.json`` with ``kind`` :data:`POLICY_MARKER` and its one encoder
file, nothing else) or an empty folder is replaced; anything else at ``--out`` is left untouched.

``encoder.onnx`` is one self-contained file (no external-data file beside it) that also carries, as
ONNX ``metadata_props`` (:func:`onnx_metadata`), what a user of that file alone needs: the input
(uint8 RGB ``(N, S, S, 3)``) and its preprocessing, the image size, the action bounds, the controller's
settings and the project's version. The folder gets the usual permissions (``0o777`` less the umask),
and the export prints none of the exporters' known-harmless warnings (:func:`_quiet_exporters`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import platform
import shutil
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..control.evaluate import OnAxes, latent_half_range
from ..control.pid import PID, PIDGains
from ..envs import make
from ..errors import UserError
from ..provenance import code_version, package_version
from .runtime import ENCODER_FILES, FORMAT_VERSION, POLICY_MARKER, Encoder, LatentPIDPolicy

#: Frames of the run's data the exported encoder is checked on.
PROBE_FRAMES = 16
#: Largest difference to PyTorch's posterior mean allowed on those frames.
TOLERANCE = 1e-5


class PosteriorMean(nn.Module):
    """uint8 frames ``(N, H, W, 3)`` -> ``x (N, D)``: the preprocessing and the encoder's mean."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.model.encode(frames)[0]


def spread_frames(episodes, count: int) -> np.ndarray:
    """uint8 ``(<= count, H, W, 3)``: frames spread evenly over every episode and time step."""
    n, t1 = episodes.frames.shape[:2]
    index = np.unique(np.linspace(0, n * t1 - 1, count).round().astype(int))
    return np.stack([np.asarray(episodes.frames[i // t1, i % t1]) for i in index])


def action_bounds(run_cfg, episodes) -> tuple[list[float], list[float], str]:
    """``(low (du,), high (du,), source)``: the environment's action bounds, or for recorded data
    (no simulator) the smallest and largest recorded action per dimension."""
    try:
        env = make(run_cfg.env, run_cfg.image_size)
    except ValueError:
        actions = np.asarray(episodes.actions, np.float64).reshape(-1, episodes.action_dim)
        return actions.min(0).tolist(), actions.max(0).tolist(), "recorded actions"
    try:
        return env.action_low.tolist(), env.action_high.tolist(), "environment"
    finally:
        env.close()


def check_replaceable(out: Path) -> None:
    """Return if ``out`` is absent, an empty folder, or a complete policy folder written by ``nvae
    export`` (``policy.json`` with its marker and the one encoder file of its format, nothing else);
    else raise a one-line :class:`UserError` (the folder is not touched)."""
    out = Path(out)
    if out.is_symlink():
        raise UserError(f"--out {out}: is a symbolic link; give the folder itself")
    if not out.exists():
        parent = next(p for p in out.absolute().parents if p.exists())
        if not parent.is_dir():
            raise UserError(f"--out {out}: {parent} is not a folder")
        return
    if not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a folder")
    names = {p.name for p in out.iterdir()}
    if not names:
        return
    try:
        meta = json.loads((out / "policy.json").read_text())
    except (OSError, ValueError):
        meta = None
    if not isinstance(meta, dict) or meta.get("kind") != POLICY_MARKER:
        raise UserError(
            f"--out {out}: exists and is not an exported policy folder (no policy.json written by nvae export); "
            "not replacing it"
        )
    expected = {"policy.json", ENCODER_FILES.get(meta.get("format"), "encoder")}
    if names != expected:
        extra, missing = sorted(names - expected), sorted(expected - names)
        what = f"also holds {', '.join(extra)}" if extra else f"lacks {', '.join(missing)}"
        raise UserError(f"--out {out}: {what}, so it is not a complete exported policy; not replacing it")


#: What the ONNX graph does to its input before the encoder (``{s}``: the image size).
PREPROCESSING = (
    "uint8 RGB frames (N, {s}, {s}, 3), values 0-255, in; in the graph: / 255, minus the training frames' mean "
    "image and divided by their pixel std (minus 0.5 with input_norm none), then the encoder's posterior mean. A "
    "frame of another size is resized to {s}x{s} first with area averaging (PIL Image.resize with Resampling.BOX, "
    "squashing a non-square frame), as nvae import resizes recorded frames and as LatentPIDPolicy does"
)


def onnx_metadata(meta: dict) -> dict[str, str]:
    """The ONNX file's ``metadata_props`` (strings; lists and numbers as JSON) from ``policy.json``'s
    ``meta``: the input, its preprocessing and image size, the action bounds and where they come from,
    ``dt``, the controller's settings and the versions (package, code, policy format)."""
    controller = {k: meta[k] for k in ("axes", "signs", "latent_half_range", "gains", "anti_windup")}
    return {
        "newtonian_vae.version": package_version(),
        "newtonian_vae.code_version": meta["code_version"]["version"],
        "policy_format_version": str(meta["version"]),
        "env": meta["env"],
        "model": meta["model"],
        "input": meta["input"],
        "output": meta["output"],
        "image_size": str(meta["image_size"]),
        "preprocessing": PREPROCESSING.format(s=meta["image_size"]),
        "dt": json.dumps(meta["dt"]),
        "action_low": json.dumps(meta["action_low"]),
        "action_high": json.dumps(meta["action_high"]),
        "action_bounds_from": meta["action_bounds_from"],
        "controller": json.dumps(controller),
    }


class _DropTorchvisionNotice(logging.Filter):
    """Drops the ONNX exporter's ``torchvision is not installed. Skipping torchvision::nms`` (and
    ``roi_align``, ``roi_pool``, ``deform_conv2d``): it registers torchvision's operators only when
    torchvision is there, and no model here uses them."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith("torchvision is not installed. Skipping")


@contextlib.contextmanager
def _quiet_exporters():
    """Silence, for the export only, the known-harmless notices the exporters print on every call
    (torch 2.13): the torchvision notices above, logged at warning level by
    ``torch.onnx._internal.exporter._registration``; the ``FutureWarning`` that ``torch.export``
    raises for its own use of ``LeafSpec``; and the ``DeprecationWarning`` of ``torch.jit.trace``
    (and of its ``trace_method``) for the TorchScript format. Anything else still shows."""
    logger = logging.getLogger("torch.onnx._internal.exporter._registration")
    notice = _DropTorchvisionNotice()
    logger.addFilter(notice)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", r"`isinstance\(treespec, LeafSpec\)` is deprecated", FutureWarning)
            warnings.filterwarnings("ignore", r"`torch\.jit\.trace(_method)?` is deprecated", DeprecationWarning)
            yield
    finally:
        logger.removeFilter(notice)


def _write_encoder(wrapper, probe: torch.Tensor, path: Path, fmt: str, meta: dict) -> None:
    """The encoder of ``fmt`` at ``path``; for ONNX one file (no external data) with :func:`onnx_metadata`."""
    with _quiet_exporters():
        if fmt == "torchscript":
            torch.jit.trace(wrapper, probe).save(str(path))
            return
        torch.onnx.export(
            wrapper,
            (probe,),
            str(path),
            input_names=["frames"],
            output_names=["x"],
            dynamic_shapes={"frames": {0: torch.export.Dim("batch", min=1, max=4096)}},
            dynamo=True,
            external_data=False,
            verbose=False,  # one self-contained file
        )
    import onnx

    model = onnx.load(str(path))
    onnx.helper.set_model_props(model, onnx_metadata(meta))
    onnx.save(model, str(path))


def _swap_in(new: Path, out: Path) -> None:
    """Rename folder ``new`` to ``out``. An existing ``out`` is first renamed aside and removed only
    once ``new`` is in place; if that rename fails, the old folder is renamed back."""
    if not out.exists():
        os.rename(new, out)
        return
    old = new.with_name(new.name.replace(".new.", ".old.", 1))
    if old.exists():
        raise UserError(f"{old}: exists; remove it (a previous export was interrupted) and export again")
    os.rename(out, old)
    try:
        os.rename(new, out)
    except BaseException:
        os.rename(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _check(folder: Path, wrapper, probe: torch.Tensor, meta: dict, stats: dict, gains: PIDGains) -> dict:
    """The written ``folder`` against PyTorch on ``probe`` frames: the encoder's posterior means
    (a batch and a single frame) to :data:`TOLERANCE`, and the runtime policy's actions against the
    in-package PID fed the same latents (so the axes, signs, scale, gains, ``dt`` and bounds in
    ``policy.json`` are the run's). Raises ``ValueError`` on a difference."""
    with torch.no_grad():
        expected = wrapper(probe).numpy()
    frames = probe.numpy()
    encoder = Encoder(folder, allow_torchscript=True)
    got, single = encoder(frames), encoder(frames[:1])
    error = float(max(np.abs(got - expected).max(), np.abs(single - expected[:1]).max()))
    if not error <= TOLERANCE:
        raise ValueError(f"the exported encoder differs from PyTorch by {error:.2e} (> {TOLERANCE:g})")
    policy = LatentPIDPolicy(folder, goal_frame=frames[-1], allow_torchscript=True)
    axes = stats.get("axes", list(range(got.shape[1])))
    scale = latent_half_range(stats)[axes]
    pid = OnAxes(
        PID(gains, meta["dt"], np.asarray(meta["action_low"]), np.asarray(meta["action_high"]), scale=scale),
        axes,
        stats.get("signs", [1] * len(axes)),
    )
    x_goal = encoder(frames[-1:])[0].astype(np.float64)
    for frame in frames:  # one frame at a time, as the policy encodes them
        action, reference = policy(frame), pid(encoder(frame[None])[0].astype(np.float64), x_goal)
        if not np.allclose(action, reference, rtol=0, atol=1e-9):
            raise ValueError(f"the exported policy acts {action} where the run's PID acts {reference}")
    return {"max_abs_error_vs_pytorch": error, "frames_checked": int(len(probe))}


def export_policy(
    model, run_cfg, state: dict, out: Path, episodes, fmt: str = "onnx", gains: PIDGains | None = None
) -> dict:
    """Write ``out/encoder.onnx`` (or ``encoder.pt``) and ``out/policy.json`` (see the module's
    docstring for how ``out`` is replaced); returns the check against PyTorch on
    :data:`PROBE_FRAMES` frames of ``episodes``, the run's own data. The action bounds are the
    environment's, or for recorded data the recorded actions' (:func:`action_bounds`)."""
    if fmt not in ENCODER_FILES:
        raise UserError(f"--format must be one of {', '.join(ENCODER_FILES)}, got {fmt!r}")
    out = Path(out)
    check_replaceable(out)
    model = model.eval()
    wrapper = PosteriorMean(model).eval()
    probe = torch.from_numpy(np.ascontiguousarray(spread_frames(episodes, PROBE_FRAMES), dtype=np.uint8))
    stats = state["latent_stats"]
    low, high, bounds_from = action_bounds(run_cfg, episodes)
    gains = gains or PIDGains()
    meta = {
        "kind": POLICY_MARKER,
        "version": FORMAT_VERSION,
        "format": fmt,
        "env": run_cfg.env,
        "model": run_cfg.model,
        "image_size": run_cfg.image_size,
        "latent_dim": model.latent_dim,
        "dt": run_cfg.dt,
        "axes": list(stats.get("axes", range(model.latent_dim))),
        "signs": list(stats.get("signs", [1] * model.latent_dim)),
        "latent_half_range": latent_half_range(stats).tolist(),
        "gains": {"K_p": gains.K_p, "K_i": gains.K_i, "K_d": gains.K_d},
        "anti_windup": True,
        "action_low": low,
        "action_high": high,
        "action_bounds_from": bounds_from,
        "input": f"uint8 RGB frames (N, {run_cfg.image_size}, {run_cfg.image_size}, 3), values 0-255",
        "output": "posterior mean x (N, D)",
        "code_version": code_version(),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.new.", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp creates 0700; give the folder the usual permissions
    try:
        _write_encoder(wrapper, probe, tmp / ENCODER_FILES[fmt], fmt, meta)
        extra = sorted(set(os.listdir(tmp)) - {ENCODER_FILES[fmt]})  # e.g. an external-data file
        if extra:
            raise ValueError(f"the exporter wrote {', '.join(extra)} beside the encoder, which the policy folder lacks")
        (tmp / "policy.json").write_text(json.dumps(meta, indent=1))
        check = _check(tmp, wrapper, probe, meta, stats, gains)
        check["frames_from"] = str(run_cfg.data)
        (tmp / "policy.json").write_text(json.dumps({**meta, "check": check}, indent=1))
        check_replaceable(out)  # again: nothing else appeared there while the export ran
        _swap_in(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return check


def benchmark(policy_dir: Path, frames: np.ndarray, seconds: float = 10.0, allow_torchscript: bool = False) -> dict:
    """One-thread frame -> action latency over ``frames`` (cycled) for ``seconds``: uint8 frame in,
    action out, preprocessing included; plus the loop rate of that closed loop. ``allow_torchscript``:
    see :class:`~newtonian_vae.export.runtime.Encoder` (only for a policy from a trusted source)."""
    policy = LatentPIDPolicy(policy_dir, goal_frame=frames[0], threads=1, allow_torchscript=allow_torchscript)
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
        "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)),
        "loop_hz": float(len(ms) / total),
        "frames": len(ms),
        "seconds": total,
        "format": policy.encoder.format,
        "threads": 1,
        "machine": {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count()},
    }
