"""Issue 53's flag defects, each as the user met it: a one-line refusal naming the flag, exit status 2,
before any work (the fuzzing of every flag: test_flags_fuzz.py)."""

import argparse

import pytest

from newtonian_vae.cli import main


def _refusal(capsys, *args) -> str:
    assert main([str(a) for a in args]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err.strip()


@pytest.mark.parametrize("seed", ["-1", str(2**32), str(2**64)])
@pytest.mark.parametrize(
    "command", ["collect point_mass --out {tmp}/data", "train {tmp} --out {tmp}/run", "eval {tmp}"]
)
def test_a_seed_outside_0_to_2_32_is_refused(command, seed, tmp_path, capsys):
    """`--seed -1` gave a traceback from numpy (collect) or trained / evaluated; a seed past 2^32 too."""
    argv = command.format(tmp=tmp_path).split() + ["--seed", seed, "--no-progress"]
    err = _refusal(capsys, *argv)
    assert f"--seed must be in [0, 2^32), got {seed}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_control_seed_and_negative_gains_are_refused_before_the_run_is_read(tmp_path, capsys):
    """`nvae control RUN --gains -1` ran 50 episodes with a negative gain; here RUN does not even exist,
    so the refusal comes before any work."""
    assert "--seed must be in [0, 2^32), got -1" in _refusal(capsys, "control", tmp_path, "--seed", "-1")
    for gains in ("-1", "8,-2,0.5", "8,2,-0.5"):
        err = _refusal(capsys, "control", tmp_path, "--gains", "8", "--gains", gains)
        assert f"--gains must be K_p[,K_i,K_d] numbers, each at least 0, got '{gains}'" in err


def test_export_refuses_a_negative_gain_and_writes_no_policy(tmp_path, capsys):
    """`nvae export --gains -8` wrote a policy.json with K_p = -8."""
    err = _refusal(capsys, "export", tmp_path / "run", "--out", tmp_path / "policy", "--gains", "-8")
    assert "--gains must be K_p[,K_i,K_d] numbers, each at least 0" in err
    assert not (tmp_path / "policy").exists()


def test_config_changed_with_every_setting_at_its_default(capsys, monkeypatch):
    """`nvae config reacher_stock --changed` crashed when no setting differed from the defaults (max() arg
    is an empty sequence); reacher_stock now shares the reacher's settings, so the point mass's are emptied."""
    from newtonian_vae import presets

    monkeypatch.setitem(presets.ENV_SETTINGS, "point_mass", {})
    assert main(["config", "point_mass", "--changed"]) == 0
    assert capsys.readouterr().out.splitlines()[2:] == ["  every setting is at its default"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["compare", "point_mass", "--seed", str(2**32 - 2), "--seed-count", "3"],
            "--seed 4294967294 with --seed-count 3",
        ),
        (["sweep", "point_mass", "--seed", str(2**32 - 1), "--seed-count", "2"], "--seed 4294967295 with"),
        (["sweep", "point_mass", "--data-seed", "-5"], "--data-seed must be in [0, 2^32), got -5"),
        (["compare", "point_mass", "--control-seed", "1e3"], "--control-seed must be a whole number, got 1e3"),
    ],
)
def test_seeds_a_command_derives_stay_below_2_32(argv, message, tmp_path, capsys):
    assert message in _refusal(capsys, *argv, "--out", tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "DATA"], "nvae train: error: the following arguments are required: --out"),
        (["collect", "point_mass", "--out", "D", "--episodes", "0"], "--episodes must be at least 1, got 0"),
        (["collect", "point_mass", "--out", "D", "--steps", "2.5"], "--steps must be a whole number, got 2.5"),
        (["train", "DATA", "--out", "R", "--lr", "nan"], "--lr must be a finite number, got nan"),
        (["train", "DATA", "--out", "R", "--restart-weak-ratio", "1"], "--restart-weak-ratio must be in [0, 1), got 1"),
        (["dmp", "RUN", "--dims", "0,0"], "--dims must be latent coordinates >= 0, each once, got 0,0"),
        (["imitate", "RUN", "DEMOS", "--gail-demos", "10,-1"], "--gail-demos must be positive counts, got 10,-1"),
        (["export", "RUN", "--out", "P", "--seconds=-inf"], "--seconds must be a positive number of seconds"),
        (["segment", "RUN", "--entropy-weight", ""], "--entropy-weight must be a finite number, got ''"),
    ],
)
def test_argparse_errors_are_one_line(argv, message, capsys):
    """argparse printed its usage block above the error; a value is refused in one line naming the flag."""
    assert message in _refusal(capsys, *argv)


def test_a_seed_given_with_set_is_checked_and_a_control_character_is_one_line(capsys):
    """`--set train.seed=-1` was accepted (and failed in training); a line break in --set split the error."""
    assert "--seed must be a whole number in [0, 2^32), got -1" in _refusal(
        capsys, "config", "point_mass", "--set", "train.seed=-1"
    )
    assert "holds a control character or line break" in _refusal(
        capsys, "config", "point_mass", "--set", "train.epochs=\x1e"
    )


def _commands():
    from newtonian_vae.cli import _parser

    return next(a for a in _parser()._actions if a.dest == "command").choices


def _is_list(action) -> bool:
    return action.nargs in ("+", "*") or getattr(action.type, "__name__", "").endswith("_list")


def test_one_meaning_per_flag_name_a_count_is_never_a_list_elsewhere():
    kinds: dict[str, set[bool]] = {}
    for parser in _commands().values():
        for action in parser._actions:
            if action.help is argparse.SUPPRESS:  # an earlier release's spelling, refused
                continue
            for option in action.option_strings:
                kinds.setdefault(option, set()).add(_is_list(action))
    assert {o for o, k in kinds.items() if len(k) > 1} == set()


def test_seed_on_every_command_with_randomness_and_json_on_every_command_with_numbers():
    options = {name: {o for a in p._actions for o in a.option_strings} for name, p in _commands().items()}
    assert {name for name, o in options.items() if "--seed" not in o} == {"config"}  # config draws nothing
    # collect and import write a data set, reproduce a report folder: their results are files in --out
    assert {name for name, o in options.items() if "--json" not in o} == {"collect", "import", "reproduce"}


@pytest.mark.parametrize(
    "argv, new",
    [
        (["compare", "point_mass", "--episodes", "20"], "--train-episodes"),
        (["compare", "point_mass", "--seeds", "3"], "--seed-count"),
        (["sweep", "point_mass", "--seeds", "3"], "--seed-count"),
        (["sweep", "point_mass", "--first-seed", "51"], "--seed"),
        (["imitate", "RUN", "DEMOS", "--demos", "1,10"], "--demo-counts"),
        (["segment", "RUN", "--restarts", "8"], "--fit-starts"),
    ],
)
def test_an_earlier_releases_spelling_is_refused_in_one_line_naming_the_new_one(argv, new, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    old = next(a for a in argv if a.startswith("--"))
    assert err.count("\n") == 1 and f"{old} is now {new} " in err
    assert not (tmp_path / "out").exists()
