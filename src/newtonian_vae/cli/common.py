"""What every command shares: the help formatter, ``--seed`` and ``--jobs``, and checks of common flags."""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from ..errors import UserError


class Defaults(argparse.ArgumentDefaultsHelpFormatter):
    """Adds ``(default: X)`` only where the help does not state its default and there is one."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, argparse.SUPPRESS) or action.default is False:
            return text
        return super()._get_help_string(action)


def add_seed(p: argparse.ArgumentParser, default: int = 0) -> None:
    p.add_argument("--seed", type=int, default=default, help="random seed")


def add_jobs(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=int, default=1, help="runs at a time, each in a process of its own on one thread")


def data_target(args) -> Path:
    """``--out DIR``'s ``episodes.npz``, refusing a non-directory and, without ``--overwrite``, existing data."""
    out = Path(args.out)
    target = out / "episodes.npz"
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    if target.exists() and not args.overwrite:
        raise UserError(f"--out {out}: already holds episodes.npz (pass --overwrite to replace it)")
    return target


def check_positive(**values) -> None:
    for name, v in values.items():
        if v is not None and v < 1:
            raise UserError(f"--{name.replace('_', '-')} must be at least 1, got {v}")


def check_device(name: str) -> str:
    if name not in ("cpu", "cuda") and not name.startswith("cuda:"):
        raise UserError(f"--device must be cpu or cuda, got {name!r}")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available")
    return name
