"""The named profiles: each environment's budget presets and its training settings.

Read through :func:`newtonian_vae.settings.resolve`, which merges them with the defaults, the flags
and ``--set`` and records where each value came from (``nvae config ENV --preset P``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class Preset:
    """Budget of one pipeline run."""

    #: Random-action episodes and actions per episode for training.
    episodes: int
    steps: int
    epochs: int
    #: KL annealing window, in epochs (see :class:`~.train.config.TrainConfig`).
    kl_start: float
    kl_end: float
    #: Held-out episodes for ``eval`` (same length as training episodes).
    eval_episodes: int
    control_episodes: int
    control_steps: int
    #: Steps each random training action is held for (``nvae collect --action-hold``).
    action_hold: int = 1


#: Budgets: ``default`` fits a 2-core CPU (200 x 100 random steps where the paper has 1000 x 100;
#: its wall time: docs/model.md, the ``budget`` departure), ``tiny`` is for tests. The reacher's
#: 60 epochs and Fetch's 70 were measured against shorter runs (docs/reacher.md).
_TINY = Preset(episodes=6, steps=12, epochs=1, kl_start=0.0, kl_end=1.0, eval_episodes=2, control_episodes=2,
               control_steps=4)  # fmt: skip
PRESETS = {
    "point_mass": {
        "default": Preset(
            episodes=200,
            steps=100,
            epochs=16,
            kl_start=3.0,
            kl_end=6.0,
            eval_episodes=20,
            control_episodes=50,
            control_steps=50,
        ),  # fmt: skip
        "tiny": _TINY,
    },
    "reacher": {
        "default": Preset(
            episodes=200,
            steps=100,
            epochs=60,
            kl_start=3.0,
            kl_end=6.0,
            eval_episodes=20,
            control_episodes=50,
            control_steps=100,
        ),  # fmt: skip
        "tiny": _TINY,
    },
    "fetch": {
        "default": Preset(
            episodes=660,
            steps=30,
            epochs=70,
            kl_start=3.0,
            kl_end=6.0,
            eval_episodes=60,
            control_episodes=50,
            control_steps=60,
        ),  # fmt: skip
        "tiny": _TINY,
    },
}


def small_data(dt: float) -> dict[str, object]:
    """Appendix B's settings for the PR2's recorded episodes: the fixed transition (A = 0, B = 0,
    C = 1, so dt^2 C = dt^2), KL(q || N(0, 1)) at weight 1, batches of 5 windows x 4 frames (the
    paper's 20 frames), the last 100 + 100 frames of every episode held out, 300 epochs."""
    return {
        "model": "fixed-newtonian",
        "newtonian.standard_normal_kl": 1.0,
        "newtonian.action_gain_init": dt**2,
        "train.batch_size": 5,
        "train.window": 4,
        "train.epochs": 300,
        "train.val_frames": 100,
        "train.test_frames": 100,
    }


#: Each environment's settings where it differs from the defaults, as ``SECTION.NAME`` overrides
#: (``codec.*`` reaches every model's encoder and decoder, so compared models share a codec). Why
#: each: docs/model.md's table of departures, by key (``decoder-std``, ``gain-floor``, ``kl-schedule``,
#: ``warmup``, ``sigma003``, ``early-check``, ``starts``).
_ACTION_DRIVEN = {"codec.decoder_std": "0.3", "newtonian.action_gain_min": "0.5", "train.kl_low": "1.0"}
ENV_SETTINGS: dict[str, dict[str, str]] = {
    "point_mass": {"train.restarts": "3", "train.restart_weak_ratio": "0.25", "train.starts": "3"},
    "reacher": {
        **_ACTION_DRIVEN,
        "train.restarts": "3",
        "train.reflect_flipped": "true",
        "newtonian.transition_warmup": "3",
        "newtonian.transition_std": "0.03",
    },
    "fetch": dict(_ACTION_DRIVEN),
}

#: Environment variants that share another environment's presets and settings: the stock arms differ
#: from the project's in their physics only, so one name switches the arm and nothing else.
PROFILE_OF = {"reacher_stock": "reacher", "fetch_stock": "fetch"}


def profile(env: str) -> str:
    """The name ``env``'s presets and settings are filed under (:data:`PROFILE_OF`, else ``env``)."""
    return PROFILE_OF.get(env, env)
