"""``nvae``: collect, train, eval, control and demo from the command line.

Every command takes ``--seed``; commands that produce numbers take ``--json PATH``.
User errors print one line (``nvae: error: ...``) and exit with status 2.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import sys

from .. import __version__, progress
from ..errors import UserError
from ..io import check_output, check_result_file
from .commands import COMMANDS
from .common import Defaults, FlagError, Parser

_EXAMPLES = """examples:
  nvae demo point_mass                                   collect -> train -> eval -> control, one command
  nvae collect reacher --episodes 200 --steps 100 --seed 1 --out DATA
  nvae train DATA --out RUN --seed 1                     trains, or resumes RUN from its last checkpoint
  nvae eval RUN && nvae control RUN --episodes 50        the latent's figures; P / PID from pixels
  nvae sweep reacher --seed-count 3 --seed 51 --jobs 2   three training seeds on one data set
  nvae config reacher --preset default --changed        the settings a run gets, and where each comes from
  nvae reproduce --budget quick                          every figure and table of the paper, one report
each command: nvae COMMAND --help"""


class _Examples(Defaults, argparse.RawDescriptionHelpFormatter):
    """Defaults as :class:`Defaults`, and the epilog's examples printed line by line."""


def _parser(only: str | None = None) -> argparse.ArgumentParser:
    """Every command's flags, or, given ``only``, that command's alone (the others listed by name and
    help, which is all ``nvae --help`` shows): a run imports the modules of its own command only."""
    # no prefix matching anywhere: `nvae sweep ENV --control 3` must not be read as `--control-seed 3`
    p = Parser(
        prog="nvae",
        description=__doc__.splitlines()[0],
        epilog=_EXAMPLES,
        formatter_class=_Examples,
        allow_abbrev=False,
    )
    p.add_argument("--version", action="version", version=f"nvae {__version__}")
    sub = p.add_subparsers(
        dest="command",
        required=True,
        metavar="COMMAND",
        parser_class=functools.partial(Parser, allow_abbrev=False),
    )
    for name, (module, help) in COMMANDS.items():
        if only is None or name == only:
            getattr(importlib.import_module(f".{module}", __name__), f"add_{name}")(sub)
        else:
            sub.add_parser(name, help=help)
    for command in sub.choices.values():  # every command: bars are drawn only on a terminal anyway
        command.add_argument("--no-progress", action="store_true", help="no progress bars (a log line per epoch stays)")
    return p


def main(argv: list[str] | None = None) -> int:
    try:  # a bad flag or value: one line naming it, before any work
        argv = sys.argv[1:] if argv is None else list(argv)
        # top-level flags (-h, --version) take no value, so the first other word names the command
        args = _parser(next((a for a in argv if not a.startswith("-")), "")).parse_args(argv)
    except FlagError as e:
        print(f"{e.prog}: error: {e}", file=sys.stderr)
        return 2
    progress.set_enabled(not args.no_progress)
    try:  # an output that cannot be written fails now, not after the work
        for flag, folder in (("out", True), ("json", False)):
            if getattr(args, flag, None) is not None:
                check_output(getattr(args, flag), f"--{flag}", folder)
        if getattr(args, "json", None) is not None:
            check_result_file(args.json, args.command)
        return args.handler(args) or 0
    except UserError as e:
        print(f"nvae {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"nvae {args.command}: interrupted", file=sys.stderr)
        return 130
