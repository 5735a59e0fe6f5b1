"""What a trained latent encodes, measured against the true state: joint angles or the fingertip.

    python benchmarks/latent_basis.py DATA RUN [RUN ...] [--episodes 60]

For the reacher (state = theta1, theta2, ...), each latent axis is regressed by least squares on
three bases of the recorded states: the joint angles (linear), the joint angles with cos / sin of
the shoulder, and the fingertip position (x, y of the two-link arm with unit links); the R^2 of
each says what the encoder chose. A latent that P-control can use is linear in the angles (first
basis near 1); one the decoder prefers can be the fingertip (third basis higher than the first).
The linear R^2 of each angle from the latent is printed too (how much of each joint the latent holds).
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


def main() -> None:
    from newtonian_vae.train.trainer import load_model

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", type=Path, help="episodes.npz (or its folder) with the true states")
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--episodes", type=int, default=60, help="episodes of DATA to encode")
    a = p.parse_args()
    torch.set_num_threads(1)
    d = np.load(a.data / "episodes.npz" if a.data.is_dir() else a.data)
    frames, theta = d["frames"][: a.episodes], d["states"][: a.episodes, :, :2].reshape(-1, 2)
    print(f"{'run':40s} " + "  ".join(f"{k:>24s}" for k in bases(theta)) + "   angles from latent")
    for run in a.runs:
        model, _, _ = load_model(run)
        with torch.no_grad():
            x = model.encode_mean(torch.from_numpy(frames.reshape(-1, *frames.shape[2:]))).numpy()
        cells = [" / ".join(f"{v:.2f}" for v in r2(b, x)) for b in bases(theta).values()]
        back = " / ".join(f"{v:.2f}" for v in r2(x, theta))
        print(f"{str(run)[-40:]:40s} " + "  ".join(f"{c:>24s}" for c in cells) + f"   {back}")


if __name__ == "__main__":
    main()
