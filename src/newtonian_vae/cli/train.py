"""``nvae train``: its flags, and the run's settings resolved from them (:func:`settings.resolve`)."""

from __future__ import annotations

import argparse
import os
from dataclasses import fields, is_dataclass, replace
from pathlib import Path

from ..configs import ALL_MODELS, CodecConfig, NewtonianConfig, TrainConfig
from ..data.episodes import Episodes, load
from ..io import write_result
from ..presets import ENV_SETTINGS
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
    """``--model``, then a flag for each setting of the training, NewtonianVAE and codec sections that
    declares one (:func:`configs.setting`), then ``--device``, ``--json`` and ``--seed``."""
    # None when not given, so that a preset's model (small-data: fixed-newtonian) is not overridden
    t.add_argument("--model", default=None, choices=ALL_MODELS, help="latent model (default: newtonian)")
    for section, cls in _SECTIONS:
        for f in _own_fields(cls):
            if f.metadata.get("help") is not None:
                _add_setting_flag(t, section, f)
    t.add_argument("--device", default=TrainConfig().device, help="cpu or cuda")
    t.add_argument("--json", type=Path, help="also write the training summary here (epochs, seconds, warnings)")
    add_seed(t)


# The sections whose settings `nvae train` has flags for; a later section's field wins a shared name
# (the codec's fields, which every model gets, over NewtonianConfig's inherited copies).
_SECTIONS = (("train", TrainConfig), ("newtonian", NewtonianConfig), ("codec", CodecConfig))

_BOUNDS = {
    ("int", "positive"): positive_int,
    ("int", "nonneg"): nonneg_int,
    ("float", "positive"): positive_float,
    ("float", "nonneg"): nonneg_float,
    ("float", "fraction"): unit_fraction,
}


def _own_fields(cls):
    """``cls``'s fields less those it inherits from another section (NewtonianConfig's codec fields)."""
    inherited = {f.name for base in cls.__mro__[1:] if is_dataclass(base) for f in fields(base)}
    return [f for f in fields(cls) if f.name not in inherited]


def _add_setting_flag(t: argparse.ArgumentParser, section: str, f) -> None:
    """``--NAME`` for setting ``section.NAME``: its parser from the field's type and bound, its help
    with the default it gets where no flag is given (the environment's, where one sets it)."""
    kind = f.type.split("|")[0].strip()  # "float | None": a float, None meaning unset
    key = f"{section}.{f.name}"
    default = "none" if f.default is None else f.default
    by_env = any(key in settings for settings in ENV_SETTINGS.values())
    shown = f"the environment's setting, else {default}" if by_env else f"{default}"
    kwargs: dict = {"help": f"{f.metadata['help']} (default: {shown})", "default": None}
    if kind == "bool":
        kwargs["action"] = argparse.BooleanOptionalAction
    elif f.metadata["choices"]:
        kwargs["choices"] = f.metadata["choices"]
    else:
        bound = f.metadata["bound"]
        if bound is not None and bound.startswith("at_least_"):
            kwargs["type"] = int_at_least(int(bound.removeprefix("at_least_")))
        else:
            kwargs["type"] = _BOUNDS[(kind, bound)]
    t.add_argument("--" + f.name.replace("_", "-"), **kwargs)


def _train_flag_keys() -> dict[str, str]:
    """Each ``nvae train`` flag's setting: ``model``, ``codec.NAME`` (an encoder / decoder field,
    which every model gets), else ``newtonian.NAME`` or ``train.NAME``."""
    keys = {"model": "model"}
    for section, cls in _SECTIONS:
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
