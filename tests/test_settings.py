"""One place resolves a run's settings: defaults < environment < preset < flags < --set, each
value's source recorded."""

import json

import pytest

from newtonian_vae.cli import main as nvae
from newtonian_vae.errors import UserError
from newtonian_vae.presets import ENV_SETTINGS, PRESETS
from newtonian_vae.settings import resolve


def _resolve(env="reacher", **kw):
    return resolve(env=env, dt=0.1, action_dim=2, image_size=64, data="d", **kw)


def test_layers_merge_in_order_and_each_value_names_its_source():
    r = _resolve(preset="default", flags={"train.restarts": 1}, overrides={"train.restarts": "2", "train.lr": "1e-3"})
    cfg, src = r.config, r.sources
    assert cfg.newtonian.transition_std == 0.03 and src["newtonian.transition_std"] == "environment reacher"
    assert cfg.train.epochs == PRESETS["reacher"]["default"].epochs and src["train.epochs"] == "preset default"
    assert cfg.train.restarts == 2 and src["train.restarts"] == "--set"  # --set over the flag over the env
    assert cfg.train.lr == 1e-3 and "train.batch_size" not in src  # untouched: the default
    assert cfg.sources == src  # written into the run's config.json
    # a codec setting reaches every model's codec, so compared models share it
    assert {cfg.newtonian.decoder_std, cfg.e2c.decoder_std, cfg.vae.decoder_std} == {0.3}


def test_a_flag_given_at_its_default_value_still_beats_the_preset():
    assert _resolve(preset="small-data").config.train.epochs == 300
    r = _resolve(preset="small-data", flags={"train.epochs": 16, "model": "newtonian"})
    assert r.config.train.epochs == 16 and r.config.model == "newtonian" and r.sources["train.epochs"] == "flag"
    assert _resolve(preset="small-data").config.newtonian.action_gain_init == pytest.approx(0.1**2)


def test_bad_values_name_the_flag_or_set_item_that_gave_them():
    with pytest.raises(UserError, match=r"^--set newtonian.transition_std=-1.0: model.transition_std must be positive"):
        _resolve(overrides={"newtonian.transition_std": "-1"})
    with pytest.raises(UserError, match=r"^--transition-std must be positive"):
        _resolve(flags={"newtonian.transition_std": -1.0})
    with pytest.raises(UserError, match="unknown setting"):
        _resolve(overrides={"train.nope": "1"})
    with pytest.raises(UserError, match="--preset must be one of default, tiny, small-data for reacher"):
        _resolve(preset="huge")


def test_nvae_config_prints_every_setting_with_its_source(tmp_path, capsys):
    assert nvae(["config", "reacher", "--preset", "default", "--json", str(tmp_path / "c.json")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "settings of a newtonian run on reacher, preset default"
    row = next(line.split() for line in lines if line.split()[0] == "newtonian.transition_warmup")
    assert row == [
        "newtonian.transition_warmup",
        ENV_SETTINGS["reacher"]["newtonian.transition_warmup"],
        "environment",
        "reacher",
    ]
    settings = json.loads((tmp_path / "c.json").read_text())["settings"]
    assert settings["train.epochs"] == {"value": 60, "source": "preset default"}
    assert settings["train.lr"]["source"] == "default"
    assert nvae(["config", "moon"]) == 2 and "unknown environment 'moon'" in capsys.readouterr().err


@pytest.mark.parametrize("size, grid", [(64, 8), (96, 12), (128, 16)])
def test_the_decoders_grid_follows_the_image_size_unless_set(size, grid):
    cfg = resolve(env="fetch", dt=0.1, action_dim=4, image_size=size, data="d").config
    assert cfg.newtonian.broadcast_grid == cfg.e2c.broadcast_grid == cfg.vae.broadcast_grid == grid


def test_a_grid_that_cannot_be_doubled_to_the_image_size_is_refused_in_one_line():
    refused = r"codec.broadcast_grid 8: 96 x 96 frames need a grid .*codec.broadcast_grid=12"
    with pytest.raises(UserError, match=refused):
        resolve(env="fetch", dt=0.1, action_dim=4, image_size=96, data="d", overrides={"codec.broadcast_grid": "8"})


@pytest.mark.parametrize("stock, env", [("fetch_stock", "fetch"), ("reacher_stock", "reacher")])
def test_a_stock_arm_is_one_name_away_with_its_environments_settings(stock, env, tmp_path, capsys):
    """The stock arm changes the physics only: the same presets and settings, and ``nvae config``
    says which arm a run gets."""
    from newtonian_vae.pipeline import get_preset

    assert get_preset(stock, "default") == PRESETS[env]["default"]
    rows = {k: v for k, v, _ in _resolve(env=stock, preset="default").rows()}
    assert rows == {k: v for k, v, _ in _resolve(env=env, preset="default").rows()}
    assert nvae(["config", stock, "--json", str(tmp_path / "s.json")]) == 0
    assert nvae(["config", env, "--json", str(tmp_path / "e.json")]) == 0
    out = capsys.readouterr().out.splitlines()
    shown = {line.split(",")[0].split()[-1]: line for line in out if line.startswith("  environment ")}
    assert f"{env}'s presets and settings" in shown[stock] and f"the stock arm: {stock}" in shown[env]
    s, e = (json.loads((tmp_path / f"{n}.json").read_text()) for n in "se")
    values = {name: {k: v["value"] for k, v in c["settings"].items()} for name, c in (("s", s), ("e", e))}
    assert s["environment"]["profile"] == env and values["s"] == values["e"]
    if env == "fetch":
        assert "torso free, no roll spring" in s["environment"]["departures"]
        assert "torso held" in e["environment"]["departures"] and e["environment"]["revision"] == 3
