"""What a trained latent encodes, measured against the true state: joint angles or the fingertip.

    python benchmarks/latent_basis.py DATA RUN [RUN ...] [--episodes 60]

For the reacher (state = theta1, theta2, ...), each latent axis is regressed by least squares on
three bases of the recorded states: the joint angles (linear), the joint angles with cos / sin of
the shoulder, and the fingertip position (x, y of the two-link arm with unit links); the R^2 of
each says what the encoder chose. A latent that P-control can use is linear in the angles (first
basis near 1); one the decoder prefers can be the fingertip (third basis higher than the first).
The linear R^2 of each angle from the latent is printed too (how much of each joint the latent holds).

The diagnosis: the arm's one-step response to torque is nearly diagonal in the angles
(``response_matrix``: second differences of the angles regressed on the actions), so a latent
``x = k R theta`` that mixes the joints has the response ``k R D`` with off-diagonal terms that the
diagonal transition prior cannot express; each costs ``(k R D)_ij^2 E[u_j^2] / (2 sigma^2)`` nats per
frame (``mixing_cost``), so the prior's pull toward the angles grows as 1 / sigma^2. The arm's own
off-diagonal terms are small but not zero, so the angles pay a little too. Printed per run at the
latent scale the encoder reached, for sigma 0.1 and 0.03 (the run's own is in its config).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch


def r2(basis: np.ndarray, y: np.ndarray) -> np.ndarray:
    """R^2 of the least-squares fit of each column of ``y`` on ``basis`` (with an intercept)."""
    b = np.c_[basis, np.ones(len(basis))]
    coef, *_ = np.linalg.lstsq(b, y, rcond=None)
    return 1 - ((y - b @ coef) ** 2).sum(0) / ((y - y.mean(0)) ** 2).sum(0)


def bases(theta: np.ndarray) -> dict[str, np.ndarray]:
    t1, t12 = theta[:, 0], theta.sum(1)
    return {
        "angles": theta,
        "angles + cos/sin theta1": np.c_[theta, np.cos(t1), np.sin(t1)],
        "fingertip x, y": np.c_[np.cos(t1) + np.cos(t12), np.sin(t1) + np.sin(t12)],
    }


def response_matrix(states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``D`` (angles x actions) of ``theta_{t+1} - 2 theta_t + theta_{t-1} = D u_t + c`` by least
    squares over episodes: ``states`` (N, T, n) angles, ``actions`` (N, T - 1, m) with ``u_t``
    applied between frames ``t`` and ``t + 1``."""
    d2 = states[:, 2:] - 2 * states[:, 1:-1] + states[:, :-2]
    u = actions[:, 1 : states.shape[1] - 1]
    b = np.c_[u.reshape(-1, u.shape[-1]), np.ones(d2.shape[0] * d2.shape[1])]
    coef, *_ = np.linalg.lstsq(b, d2.reshape(-1, d2.shape[-1]), rcond=None)
    return coef[:-1].T


def mixing_cost(response: np.ndarray, u_var: np.ndarray, sigma: float) -> float:
    """Nats per frame that a diagonal transition prior of std ``sigma`` pays for the off-diagonal
    part of a latent's one-step response ``response`` (latent x actions) to actions of variance
    ``u_var``: the best diagonal law leaves ``sum_{i != j} response_ij u_j`` unexplained."""
    off = response - np.diag(np.diag(response))
    return float((off**2 * u_var[None, :]).sum() / (2 * sigma**2))


def main() -> None:
    from newtonian_vae.train.run_files import load_model

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", type=Path, help="episodes.npz (or its folder) with the true states")
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--episodes", type=int, default=60, help="episodes of DATA to encode")
    a = p.parse_args()
    torch.set_num_threads(1)
    d = np.load(a.data / "episodes.npz" if a.data.is_dir() else a.data)
    frames, states = d["frames"][: a.episodes], d["states"][: a.episodes, :, :2]
    theta, actions = states.reshape(-1, 2), d["actions"][: a.episodes]
    arm = response_matrix(states, actions)
    u_var = actions.reshape(-1, actions.shape[-1]).var(0)
    print(
        "one-step response of the angles to the actions (D): "
        + "; ".join(" ".join(f"{v:+.4f}" for v in row) for row in arm)
    )
    head = "  ".join(f"{k:>24s}" for k in bases(theta))
    print(f"{'run':40s} {head}   angles from latent   mixing cost at sigma 0.1 / 0.03")
    for run in a.runs:
        model, _, _ = load_model(run)
        with torch.no_grad():
            x = model.encode_mean(torch.from_numpy(frames.reshape(-1, *frames.shape[2:]))).numpy()
        cells = [" / ".join(f"{v:.2f}" for v in r2(b, x)) for b in bases(theta).values()]
        back = " / ".join(f"{v:.2f}" for v in r2(x, theta))
        b = np.c_[theta, np.ones(len(theta))]
        lin = np.linalg.lstsq(b, x, rcond=None)[0][:-1].T  # x ~ k R theta: the latent's linear map of the angles
        cost = " / ".join(f"{mixing_cost(lin @ arm, u_var, sigma):.3g}" for sigma in (0.1, 0.03))
        print(f"{str(run)[-40:]:40s} " + "  ".join(f"{c:>24s}" for c in cells) + f"   {back:>19s}   {cost} nats/frame")


if __name__ == "__main__":
    main()
