"""The command table: ``nvae --help`` reads it without importing PyTorch, and it names every command's module."""

from __future__ import annotations

import subprocess
import sys

import pytest

from newtonian_vae.cli import _parser
from newtonian_vae.cli.commands import COMMANDS


def _modules_after(argv: list[str]) -> set[str]:
    code = (
        "import sys\nfrom newtonian_vae.cli import main\n"
        f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        "print(' '.join(sorted(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(out.split())


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["no-such-command"]])
def test_top_level_help_imports_no_torch_nor_any_command(argv):
    loaded = _modules_after(argv)
    assert "torch" not in loaded and "matplotlib" not in loaded and "mujoco" not in loaded
    assert not {f"newtonian_vae.cli.{c.module}" for c in COMMANDS.values()} & loaded


LIGHT = list(COMMANDS)


def test_a_commands_help_reads_the_settings_without_torch():
    """Every command's flags and defaults come from modules that import no PyTorch: its handler
    imports what the work needs."""
    code = (
        "import sys\nfrom newtonian_vae.cli import _parser\n"
        f"for name in {LIGHT!r}:\n    _parser(name)\n"
        "print(' '.join(sorted(sys.modules)))"
    )
    loaded = set(
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    )
    assert "newtonian_vae.configs" in loaded and {f"newtonian_vae.cli.{COMMANDS[n].module}" for n in LIGHT} <= loaded
    assert not {"torch", "matplotlib", "mujoco"} & loaded


def test_a_command_builds_its_own_module_only():
    loaded = _modules_after(["segment", "--help"])
    assert "newtonian_vae.cli.imitation" in loaded
    assert not {"newtonian_vae.cli.evaluate", "newtonian_vae.cli.export", "newtonian_vae.cli.train"} & loaded


def test_every_command_of_the_table_is_built_with_its_line_and_a_handler():
    sub = next(a for a in _parser()._actions if a.dest == "command")
    assert list(sub.choices) == list(COMMANDS)
    shown = {a.dest: a.help for a in sub._choices_actions}
    for name, command in COMMANDS.items():
        assert shown[name] == command.help
        assert sub.choices[name].get_default("handler") is not None, name


def test_only_one_command_parses_as_the_full_parser():
    argv = ["control", "RUN", "--episodes", "7", "--gains", "8,2,0.5"]
    assert vars(_parser("control").parse_args(argv)) == vars(_parser().parse_args(argv))
