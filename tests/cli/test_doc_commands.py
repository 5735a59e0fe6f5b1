"""Every ``nvae`` command the README, docs/usage.md and ``nvae --help``'s examples show parses with the real
parser as written (placeholders such as RUN, DATA, SRC stand for paths; a one-letter placeholder, the
``--epochs E`` of a table, for a number), and a control command described as P / PID runs both."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest

from newtonian_vae.cli import _EXAMPLES, _parser
from newtonian_vae.cli.common import FlagError
from newtonian_vae.control.pid import PIDGains
from newtonian_vae.protocol import DEFAULT_GAINS

ROOT = Path(__file__).resolve().parents[2]


def _bash_lines(text: str):
    """``(line, comment)`` of every line in a bash code block."""
    for block in re.findall(r"^```bash\n(.*?)^```", text, flags=re.S | re.M):
        for line in block.splitlines():
            command, _, comment = line.partition(" #")
            yield command, comment


def _commands():
    """``(where, command text, description)`` of every ``nvae ...`` command in the docs."""
    found = []
    for name in ("README.md", "docs/usage.md"):
        text = (ROOT / name).read_text()
        for line, comment in _bash_lines(text):
            found += [(name, c.strip(), comment) for c in line.split("&&") if c.strip().startswith("nvae ")]
        if name == "docs/usage.md":  # the table of commands: a code span per command, then what it does
            for row in re.findall(r"^\|(.*)\|$", text, flags=re.M):
                spans = re.findall(r"`(nvae [^`]+)`", row.split(" | ")[0])
                found += [(f"{name} (table)", s, row) for s in spans]
    for line in _EXAMPLES.splitlines():
        command, _, description = line.strip().partition("  ")
        found += [("nvae --help", c.strip(), description) for c in command.split("&&") if c.strip().startswith("nvae ")]
    return found


def _variants(command: str) -> list[list[str]]:
    """The argv a documented command stands for: without its ``[optional]`` parts and with all of them,
    each ``a|b`` alternative in turn."""
    command = command.replace("\\|", "|")
    forms = {re.sub(r"\s*\[[^\]]*\]", "", command), re.sub(r"[\[\]]", "", command)}
    out = []
    for form in sorted(forms):
        tokens = form.split()[1:]
        tokens = [
            _placeholder(tokens[0], tokens[i - 1]) if re.fullmatch(r"[A-Z]", t) else t for i, t in enumerate(tokens)
        ]
        choices = [t.split("|") if "|" in t and not t.startswith("-") else [t] for t in tokens]
        for k in range(max(len(c) for c in choices)):
            out.append([c[min(k, len(c) - 1)] for c in choices])
    return [list(v) for v, _ in itertools.groupby(sorted(out))]


def _placeholder(command: str, flag: str) -> str:
    """A value for ``FLAG X``: the flag's first choice, else 16 (a count, a seed, a multiple of 16)."""
    sub = next(a for a in _parser()._actions if a.dest == "command").choices[command]
    action = next(a for a in sub._actions if flag in a.option_strings)
    return action.choices[0] if action.choices else "16"


COMMANDS = _commands()


def test_the_docs_show_commands():
    where = {w.split(" ")[0] for w, _, _ in COMMANDS}
    assert where == {"README.md", "docs/usage.md", "nvae"} and len(COMMANDS) >= 30


@pytest.mark.parametrize("where, command, description", COMMANDS, ids=[c for _, c, _ in COMMANDS])
def test_each_documented_command_parses(where, command, description):
    for argv in _variants(command):
        try:
            args = _parser().parse_args(argv)
        except FlagError as e:
            pytest.fail(f"{where}: `{command}` as `nvae {' '.join(argv)}`: {e}")
        if args.command == "control" and re.search(r"\bP ?/ ?PID\b|P-only", description):
            gains = args.gains or [PIDGains.parse(g) for g in DEFAULT_GAINS]
            labels = {g.label() for g in gains}
            assert labels == {"P", "PID"}, f"{where}: `{command}` is described as P and PID but runs {labels}"
