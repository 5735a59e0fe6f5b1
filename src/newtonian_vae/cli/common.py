"""What every command shares: the parser class, the help formatter, ``--seed`` and ``--jobs``, and the
validators of numeric flags (argparse ``type=``: a bad value is refused in one line naming the flag,
exit status 2, before any work)."""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

from ..errors import UserError
from .commands import COMMANDS


class Defaults(argparse.ArgumentDefaultsHelpFormatter):
    """Adds ``(default: X)`` only where the help does not state its default and there is one."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, argparse.SUPPRESS) or action.default is False:
            return text
        return super()._get_help_string(action)


class FlagError(UserError):
    """A flag argparse refused: ``prog`` is the command (``nvae train``) that prints it."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog = prog


def command(sub, name: str, **kwargs) -> argparse.ArgumentParser:
    """The parser of command ``name``, with its line of ``nvae --help`` from :data:`COMMANDS`."""
    return sub.add_parser(name, help=COMMANDS[name].help, formatter_class=Defaults, **kwargs)


class Parser(argparse.ArgumentParser):
    """argparse's parser, whose errors are one line (no usage block) raised as :class:`FlagError` for
    ``main`` to print with exit status 2; a validator's ``argument --seed: must ...`` reads ``--seed must ...``."""

    def error(self, message: str):
        message = re.sub(r"^argument (\S+): (must|is now) ", r"\1 \2 ", " ".join(message.split()))
        raise FlagError(self.prog, message)


