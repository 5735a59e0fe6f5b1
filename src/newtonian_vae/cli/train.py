"""``nvae train``: its flags, and the run's settings resolved from them (:func:`settings.resolve`)."""

from __future__ import annotations

import argparse
import os
from dataclasses import fields, replace
from pathlib import Path

from ..configs import ALL_MODELS, CodecConfig, NewtonianConfig, TrainConfig
from ..data.episodes import Episodes, load
from ..io import write_result
from ..provenance import stamped
from ..settings import resolve
from .common import (
    add_seed,
    check_device,
    command,
    int_at_least,
    nonneg_float,
    nonneg_int,
    positive_float,
    positive_int,
    unit_fraction,
)


def add_train(sub) -> None:
    t = command(sub, "train")
    t.add_argument("data", type=Path, help="episodes.npz, or a directory holding one")
    t.add_argument("--out", required=True, type=Path, help="run directory; an existing run is resumed")
    t.add_argument(
        "--preset",
        help="a named profile over the environment's settings (see nvae config ENV --preset P): default or tiny "
        "(the budget's epochs and KL schedule, as nvae demo uses), or small-data (Appendix B's PR2 settings: fixed "
        "transition A = 0, B = 0, C = 1, KL(q || N(0, 1)) at weight 1, batches of 20 frames, the last 100 + 100 "
        "frames of every episode held out for validation and test, 300 epochs); flags given win "
        "(default: none, the settings' defaults and the environment's)",
    )
    add_train_args(t)
    t.set_defaults(handler=train)


def add_train_args(t: argparse.ArgumentParser) -> None:
    tc, nc = TrainConfig(), NewtonianConfig()

    t.add_argument("--model", default="newtonian", choices=ALL_MODELS, help="latent model")
    t.add_argument("--epochs", type=positive_int, default=tc.epochs, help="passes over the data")
    t.add_argument("--minutes", type=positive_float, default=None, help="wall-clock cap, checked after each epoch")
    t.add_argument("--batch-size", type=positive_int, default=tc.batch_size, help="windows per batch")
    t.add_argument("--window", type=int_at_least(4), default=tc.window, help="frames per window")
    t.add_argument("--lr", type=positive_float, default=tc.lr, help="Adam learning rate")
    t.add_argument("--kl-start", type=nonneg_float, default=tc.kl_start, help="epoch where KL annealing starts")
    t.add_argument("--kl-end", type=nonneg_float, default=tc.kl_end, help="epoch where the KL weight reaches 1")
    t.add_argument(
        "--kl-low",
        type=nonneg_float,
        default=None,
        help=f"KL weight before --kl-start (default: the environment's setting, else {tc.kl_low})",
    )
    t.add_argument(
        "--restarts",
        type=nonneg_int,
        default=None,
        help=f"start again with a new seed, at most this many times, when the run fails the early check "
        f"(default: the environment's setting, else {tc.restarts})",
    )
    t.add_argument(
        "--reflect-flipped",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="at the early check, mirror a latent axis that the action moves the wrong way "
        f"(default: the environment's setting, else {tc.reflect_flipped})",
    )
    t.add_argument(
        "--restart-epoch", type=positive_int, default=tc.restart_epoch, help="epoch after which the early check runs"
    )
    t.add_argument(
        "--starts",
        type=positive_int,
        default=None,
        help="train this many starts to --select-epoch and continue the one whose decoder uses its latent most "
        f"(no true state needed; default: the environment's setting, else {tc.starts}: one run)",
    )
    t.add_argument(
        "--select-epoch",
        type=positive_int,
        default=tc.select_epoch,
        help="epoch at which one of the --starts is chosen",
    )
    t.add_argument(
        "--restart-weak-ratio",
        type=unit_fraction,
        default=None,
        help="at the early check, restart when the action moves an axis less than this fraction of the strongest "
        f"axis (default: the environment's setting, else {tc.restart_weak_ratio}: off)",
    )
    t.add_argument("--encoder", default=nc.encoder, choices=["conv", "keypoints"], help="encoder network")
    t.add_argument("--decoder", default=nc.decoder, choices=["broadcast", "deconv"], help="decoder network")
    t.add_argument(
        "--decoder-std",
        type=positive_float,
        default=None,
        help=f"std of p(I | x) (default: the environment's setting, else {nc.decoder_std})",
    )
    t.add_argument(
        "--transition-std",
        type=positive_float,
        default=None,
        help=f"std of the transition prior (default: the environment's setting, else {nc.transition_std})",
    )
    t.add_argument(
        "--horizon",
        type=positive_int,
        default=nc.horizon,
        help=f"prediction steps in the ELBO (default: {nc.horizon}, Appendix B; needs --window >= 2 + horizon)",
    )
    t.add_argument(
        "--action-gain-init",
        type=nonneg_float,
        default=None,
        help="initial dt^2 C, latent units per unit action per step (0: PyTorch's default init; "
        f"default: the environment's setting, else {nc.action_gain_init})",
    )
    t.add_argument(
        "--action-gain-min",
        type=nonneg_float,
        default=None,
        help=f"floor on dt^2 C (default: the environment's setting, else {nc.action_gain_min}: none)",
    )
    t.add_argument(
        "--transition-warmup",
        type=nonneg_int,
        default=None,
        help="epochs at the start during which A, B, C stay at 0, -1 and --action-gain-init / dt^2 "
        f"(default: the environment's setting, else {nc.transition_warmup}: none)",
    )
    t.add_argument(
        "--standard-normal-kl", type=nonneg_float, default=nc.standard_normal_kl, help="weight of KL(q||N(0,1))"
    )
    t.add_argument(
        "--val-frames",
        type=nonneg_int,
        default=tc.val_frames,
        help="frames at the end of every episode held out for a validation ELBO each epoch",
    )
    t.add_argument(
        "--test-frames",
        type=nonneg_int,
        default=tc.test_frames,
        help="frames after the validation frames left out of training for scoring",
    )
    t.add_argument(
        "--channels-last",
        default=None,
        action=argparse.BooleanOptionalAction,
        help="run the convolutions in channels-last memory format: faster on CPU, the same run to float rounding "
        f"only, not bit for bit (default: {tc.channels_last})",
    )
    t.add_argument("--device", default=tc.device, help="cpu or cuda")
    t.add_argument("--json", type=Path, help="also write the training summary here (epochs, seconds, warnings)")
    add_seed(t)
    # A flag not given is None, so that settings.resolve can tell `--epochs 16` from no flag (a preset
    # or the environment's setting then applies); the help still shows the built-in default.
    for action in t._actions:
        if action.dest in ("device", "seed", "help", "data", "out", "preset") or action.default is None:
            continue
        if "default" not in (action.help or ""):
            action.help = f"{action.help} (default: {action.default})"
        action.default = None


