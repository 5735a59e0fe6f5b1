"""The imitation commands' flags repeat their settings' defaults (their parsers load no PyTorch, the
settings' classes do): each flag's default is held equal to its dataclass field here, and the
deliberate differences are named."""

from __future__ import annotations

import pytest

from newtonian_vae.cli import _parser
from newtonian_vae.imitation.dmp import DMPConfig
from newtonian_vae.imitation.gail import GAILConfig
from newtonian_vae.imitation.lstm import LSTMConfig
from newtonian_vae.imitation.mdn import MDNConfig
from newtonian_vae.imitation.path_following import PathConfig
from newtonian_vae.imitation.table import METHODS, ImitateConfig

# (command, its positional arguments) -> {parsed argument: the setting it fills, at its default}
FLAGS = {
    ("imitate", ("RUN", "DEMOS")): {
        "demos": ImitateConfig().demos,
        "methods": ",".join(METHODS),
        "rollouts": ImitateConfig().rollouts,
        "components": MDNConfig().components,
        "gate": MDNConfig().gate,
        "gain": MDNConfig().gain,
        "entropy_weight": MDNConfig().entropy_weight,
        "lstm_iterations": LSTMConfig().iterations,
        "lstm_lr": LSTMConfig().lr,
        "lstm_input_noise": LSTMConfig().input_noise,
        "gail_episodes": GAILConfig().episodes,
        "gail_demos": ImitateConfig().gail_demos,
    },
    ("dmp", ("RUN",)): {
        "demo": PathConfig().demo,
        "path": PathConfig().path,
        "rollouts": PathConfig().rollouts,
        "steps": PathConfig().steps,
        "start_offsets": PathConfig().start_offsets,
        "weights": DMPConfig().weights_per_dim,
        "omega_dt": DMPConfig().omega_dt,
        "action": DMPConfig().action,
    },
}

# nvae segment's fit of recorded episodes departs from MDNConfig's (the reacher's imitation) on purpose:
# six goals (the PR2's task), Appendix B's entropy term for the small data set, 32 starts (docs/recorded.md)
SEGMENT = {"components": (6, MDNConfig().components), "entropy_weight": (1.0, MDNConfig().entropy_weight),
           "restarts": (32, MDNConfig().restarts)}  # fmt: skip


@pytest.mark.parametrize("command, positional", list(FLAGS))
def test_each_flag_default_is_its_settings_default(command, positional):
    parsed = vars(_parser(command).parse_args([command, *positional]))
    assert {k: parsed[k] for k in FLAGS[command, positional]} == FLAGS[command, positional]


def test_segment_departs_from_the_mixtures_defaults_only_where_it_says():
    parsed = vars(_parser("segment").parse_args(["segment", "RUN"]))
    assert {k: parsed[k] for k in SEGMENT} == {k: flag for k, (flag, _) in SEGMENT.items()}
    assert all(flag != setting for flag, setting in SEGMENT.values())
