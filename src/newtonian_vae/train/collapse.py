"""Collapse detection: a dead latent should be seen in minutes, not after training.

Four failures are watched: the latent's spread across a batch shrinking towards a constant
and two latent axes becoming the same coordinate (both seen in early point-mass runs);
the action's gain ``C`` of one axis decaying while training goes on, the signature of the
failed point-mass seeds (``docs/reliability.md``, section 2: an axis whose orientation the action
cannot explain, a flipped or mixed coordinate, has its ``C`` driven towards 0, while in the good
seeds ``C`` only grew); and an axis that the true action accelerates the other way
(``response_i``, computed on training episodes; the model's ``C`` is positive, so P-control along
it diverges, as on the reacher: ``docs/reliability.md``, section 4).
"""

from __future__ import annotations

import numpy as np


def collapse_warnings(x: np.ndarray, min_spread: float = 1e-2, max_corr: float = 0.95) -> list[str]:
    """Warnings for posterior means ``x (N, D)`` of a batch of frames; empty when healthy.

    ``min_spread`` is relative to the posterior-mean scale of a healthy run at unit prior
    (std across frames); ``max_corr`` bounds |correlation| between two latent axes.
    """
    out = []
    spread = x.std(0)
    for i, s in enumerate(spread):
        if s < min_spread:
            out.append(f"latent axis {i} has collapsed (spread {s:.2g} across frames)")
    d = x.shape[1]
    if d > 1 and (spread > 0).all():
        corr = np.corrcoef(x.T)
        for i in range(d):
            for j in range(i + 1, d):
                if abs(corr[i, j]) > max_corr:
                    out.append(f"latent axes {i} and {j} track the same coordinate (|corr| {abs(corr[i, j]):.3f})")
    return out


#: Posterior std below which ``q(x | I)`` is a point (its clamp is ``exp(-10)``, 4.5e-5; a healthy
#: run's posterior is far wider).
POINT_POSTERIOR = 1e-3


def early_failures(
    row: dict, min_recon_gain: float = 1.0, flips: bool = True, dt: float | None = None, weak_ratio: float = 0.0
) -> list[str]:
    """Reasons to give up on a run after its first epochs (see ``TrainConfig.restarts``); empty
    when it may go on. Three dead ends are seen early in the reacher (``docs/reliability.md``,
    sections 3 and 4, ``docs/reacher.md``): an axis that the action does not accelerate its own
    way (``response_i <= 0``), a decoder that draws the mean image whatever the latent
    (``recon_gain``, in nats per frame, near 0), and, with ``dt`` given (a NewtonianVAE), a point
    posterior (std at its clamp) together with a transition that reverses the velocity every step
    (``dt |B_i| > 1``): runs fell into that pair in their first epochs and none left it. A point
    posterior alone is no dead end. With ``weak_ratio > 0`` (and ``flips``), an axis whose action
    response is positive but below ``weak_ratio`` times the strongest axis's is a fourth: the
    action barely moves it, and on the point mass such an axis ended mixed with the other
    coordinate (``docs/reliability.md``, section 2, the early check).
    """
    out = []
    gain = row.get("recon_gain")
    if gain is not None and gain < min_recon_gain:
        out.append(f"the decoder ignores the latent (reconstruction gain {gain:.2g} nats per frame)")
    for i in flipped_axes(row) if flips else []:
        out.append(f"action {i} does not move latent axis {i} its way (response {row[f'response_{i}']:+.3g})")
    responses = [row[f"response_{i}"] for i in range(len(row)) if f"response_{i}" in row]
    if flips and weak_ratio > 0 and responses and max(responses) > 0:
        for i, r in enumerate(responses):
            if 0 < r < weak_ratio * max(responses):
                out.append(f"action {i} barely moves latent axis {i} ({r:+.3g}, strongest axis {max(responses):+.3g})")
    std = row.get("posterior_std")
    if dt is not None and std is not None and std < POINT_POSTERIOR:
        damping = [dt * -v for k, v in row.items() if k.startswith("B_") and k[2:].isdigit()]
        if damping and max(damping) > 1:
            out.append(
                f"a point posterior (std {std:.2g}) with the velocity reversed every step (dt |B| {max(damping):.2f})"
            )
    return out


def flipped_axes(row: dict) -> list[int]:
    """Axes ``i`` whose measured action response ``response_i`` in a metrics row is not positive."""
    out, i = [], 0
    while f"response_{i}" in row:
        if row[f"response_{i}"] <= 0:
            out.append(i)
        i += 1
    return out