class _Renamed(argparse.Action):
    """A flag's old spelling: refused in one line naming the new one, whatever value follows."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        super().__init__(option_strings, argparse.SUPPRESS, nargs="*", help=argparse.SUPPRESS, default=None)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        raise argparse.ArgumentError(self, f"is now {self.new} (renamed in 0.2: one meaning per flag name)")


def renamed(p: argparse.ArgumentParser, old: str, new: str) -> None:
    """Refuse ``old``, a flag of an earlier release that another command uses in another sense, naming ``new``."""
    p.add_argument(old, action=_Renamed, new=new)


SEED_LIMIT = 2**32  # numpy's legacy seeding, Gymnasium's resets and torch all take seeds in [0, 2^32)


def _shown(text: str) -> str:
    """``text`` as typed where it is a plain token, else quoted (empty, spaces, control characters)."""
    return text if text and text.isprintable() and not any(c.isspace() for c in text) else repr(text)


def _validator(name: str, parse, ok, phrase: str, kind: str):
    """An argparse ``type=``: ``parse(text)`` (refused with ``must be {kind}`` where it raises), then
    ``ok(value)`` (refused with ``phrase``, ``must ...``)."""

    def check(text: str):
        try:
            value = parse(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be {kind}, got {_shown(text)}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"{phrase}, got {_shown(text)}")
        return value

    check.__name__ = name
    return check


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(text)
    return value


def _list(parse, text: str) -> list:
    """``"1,2,3"`` -> ``[parse("1"), ...]``; an empty part is refused."""
    return [parse(v) for v in text.split(",")]


_WHOLE, _NUMBER = "a whole number", "a finite number"


def int_at_least(low: int):
    return _validator(f"int_at_least_{low}", int, lambda v: v >= low, f"must be at least {low}", _WHOLE)


positive_int = _validator("positive_int", int, lambda v: v >= 1, "must be at least 1", _WHOLE)
nonneg_int = _validator("nonneg_int", int, lambda v: v >= 0, "must not be negative", _WHOLE)
seed_int = _validator("seed_int", int, lambda v: 0 <= v < SEED_LIMIT, "must be in [0, 2^32)", _WHOLE)
positive_float = _validator("positive_float", _finite, lambda v: v > 0, "must be positive", _NUMBER)
positive_seconds = _validator(
    "positive_seconds", _finite, lambda v: v > 0, "must be a positive number of seconds", "a positive number of seconds"
)
nonneg_float = _validator("nonneg_float", _finite, lambda v: v >= 0, "must not be negative", _NUMBER)
unit_fraction = _validator("unit_fraction", _finite, lambda v: 0 <= v < 1, "must be in [0, 1)", _NUMBER)
image_size = _validator(  # the encoder halves a frame 4 times
    "image_size",
    int,
    lambda v: v >= 16 and v % 16 == 0,
    "must be a positive multiple of 16 (the encoder halves it 4 times)",
    _WHOLE,
)
counts_list = _validator(
    "counts_list",
    lambda t: sorted(set(_list(int, t))),
    lambda v: min(v) >= 1,
    "must be positive counts",
    "comma-separated whole numbers",
)
distances_list = _validator(
    "distances_list",
    lambda t: _list(_finite, t),
    lambda v: min(v) >= 0,
    "must be distances >= 0",
    "comma-separated distances in metres",
)
coordinates_list = _validator(
    "coordinates_list",
    lambda t: tuple(_list(int, t)),
    lambda v: min(v) >= 0 and len(set(v)) == len(v),
    "must be latent coordinates >= 0, each once",
    "comma-separated latent coordinates",
)
_count = _validator("components", int, lambda v: v >= 1, "must be at least 1", "a number or 'auto'")


def components(text: str) -> int:
    """``auto`` (0: the count is chosen by held-out likelihood) or a count of at least 1."""
    return 0 if text == "auto" else _count(text)


def gains(text: str):
    """``K_p[,K_i,K_d]`` -> :class:`PIDGains`, each gain finite and >= 0."""
    from ..control.pid import PIDGains

    try:
        return PIDGains.parse(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix("--gains ")) from None


def add_seed(p: argparse.ArgumentParser, default: int = 0, flag: str = "--seed", help: str = "random seed") -> None:
    p.add_argument(flag, type=seed_int, default=default, help=f"{help}, in [0, 2^32)")


def check_seeds(flag: str, first: int, count: int) -> None:
    """Seeds ``first, ..., first + count - 1`` all below 2^32."""
    if first + count > SEED_LIMIT:
        last = first + count - 1
        raise UserError(f"{flag} {first} with --seed-count {count}: the last seed, {last}, is past 2^32 - 1")


def add_jobs(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--jobs", type=positive_int, default=1, help="runs at a time, each in a process of its own on one thread"
    )


#: A Slurm partition, or a comma-separated list of them (sbatch --partition).
partition_name = _validator(
    "partition_name",
    str,
    lambda v: re.fullmatch(r"[\w.-]+(,[\w.-]+)*", v) is not None,
    "must be a Slurm partition name (letters, digits, _ . -; several separated by commas)",
    "a name",
)
#: The flags of ``--launcher slurm`` (flag, dest).
SLURM_FLAGS = (
    ("--partition", "partition"),
    ("--gpus-per-run", "gpus_per_run"),
    ("--time-limit", "time_limit"),
    ("--slurm-folder", "slurm_folder"),
)


def add_launcher(p: argparse.ArgumentParser) -> None:
    """``--launcher`` and the Slurm flags it takes (read by :func:`launcher_of`)."""
    from ..jobs import LAUNCHERS, MAX_TIMEOUTS

    p.add_argument(
        "--launcher",
        choices=LAUNCHERS,
        default="local",
        help="where the runs go: local (this process, or --jobs workers), slurm (one Slurm job per run, "
        "requeued from its checkpoint when preempted), submitit-local (one job per run as a process here)",
    )
    p.add_argument("--partition", type=partition_name, default=None, help="--launcher slurm: the partition "
                   "(default: the cluster's)")  # fmt: skip
    p.add_argument("--gpus-per-run", type=nonneg_int, default=None, help="--launcher slurm: GPUs per job (default: 0)")
    p.add_argument(
        "--time-limit",
        type=positive_int,
        default=None,
        metavar="MINUTES",
        help=f"--launcher slurm: minutes per job (default: 60); a run still training then goes on from its "
        f"checkpoint in a requeued job, up to {MAX_TIMEOUTS} times",
    )
    p.add_argument(
        "--slurm-folder",
        type=Path,
        default=None,
        help="--launcher slurm: the jobs' logs (default: jobs/ in the experiment's --out)",
    )


def launcher_of(args):
    """The :class:`~newtonian_vae.jobs.Launcher` of ``--launcher`` and its flags (``None``: local), refusing
    in one line, before any work, the Slurm flags without ``--launcher slurm``, ``--jobs`` with a job engine,
    ``--device cuda`` on Slurm without ``--gpus-per-run``, and ``--launcher slurm`` where sbatch or srun is absent."""
    import shutil

    from ..jobs import Launcher

    given = [flag for flag, dest in SLURM_FLAGS if getattr(args, dest) is not None]
    if given and args.launcher != "slurm":
        raise UserError(f"{given[0]} is for --launcher slurm (this is --launcher {args.launcher})")
    if args.launcher == "local":
        return None
    if args.jobs != 1:
        raise UserError(f"--jobs is for --launcher local; --launcher {args.launcher} runs every run as a job at once")
    if args.launcher == "submitit-local":
        return Launcher("submitit-local")
    gpus, device = args.gpus_per_run or 0, getattr(args, "device", "cpu")
    if device.startswith("cuda") and gpus == 0:
        raise UserError(f"--device {device} with --launcher slurm needs --gpus-per-run 1 (or more)")
    missing = [tool for tool in ("sbatch", "srun") if shutil.which(tool) is None]
    if missing:
        raise UserError(f"--launcher slurm: no {missing[0]} on this machine's PATH; run from a Slurm login node")
    return Launcher("slurm", args.slurm_folder, args.partition, gpus, args.time_limit or 60)


def data_target(args) -> Path:
    """``--out DIR``'s ``episodes.npz``, refusing a non-directory and, without ``--overwrite``, existing data."""
    out = Path(args.out)
    target = out / "episodes.npz"
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    if target.exists() and not args.overwrite:
        raise UserError(f"--out {out}: already holds episodes.npz (pass --overwrite to replace it)")
    if target.exists():  # --overwrite replaces only a data set nvae wrote, never a file of the user's
        from ..data.episodes import load

        try:
            load(target, mmap=True)
        except UserError:
            raise UserError(
                f"--out {out}: its episodes.npz is not a data set nvae wrote; not replacing it, even with --overwrite"
            ) from None
    return target


def launcher_argv(args) -> tuple[str, ...]:
    """``--launcher`` and its flags as given (for a child ``nvae compare``; none for ``local``)."""
    if args.launcher == "local":
        return ()
    flags = [(flag, getattr(args, dest)) for flag, dest in SLURM_FLAGS if getattr(args, dest) is not None]
    return ("--launcher", args.launcher, *(w for flag, value in flags for w in (flag, str(value))))


def check_device(name: str, here: bool = True) -> str:
    """``name`` if it is cpu or cuda[:N], and (``here``: the runs are made on this machine) one that is present."""
    if name not in ("cpu", "cuda") and not name.startswith("cuda:"):
        raise UserError(f"--device must be cpu or cuda, got {name!r}")
    if not here:
        return name
    import torch

    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available")
    return name
