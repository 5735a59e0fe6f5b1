"""The evaluation protocol, in one place: the paper's controllers, the seeds of held-out rollouts,
goals and demonstrations (which were used to choose settings: docs/seeds.md lists every seed's role),
and where an experiment writes each run. Success thresholds are each environment's ``success_threshold``."""

from __future__ import annotations

from pathlib import Path

#: The paper's controllers (Fig. 4): P with K_p = 8, and PID with (K_p, K_i, K_d) = (8, 2, 0.5).
P_GAINS, PID_GAINS = "8", "8,2,0.5"
#: What ``nvae control`` runs when given no ``--gains``.
DEFAULT_GAINS = (PID_GAINS, P_GAINS)

#: Held-out rollouts for the latent's correlations and fold map (``nvae eval``).
EVAL_SEED = 12345
#: Control starts and goals: the early settings were chosen on 777 in every environment; 2718, once
#: held out, is validation too on the point mass and the reacher (settings were chosen on runs
#: controlled on it). The names say which seed a step uses, not its role.
VALIDATION_CONTROL_SEED, TEST_CONTROL_SEED = 777, 2718
#: Goal seeds whose role is on record, by environment (777: every environment).
GOAL_ROLES = {("point_mass", TEST_CONTROL_SEED): "validation", ("reacher", TEST_CONTROL_SEED): "validation"}
#: The roles a report may give its goals (``--goals-role``).
GOALS_ROLES = ("validation", "test")
#: Demonstrations: settings were chosen on seed 100 (rollouts of seed 0), and later on 2026-2035
#: (rollouts of seed 7), so Table 1's 2026 and 7 are validation seeds now.
VALIDATION_DEMO_SEED, TEST_DEMO_SEED, TEST_ROLLOUT_SEED = 100, 2026, 7
#: Action-noise levels of Table 1's noise curve beside Appendix B's 0.25 (on this damped arm 0.5 costs
#: switching-P about what the paper's noise did: docs/imitation.md).
NOISE_CURVE = (0.5, 1.0)
#: The stand-in's settings were chosen on seeds 0-2 and a variant rejected on 3-5 (validation);
#: 6-9 are its test seeds. ``nvae reproduce`` runs seed 3 (``STANDIN_REPRODUCE_SEED + --seed``), a
#: validation seed, and its report says so; the test figures are seeds 6-9's (docs/seeds.md).
STANDIN_REPRODUCE_SEED = 3
STANDIN_VALIDATION_SEEDS = range(0, 6)
#: The data seed of ``nvae sweep`` unless given.
SWEEP_DATA_SEED = 0
#: Success distance of a DMP path (Fig. 7).
PATH_TOLERANCE_M = 0.02


def goals_role(control_seed: int, env: str | None = None) -> str | None:
    """The recorded role of the goals of ``control_seed`` in ``env``, or None where none is recorded."""
    if control_seed == VALIDATION_CONTROL_SEED:
        return "validation"
    return GOAL_ROLES.get((env, control_seed))


def goals_role_error(control_seed: int, env: str | None, role: str | None) -> str | None:
    """Why ``role`` cannot label these goals (a recorded validation seed called test), or None."""
    if role is not None and role not in GOALS_ROLES:
        return f"--goals-role {role}: expected one of {', '.join(GOALS_ROLES)}"
    if role == "test" and goals_role(control_seed, env) == "validation":
        return f"--goals-role test: settings were chosen on the {env} goals of seed {control_seed} (validation)"
    return None


def goals_label(control_seed: int, env: str | None = None, role: str | None = None) -> str:
    """How a report names its goals: the role given, else the recorded one, else no role claimed."""
    role = role or goals_role(control_seed, env)
    if role == "validation":
        return f"validation goals (seed {control_seed}: settings were chosen on them)"
    if role == "test":
        return f"test goals (seed {control_seed}: no setting was chosen on them)"
    return f"goals of seed {control_seed} (their role not stated: --goals-role validation or test)"


def run_dir(out: Path, model: str, seed: int) -> Path:
    """Where ``nvae compare`` trains ``model`` on training seed ``seed``: one layout for any ``--seed-count``,
    so a run of ``--seed-count 1`` is resumed (not retrained) by ``--seed-count 3`` in the same ``--out``."""
    return Path(out) / model / f"seed_{seed}"
