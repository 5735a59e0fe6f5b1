"""The evaluation protocol, in one place: the paper's controllers, the seeds of held-out rollouts,
goals and demonstrations (which were used to choose settings and which are test seeds), and where
an experiment writes each run. Success thresholds are each environment's ``success_threshold``."""

from __future__ import annotations

from pathlib import Path

#: The paper's controllers (Fig. 4): P with K_p = 8, and PID with (K_p, K_i, K_d) = (8, 2, 0.5).
P_GAINS, PID_GAINS = "8", "8,2,0.5"
#: What ``nvae control`` runs when given no ``--gains``.
DEFAULT_GAINS = (PID_GAINS, P_GAINS)

#: Held-out rollouts for the latent's correlations and fold map (``nvae eval``).
EVAL_SEED = 12345
#: Control starts and goals: every setting so far was chosen on 777 (validation); 2718 is a test seed.
VALIDATION_CONTROL_SEED, TEST_CONTROL_SEED = 777, 2718
#: Demonstrations: settings were chosen on seed 100; Table 1 is reported on 2026, with imitation
#: rollouts of seed 7.
VALIDATION_DEMO_SEED, TEST_DEMO_SEED, TEST_ROLLOUT_SEED = 100, 2026, 7
#: Action-noise levels of Table 1's noise curve beside Appendix B's 0.25 (on this damped arm 0.5 costs
#: switching-P about what the paper's noise did: docs/imitation.md).
NOISE_CURVE = (0.5, 1.0)
#: The stand-in's settings were chosen on seeds 0-2 (validation); 3, 4 and 5 are its test seeds.
STANDIN_TEST_SEED = 3
#: The data seed of ``nvae sweep`` unless given.
SWEEP_DATA_SEED = 0
#: Success distance of a DMP path (Fig. 7).
PATH_TOLERANCE_M = 0.02


def goals_label(control_seed: int) -> str:
    if control_seed == VALIDATION_CONTROL_SEED:
        return f"validation goals (seed {control_seed}: the settings were chosen on them)"
    return f"test goals (seed {control_seed}: no setting was chosen on them)"


def run_dir(out: Path, model: str, seed: int) -> Path:
    """Where ``nvae compare`` trains ``model`` on training seed ``seed``: one layout for any ``--seeds``,
    so a run of ``--seeds 1`` is resumed (not retrained) by ``--seeds 3`` in the same ``--out``."""
    return Path(out) / model / f"seed_{seed}"
