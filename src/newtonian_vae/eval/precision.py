"""Where the final error of latent control comes from, from the episodes of ``nvae control --json``.

The true final error ``p_T - p_goal`` splits into the part the latent reports (its own final error
``x_T - x_goal`` mapped to positions through the best affine map from positions to latents, fitted
on every step of every episode) and the part it does not see (the encoder puts the final frame and
the goal image at different positions than the true ones differ by). A latent that reports a small
error while the true one is large limits precision by its encoding; a latent still far from its goal
limits it by the controller (gains, steps). ``moving``: the distance covered over the last 5 steps,
which is large where more steps would have helped. ``failure_error_per_coordinate``: the failures'
mean absolute final error along each coordinate (which direction the misses lie in). ``at_edge``:
the final position lies within 1% of the visited range of a coordinate's lowest or highest value
over all episodes' steps (the arm pinned at a workspace bound, where random rollouts spend time that
the action does not move it).

    python -m newtonian_vae.eval.precision CONTROL.json [--controller PID] [--dims N] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..io import check_output, check_result_file, write_result


def affine_map(positions: np.ndarray, latents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``W, b`` of the least-squares fit ``latents ~ positions @ W + b``."""
    design = np.hstack([positions, np.ones((len(positions), 1))])
    coef, *_ = np.linalg.lstsq(design, latents, rcond=None)
    return coef[:-1], coef[-1]


def error_budget(result: dict, dims: int | None = None, tail: int = 5, edge: float = 0.01) -> dict:
    """Per-episode and summary split of the final error of one controller's ``result``, on the first
    ``dims`` position coordinates (default: all; Fetch: 3, its gripper opening does not count)."""
    episodes = result["episodes"]
    axes, threshold = result["axes"], result["threshold"]
    d = len(episodes[0]["goal"])
    k = d if dims is None else dims
    pos = np.concatenate([np.asarray(e["positions"])[:, :k] for e in episodes])
    lat = np.concatenate([np.asarray(e["latents"])[:, axes] for e in episodes])
    W, _ = affine_map(pos, lat)
    lo, hi = pos.min(0), pos.max(0)
    margin = edge * (hi - lo)
    to_position = np.linalg.pinv(W)  # latent differences -> position differences
    rows, errors = [], []
    for e in episodes:
        p = np.asarray(e["positions"])[:, :k]
        x = np.asarray(e["latents"])[:, axes]
        true = p[-1] - np.asarray(e["goal"])[:k]
        seen = (x[-1] - np.asarray(e["x_goal"])[axes]) @ to_position
        if "final_distance" in e and not np.isclose(np.linalg.norm(true), e["final_distance"], atol=1e-6):
            raise UserError(
                f"the environment's final distance ({e['final_distance']:.4g}) is not the norm of the first {k} "
                "position coordinates: pass --dims"
            )
        errors.append(true)
        rows.append(
            {
                "true": float(np.linalg.norm(true)),
                "seen": float(np.linalg.norm(seen)),
                "unseen": float(np.linalg.norm(true - seen)),
                "moving": float(np.linalg.norm(p[-1] - p[-1 - tail])),
                "at_edge": bool(np.any((p[-1] <= lo + margin) | (p[-1] >= hi - margin))),
            }
        )
    true = np.array([r["true"] for r in rows])
    seen = np.array([r["seen"] for r in rows])
    unseen = np.array([r["unseen"] for r in rows])
    moving = np.array([r["moving"] for r in rows])
    at_edge = np.array([r["at_edge"] for r in rows])
    fail = true >= threshold
    errors = np.abs(np.array(errors))
    return {
        "controller": result["controller"],
        "episodes": len(rows),
        "threshold": threshold,
        "success_rate": float((~fail).mean()),
        "mean_true": float(true.mean()),
        "median": {
            "true": float(np.median(true)),
            "seen": float(np.median(seen)),
            "unseen": float(np.median(unseen)),
            "moving": float(np.median(moving)),
        },
        "failures": int(fail.sum()),
        # of the failures: the latent reports it is within half the threshold (an encoding limit) ...
        "failures_seen_close": int((fail & (seen < threshold / 2)).sum()),
        # ... or it is still moving by more than half the threshold over the last steps (too few steps)
        "failures_still_moving": int((fail & (moving >= threshold / 2)).sum()),
        # ... or it ended pinned at the edge of the visited workspace (against all episodes' share there)
        "failures_at_edge": int((fail & at_edge).sum()),
        "share_at_edge": float(at_edge.mean()),
        "failure_error_per_coordinate": errors[fail].mean(0).tolist() if fail.any() else [0.0] * k,
        "fit_rmse": float(np.sqrt(np.mean((lat - lat.mean(0) - (pos - pos.mean(0)) @ W) ** 2))),
        "per_episode": rows,
    }


def markdown(budget: dict, unit: str = "") -> str:
    m = budget["median"]
    return "\n".join(
        [
            f"{budget['controller']}: {100 * budget['success_rate']:.0f}% of {budget['episodes']} episodes within "
            f"{budget['threshold']:g}{unit}",
            f"mean final error {budget['mean_true']:.4f}; "
            f"median final error: true {m['true']:.4f}, reported by the latent {m['seen']:.4f}, not seen by it "
            f"{m['unseen']:.4f}; moved over the last 5 steps {m['moving']:.4f}",
            f"failures: {budget['failures']}; of them the latent reports < half the threshold: "
            f"{budget['failures_seen_close']}; still moving > half the threshold: {budget['failures_still_moving']}; "
            f"ended at the edge of the visited workspace: {budget['failures_at_edge']} "
            f"(all episodes: {100 * budget['share_at_edge']:.0f}%)",
            "failures' mean |final error| per coordinate: "
            + ", ".join(f"{i}: {v:.4f}" for i, v in enumerate(budget["failure_error_per_coordinate"])),
        ]
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m newtonian_vae.eval.precision", description=__doc__.split("\n")[0])
    ap.add_argument("control_json", type=Path, help="written by nvae control RUN --json PATH")
    ap.add_argument("--controller", default=None, help="label of the controller (default: every one)")
    ap.add_argument("--dims", type=int, default=None, help="position coordinates the distance counts (Fetch: 3)")
    ap.add_argument("--json", type=Path, help="also write the split here")
    args = ap.parse_args(argv)
    try:
        if args.json:
            check_output(args.json, "--json", folder=False)
            check_result_file(args.json, "precision")
        try:
            result = json.loads(args.control_json.read_text())
            controllers = result["controllers"]
        except (OSError, ValueError, KeyError) as e:
            raise UserError(f"{args.control_json}: not the output of nvae control --json ({e})") from None
        labels = [args.controller] if args.controller else list(controllers)
        missing = [c for c in labels if c not in controllers]
        if missing:
            raise UserError(f"--controller {missing[0]}: not in {args.control_json} ({', '.join(controllers)})")
        out = {
            label: error_budget({**controllers[label], "threshold": result["threshold"]}, args.dims) for label in labels
        }
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for label in labels:
        print(markdown(out[label]))
    if args.json:
        write_result(args.json, "precision", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
