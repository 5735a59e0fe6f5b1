"""``nvae``: collect, train, eval, control and demo from the command line.

Every command takes ``--seed``; commands that produce numbers take ``--json PATH``.
User errors print one line (``nvae: error: ...``) and exit with status 2.
"""

from __future__ import annotations

import argparse
import functools
import sys

from .. import __version__, progress
from ..errors import UserError
from ..io import check_output, check_result_file
from . import data, evaluate, experiments, export, imitation, train
from .common import Defaults, FlagError, Parser

_EXAMPLES = """examples:
  nvae demo point_mass                                   collect -> train -> eval -> control, one command
  nvae collect reacher --episodes 200 --steps 100 --seed 1 --out DATA
  nvae train DATA --out RUN --seed 1                     trains, or resumes RUN from its last checkpoint
  nvae eval RUN && nvae control RUN --episodes 50        the latent's figures; P / PID from pixels
  nvae sweep reacher --seeds 3 --first-seed 51 --jobs 2  three training seeds on one data set
  nvae config reacher --preset default --changed        the settings a run gets, and where each comes from
  nvae reproduce --budget quick                          every figure and table of the paper, one report
each command: nvae COMMAND --help"""

# Each command's flags and its handler, in the order `nvae --help` lists them.
_COMMANDS = (
    data.add_collect,
    train.add_train,
    evaluate.add_eval,
    evaluate.add_control,
    evaluate.add_config,
    experiments.add_demo,
    experiments.add_compare,
    experiments.add_sweep,
    imitation.add_imitate,
    experiments.add_reproduce,
    export.add_export,
    data.add_import,
    imitation.add_dmp,
    imitation.add_segment,
)


class _Examples(Defaults, argparse.RawDescriptionHelpFormatter):
    """Defaults as :class:`Defaults`, and the epilog's examples printed line by line."""


def _parser() -> argparse.ArgumentParser:
    # no prefix matching anywhere: `nvae sweep ENV --seed 3` must not be read as `--seeds 3`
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
    for add in _COMMANDS:
        add(sub)
    for command in sub.choices.values():  # every command: bars are drawn only on a terminal anyway
        command.add_argument("--no-progress", action="store_true", help="no progress bars (a log line per epoch stays)")
    return p


def main(argv: list[str] | None = None) -> int:
    try:  # a bad flag or value: one line naming it, before any work
        args = _parser().parse_args(argv)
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
