"""``nvae train``'s setting flags are made from the settings' fields (``configs.setting``): a setting
declared once has its flag, its help with the default it gets, its check when parsed, and its place in
``nvae config`` and in the run's saved config."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields

import pytest

from newtonian_vae.cli import _parser, main
from newtonian_vae.cli.common import FlagError, Parser
from newtonian_vae.cli.train import _SECTIONS, _add_setting_flag, _own_fields, config_from_args
from newtonian_vae.configs import setting


def _flagged():
    return [(section, f) for section, cls in _SECTIONS for f in _own_fields(cls) if f.metadata.get("help")]


def _train_parser():
    return next(a for a in _parser("train")._actions if a.dest == "command").choices["train"]


def test_every_flagged_setting_has_its_flag_and_help_with_its_default():
    options = {o: a for a in _train_parser()._actions for o in a.option_strings}
    assert len(_flagged()) >= 25
    for _, f in _flagged():
        action = options["--" + f.name.replace("_", "-")]
        assert action.help.startswith(f.metadata["help"]) and "(default: " in action.help, f.name
        assert action.default is None  # unset flags leave the environment's and the preset's values


def _given(f) -> tuple[list[str], object]:
    """Flags setting ``f`` to a value other than its default, and that value."""
    flag = "--" + f.name.replace("_", "-")
    if f.metadata["choices"]:
        return [flag, f.metadata["choices"][-1]], f.metadata["choices"][-1]
    if isinstance(f.default, bool):
        return ([f"--no-{flag[2:]}"], False) if f.default else ([flag], True)
    value = 7 if f.default is None else 0.5 if f.metadata["bound"] == "fraction" else f.default + 1
    return [flag, str(value)], value


def test_no_train_flag_but_device_and_seed_has_a_default_that_would_hide_a_preset():
    """A flag not given must be None: a preset's or the environment's value then applies (the
    small-data preset's fixed-newtonian model was overridden by a --model default)."""
    fixed = {"help", "device", "seed", "no_progress"}
    defaults = {a.dest: a.default for a in _train_parser()._actions if a.dest not in fixed}
    assert {d: v for d, v in defaults.items() if v is not None} == {}


def test_a_flag_lands_in_its_section_of_the_run_config(tiny_episodes, tmp_path):
    for section, f in _flagged():
        given, value = _given(f)
        args = _parser("train").parse_args(["train", str(tmp_path / "d.npz"), "--out", str(tmp_path / "r"), *given])
        saved = config_from_args(args, tiny_episodes).to_dict()
        assert saved["newtonian" if section == "codec" else section][f.name] == value, (f.name, given)


def test_nvae_config_lists_every_flagged_setting(capsys):
    assert main(["config", "point_mass"]) == 0
    out = capsys.readouterr().out
    for section, f in _flagged():
        assert f"{'newtonian' if section == 'codec' else section}.{f.name} " in out, f.name


def test_a_new_setting_is_one_field():
    """A field declared with ``setting`` is a flag with its help, its default, and its bound checked."""

    @dataclass
    class Section:
        dummy_rate: float = setting(0.5, "a setting no code has yet", bound="fraction")

    p = Parser(prog="nvae train")
    _add_setting_flag(p, "train", fields(Section)[0])
    assert "a setting no code has yet (default: 0.5)" in p.format_help()
    assert p.parse_args(["--dummy-rate", "0.75"]).dummy_rate == 0.75
    with pytest.raises(FlagError, match=r"^--dummy-rate must be in \[0, 1\), got 1$"):
        p.parse_args(["--dummy-rate", "1"])
    assert isinstance(p, argparse.ArgumentParser)
