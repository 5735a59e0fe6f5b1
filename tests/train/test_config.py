"""Saved run configs from before a setting was removed: the removed switches at their defaults load
without them, any other value is refused with one line naming the key."""

import json

import pytest

from newtonian_vae.cli import main
from newtonian_vae.errors import UserError
from newtonian_vae.train.config import REMOVED_NEWTONIAN, RunConfig, load_run_config


def _saved_run(path, **newtonian):
    """A run folder whose config.json is this code's with ``newtonian`` keys added, as an older one wrote it."""
    d = RunConfig(data="episodes.npz", env="point_mass", dt=0.5, action_dim=2, image_size=64).to_dict()
    d["newtonian"] |= newtonian
    path.mkdir()
    (path / "config.json").write_text(json.dumps(d))
    return path


def test_a_config_saved_with_the_removed_switches_at_their_defaults_loads_as_todays(tmp_path):
    old = load_run_config(_saved_run(tmp_path / "old", **REMOVED_NEWTONIAN))
    assert old == load_run_config(_saved_run(tmp_path / "new"))


@pytest.mark.parametrize(
    "key, value",
    [
        ("action_gain_per", "spread"),
        ("action_gain_min_spread", 0.01),
        ("transition_std_per", "spread"),
        ("latent_scale_init", True),
        ("damping_max", 1.0),
        ("spread_momentum", 0.9),
        ("velocity_from", "means"),
    ],
)
def test_a_config_saved_with_a_removed_switch_set_is_refused_naming_the_key(tmp_path, capsys, key, value):
    run = _saved_run(tmp_path / "run", **{**REMOVED_NEWTONIAN, key: value})
    with pytest.raises(UserError, match=rf"^{run}/config.json: newtonian\.{key} = .*removed setting"):
        load_run_config(run)
    assert main(["eval", str(run)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and f"newtonian.{key}" in err and "Traceback" not in err
