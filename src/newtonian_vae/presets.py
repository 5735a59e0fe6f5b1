"""The named profiles: each environment's budget presets and its training settings.

Read through :func:`newtonian_vae.settings.resolve`, which merges them with the defaults, the flags
and ``--set`` and records where each value came from (``nvae config ENV --preset P``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Preset:
    """Budget of one pipeline run."""

    #: Random-action episodes and actions per episode for training.
    episodes: int
    steps: int
    epochs: int
    #: KL annealing window, in epochs (see :class:`TrainConfig`).
    kl_start: float
    kl_end: float
    #: Held-out episodes for ``eval`` (same length as training episodes).
    eval_episodes: int
    control_episodes: int
    control_steps: int
    #: Steps each random training action is held for (``nvae collect --action-hold``).
    action_hold: int = 1


#: ``default`` fits the 15-minute CPU budget of a 2-core machine; ``tiny`` is for tests.
#: 200 x 100 steps (not the paper's 1000 x 100): 20,000 frames collect in ~15 s and an
#: epoch over them takes ~22 s here, so 16 epochs leave room for eval and control.
#: Reacher: 100-step episodes at dt = 0.1 s, 100 control steps (the arm turns at most ~1 rad/s),
#: 60 epochs (an idle `nvae demo reacher`: 23.4 min in all, 1,226 s of training): its latent keeps improving long
#: after the point mass's (docs/reacher.md: PID 50% after 16 epochs, 78% after 40, 88% after 60).
#: A new random action every step: holding each for 3 steps gave the best run yet (seed 0 on one
#: thread: PID 94%, correlations 0.985 / 0.987) but 2 of 3 held-action runs folded, the same seed
#: on two threads among them (docs/reacher.md).
#: Fetch: 30-step episodes as in the paper, 60 control steps, 70 epochs (docs/reacher.md):
#: fresh `nvae demo fetch` runs on two idle threads gave P/PID 80/78% after 60 epochs, 92/90%
#: after 70 (collect + train 26.4 min) and 92/92% after 80 (33.3 min, over the 30-minute target).
PRESETS = {
    "point_mass": {
        "default": Preset(200, 100, 16, 3.0, 6.0, 20, 50, 50),
        "tiny": Preset(6, 12, 1, 0.0, 1.0, 2, 2, 4),
    },
    "reacher": {
        "default": Preset(200, 100, 60, 3.0, 6.0, 20, 50, 100),
        "tiny": Preset(6, 12, 1, 0.0, 1.0, 2, 2, 4),
    },
    "fetch": {
        "default": Preset(660, 30, 70, 3.0, 6.0, 60, 50, 60),
        "tiny": Preset(6, 12, 1, 0.0, 1.0, 2, 2, 4),
    },
}


#: Model and training settings that differ from the defaults (the point-mass ones) for an
#: environment, as ``SECTION.NAME`` overrides. ``nvae demo``, ``sweep`` and ``compare`` apply
#: them before any ``--set``; ``nvae train`` uses them for the flags it is not given.
#: Reacher (docs/reacher.md): decoder std 0.3, the KL at full weight from the start and
#: a floor of 0.5 on dt^2 C; with the point-mass settings C decayed on both axes and the
#: latent traced the shoulder angle as an arc (theta2 |corr| 0.06-0.55, PID 0-30%).
#: Fetch uses the same settings: with the point-mass ones x, y, z matched at 0.51-0.74 and PID
#: reached 4% after 16 epochs; with these, 6% after 16 epochs and 78-84% after 60.
#: ``codec.*`` settings go to every model's encoder and decoder, so that ``nvae compare`` gives the
#: baselines the same codec as the NewtonianVAE.
_ACTION_DRIVEN = {"codec.decoder_std": "0.3", "newtonian.action_gain_min": "0.5", "train.kl_low": "1.0"}
#: The reacher also goes through an early check after epoch 3: a latent axis that the action
#: moves the wrong way is mirrored (``train.reflect_flipped``) and a run whose decoder ignores
#: the latent starts again with a new seed, at most 3 times (``train.restarts``); with these
#: settings alone 2 of 3 seeds fell into one of the two dead ends by epoch 3 and never left
#: it. A 10x smaller action scale (``dt^2 C`` from 0.1, floor 0.05) learned faster at first
#: but traced the shoulder as an arc at epoch 20 (docs/reliability.md).
#: The reacher holds ``A, B, C`` at ``0, -1`` and ``dt^2 C = 1`` for its first 3 epochs
#: (``newtonian.transition_warmup``): with the floor and a learned ``B`` from the start, ``dt B``
#: went to about -2 by epoch 3 on every seed of data 31 (it cancels the forced step of a latent far
#: smaller than the floor asks for, ``eval/dynamics.py``) and the decoder ignored the latent; held,
#: the forced step makes the encoder grow and orient the latent first (docs/reliability.md, section 8).
#: The point mass restarts (without mirroring) when the early check finds an axis the action
#: moves the wrong way: on data of seed 1999 the first attempt had axis 0 at -0.21 after epoch 3
#: and, trained on, ended at x +0.61 with PID 28%; mirroring it instead ended mixed (x +0.61, or
#: +0.78 / PID 86% with a floor on C); the restarted run (seed 11999) reached x +0.996, y +0.999,
#: PID 100% (docs/reliability.md, section 4). Runs that pass that check can still fold later
#: (4 of 13 on three data sets); at epoch 6 each of them had a decoder gaining 737-864 nats per
#: frame from its latent (``recon_gain``), every good run 1,302-1,911, so the point mass trains
#: 3 starts to epoch 6 and continues the one with the largest gain (``train.starts``;
#: docs/reliability.md, section 5).
ENV_SETTINGS: dict[str, dict[str, str]] = {
    "point_mass": {"train.restarts": "3", "train.restart_weak_ratio": "0.25", "train.starts": "3"},
    "reacher": {
        **_ACTION_DRIVEN,
        "train.restarts": "3",
        "train.reflect_flipped": "true",
        "newtonian.transition_warmup": "3",
        # the prior's cost of a latent axis that mixes the joints grows as 1 / sigma^2: at 0.1 the
        # wrist axis formed as a mix of theta2 and the shoulder (docs/reliability.md §8)
        "newtonian.transition_std": "0.03",
    },
    "fetch": dict(_ACTION_DRIVEN),
}


def env_settings(env: str) -> dict[str, str]:
    return dict(ENV_SETTINGS.get(env, {}))