def _train_flag_keys() -> dict[str, str]:
    """Each ``nvae train`` flag's setting: ``model``, ``codec.NAME`` (an encoder / decoder field,
    which every model gets), else ``newtonian.NAME`` or ``train.NAME``."""
    keys = {"model": "model"}
    for section, cls in (("train", TrainConfig), ("newtonian", NewtonianConfig), ("codec", CodecConfig)):
        keys |= {f.name: f"{section}.{f.name}" for f in fields(cls)}  # later sections win: codec over newtonian
    return keys


def config_from_args(args, episodes: Episodes):
    """``nvae train``'s config: the defaults, the environment's settings, ``--preset`` and the flags
    given, in that order (:func:`settings.resolve`)."""
    keys = _train_flag_keys()
    flags = {keys[dest]: value for dest, value in vars(args).items() if dest in keys and value is not None}
    flags["train.device"] = check_device(args.device)
    return resolve(
        env=episodes.env,
        dt=episodes.dt,
        action_dim=episodes.action_dim,
        image_size=episodes.image_size,
        data=str(Path(args.data).resolve()),
        preset=getattr(args, "preset", None),
        flags=flags,
    ).config


def _distributed(device: str) -> tuple[int, int]:
    """Join the process group that ``torchrun`` describes in the environment (gloo on CPU, NCCL on
    GPUs, one GPU per local rank); ``(rank, world size)``, ``(0, 1)`` without torchrun."""
    import torch.distributed as dist

    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1 or dist.is_initialized():
        return (dist.get_rank(), dist.get_world_size()) if dist.is_initialized() else (0, 1)
    dist.init_process_group("nccl" if device.startswith("cuda") else "gloo")
    return dist.get_rank(), world


def train(args: argparse.Namespace) -> int:
    import torch.distributed as dist

    from ..workflow import run_training

    episodes = load(args.data, mmap=True)  # frames read in place: data sets larger than memory
    fresh = config_from_args(args, episodes)
    rank, world = _distributed(fresh.train.device)
    if world > 1 and fresh.train.device.startswith("cuda"):
        fresh = replace(fresh, train=replace(fresh.train, device=f"cuda:{os.environ.get('LOCAL_RANK', '0')}"))
    out = Path(args.out)
    try:
        model, summary = run_training(out, episodes, fresh, progress=not args.no_progress and rank == 0, rank=rank)
    finally:
        if world > 1:
            dist.destroy_process_group()
    if rank != 0:
        return 0
    if world > 1:
        print(f"trained on {world} processes (torch.distributed, {'nccl' if 'cuda' in fresh.train.device else 'gloo'})")
    print(model.describe())
    fps = summary["frames_per_s"]
    print(
        f"trained {out} to epoch {summary['epochs']} in {summary['seconds']:.0f} s"
        + (f" ({fps:.0f} frames/s)" if fps else "")
    )
    for w in summary["warnings"]:
        print(f"warning: {w}")
    if args.json:
        write_result(args.json, args.command, stamped({"run": str(out), **summary}))
    return 0
