"""``nvae export``: the encoder as ONNX or TorchScript plus ``policy.json``, checked and timed."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError
from ..io import write_result
from ..protocol import PID_GAINS
from ..provenance import stamped
from .common import add_seed, command, gains, positive_seconds


def add_export(sub) -> None:
    x = command(
        sub,
        "export",
        description="Runs on the CPU (no --device): the bundle is traced and checked on the CPU runtime it is for.",
    )
    x.add_argument("run", type=Path, help="a trained run directory")
    x.add_argument(
        "--out",
        type=Path,
        required=True,
        help="policy folder to write (encoder + policy.json); replaces only an empty folder or a complete "
        "earlier export, swapped in once the new one is checked",
    )
    x.add_argument(
        "--format",
        default="onnx",
        choices=["onnx", "torchscript"],
        help="encoder format; a TorchScript encoder runs code from its file when loaded, so load one "
        "(LatentPIDPolicy(..., allow_torchscript=True)) only from a trusted source",
    )
    x.add_argument(
        "--gains", type=gains, default=PID_GAINS, help="PID gains K_p[,K_i,K_d], each >= 0, stored in policy.json"
    )
    x.add_argument(
        "--benchmark", action="store_true", help="time frame -> action on one thread for --seconds, on the run's frames"
    )
    x.add_argument("--seconds", type=positive_seconds, default=10.0, help="length of the benchmark loop")
    x.add_argument("--json", type=Path, help="write the check and benchmark here")
    add_seed(x)
    x.set_defaults(handler=export)


def export(args: argparse.Namespace) -> int:
    # Every flag (at parse time) and the target are checked before anything is written.
    import torch

    from ..data.episodes import load
    from ..export.write import benchmark, check_replaceable, export_policy, spread_frames
    from ..train.run_files import load_model

    gains = args.gains
    out = Path(args.out)
    if args.json is not None:
        js = Path(args.json).resolve()
        if js.is_dir():
            raise UserError(f"--json {args.json}: is a folder; give a file path")
        if js == out.resolve() or out.resolve() in js.parents:
            raise UserError(f"--json {args.json}: inside --out {out}, which holds the policy only")
    check_replaceable(out)
    model, run_cfg, state = load_model(Path(args.run))
    try:
        episodes = load(run_cfg.data, mmap=True)
    except UserError as e:
        raise UserError(f"{e} (the run's data: export checks the encoder on its recorded frames)") from None
    if (episodes.image_size, episodes.action_dim) != (run_cfg.image_size, run_cfg.action_dim):
        raise UserError(
            f"{run_cfg.data}: {episodes.image_size}x{episodes.image_size} frames and {episodes.action_dim}-D actions, "
            f"but the run was trained on {run_cfg.image_size}x{run_cfg.image_size} and {run_cfg.action_dim}-D"
        )
    torch.set_num_threads(1)
    try:
        check = export_policy(model, run_cfg, state, out, episodes, args.format, gains)
    except ValueError as e:
        raise UserError(str(e)) from None
    except OSError as e:
        raise UserError(f"--out {out}: {e.strerror or type(e).__name__} ({e.filename or out})") from None
    result = {"policy": str(out), "format": args.format, **check}
    error = check["max_abs_error_vs_pytorch"]
    print(
        f"wrote {out}: encoder.{'onnx' if args.format == 'onnx' else 'pt'} + policy.json "
        f"(max |difference| to PyTorch {error:.1e} on {check['frames_checked']} recorded frames)"
    )
    if args.benchmark:
        # the folder was just written by this command, so its TorchScript encoder is trusted
        frames = spread_frames(episodes, 100)
        result.update(benchmark(out, frames, args.seconds, allow_torchscript=args.format == "torchscript"))
        print(
            f"frame -> action on one thread: median {result['median_ms']:.3f} ms, p99 {result['p99_ms']:.3f} ms, "
            f"loop {result['loop_hz']:.0f} Hz over {result['seconds']:.1f} s"
        )
    if args.json:
        write_result(args.json, args.command, stamped(result))
    return 0