class CollapseMonitor:
    """Raises warnings from the per-epoch metrics ``spread_i`` and ``axis_corr``.

    An axis is collapsing when its spread across a batch is below ``min_spread`` after the
    first ``grace_epochs`` (the latent starts near zero and grows while the KL weight is
    low) or has fallen below ``drop`` times its peak so far. An axis is flipped when its
    measured action response has been negative for ``flip_epochs`` epochs in a row. An axis
    folds or flattens when the action's local effect on it is weak or reversed on more than
    ``weak_max`` of the frames (``weak_response_i``) for ``weak_epochs`` epochs in a row after
    epoch ``weak_after`` (a reacher run that stayed folded against one that unfolded:
    docs/reacher.md, "What is known about the reacher's latent (measured)").
    """

    def __init__(
        self,
        latent_dim: int,
        min_spread: float = 1e-2,
        drop: float = 0.1,
        grace_epochs: int = 2,
        c_drop: float = 0.35,
        flip_epochs: int = 3,
        weak_max: float = 0.3,
        weak_after: int = 15,
        weak_epochs: int = 5,
    ):
        self.latent_dim = latent_dim
        self.min_spread, self.drop, self.grace_epochs, self.c_drop = min_spread, drop, grace_epochs, c_drop
        self.flip_epochs = flip_epochs
        self.peak = [0.0] * latent_dim
        self.c_peak = [0.0] * latent_dim
        self.c_warned = [False] * latent_dim
        self.flip_warned = [False] * latent_dim
        self.flipped_epochs = [0] * latent_dim
        self.weak_max, self.weak_after, self.weak_epochs = weak_max, weak_after, weak_epochs
        self.weak_run = [0] * latent_dim
        self.weak_warned = [False] * latent_dim
        self.warnings: list[str] = []

    def state_dict(self) -> dict:
        return {
            "peak": self.peak,
            "c_peak": self.c_peak,
            "c_warned": self.c_warned,
            "flip_warned": self.flip_warned,
            "flipped_epochs": self.flipped_epochs,
            "weak_run": self.weak_run,
            "weak_warned": self.weak_warned,
            "warnings": self.warnings,
        }

    def load_state_dict(self, state: dict) -> None:
        self.peak = list(state.get("peak", self.peak))
        self.c_peak = list(state.get("c_peak", self.c_peak))
        self.c_warned = list(state.get("c_warned", self.c_warned))
        self.flip_warned = list(state.get("flip_warned", self.flip_warned))
        self.flipped_epochs = list(state.get("flipped_epochs", self.flipped_epochs))
        self.weak_run = list(state.get("weak_run", self.weak_run))
        self.weak_warned = list(state.get("weak_warned", self.weak_warned))
        self.warnings = list(state.get("warnings", []))

    def update(self, row: dict) -> list[str]:
        new = []
        for i in range(self.latent_dim):
            s = row.get(f"spread_{i}")
            if s is None:
                continue
            self.peak[i] = max(self.peak[i], s)
            if (row["epoch"] > self.grace_epochs and s < self.min_spread) or s < self.drop * self.peak[i]:
                new.append(
                    f"epoch {row['epoch']}: latent axis {i} is collapsing "
                    f"(spread {s:.2g} across a batch, peak {self.peak[i]:.2g})"
                )
            c_i = row.get(f"C_{i}")
            if c_i is not None:
                self.c_peak[i] = max(self.c_peak[i], c_i)
                if not self.c_warned[i] and c_i < self.c_drop * self.c_peak[i]:
                    self.c_warned[i] = True
                    new.append(
                        f"epoch {row['epoch']}: the action no longer moves latent axis {i} "
                        f"(C fell to {c_i:.2g} from {self.c_peak[i]:.2g}); the axis is likely flipped or mixed"
                    )
            r_i = row.get(f"response_{i}")
            if r_i is not None:
                self.flipped_epochs[i] = self.flipped_epochs[i] + 1 if r_i <= 0 else 0
            if self.flipped_epochs[i] >= self.flip_epochs and not self.flip_warned[i]:
                self.flip_warned[i] = True
                new.append(
                    f"epoch {row['epoch']}: latent axis {i} accelerates against action {i} on training episodes "
                    f"({r_i:+.3g} per unit action); P-control along it will diverge"
                )
            w_i = row.get(f"weak_response_{i}")
            if w_i is not None:
                late = row["epoch"] > self.weak_after
                self.weak_run[i] = self.weak_run[i] + 1 if late and w_i > self.weak_max else 0
            if self.weak_run[i] >= self.weak_epochs and not self.weak_warned[i]:
                self.weak_warned[i] = True
                new.append(
                    f"epoch {row['epoch']}: the action's effect on latent axis {i} is weak or reversed on "
                    f"{w_i:.0%} of the frames: the axis is flat or folded there, and P-control there will fail"
                )
        c = row.get("axis_corr")
        if c is not None and row["epoch"] > self.grace_epochs and abs(c) > 0.95:
            new.append(f"epoch {row['epoch']}: two latent axes track the same coordinate (|corr| {abs(c):.3f})")
        self.warnings += new
        return new
