"""The learned transition matrices A(x, v), B(x, v), C(x, v) of trained NewtonianVAE runs.

    python benchmarks/transition_matrices.py RUN [RUN ...] [--data DATA] [--episodes 20] [--json OUT]

For each run, the frames of ``--episodes`` episodes of DATA (default: the run's training data) are
encoded to posterior means ``x_t``; with ``v_t = (x_t - x_{t-1}) / dt`` and the action ``u_t``, the
transition network gives ``A, B, C`` at every step (state-dependent: ``f(x_t, v_t, u_t)``), as
the ELBO's first prediction uses them. The Full-NewtonianVAE's are full ``(D, D)`` matrices, the
NewtonianVAE's diagonals (taken here as diagonal matrices). Per step, and then as the median and the
5-95% range over all steps:

- ``offdiag``: ``||M - diag(M)||_F / ||diag(M)||_F`` of each matrix (0: diagonal);
- ``eig_A``, ``eig_C``, ``eig_dt2C`` (``dt^2 C``: the latent step per unit action), sorted by real
  part, as real and imaginary parts;
- ``eig_symB``: eigenvalues of ``(B + B^T) / 2`` (all negative: the velocity is damped in every
  direction) and ``eig_dtB`` of ``dt B`` (``dt B`` near -2 cancels the action's step);
- ``eig_gain``: eigenvalues of P-control's loop gain on the controlled axes, ``S C[axes] / h``
  (``S`` the control signs, ``h`` the half range of each axis that scales the error): real parts
  positive means the action drives each latent error towards zero;
- the floor on ``dt^2 C`` (``newtonian.action_gain_min``): its
  value from the run's settings, whether the model's transition applies it, and the ratio of
  ``dt^2 C``'s diagonal to it (the share of steps within 1% of it: "C on the floor").

Writes one JSON (``--json``) with each run's settings and the code version, and prints a table.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

#: Percentiles of the reported range.
RANGE = (5, 95)
#: ``dt^2 C_ii`` within this factor of the floor (either side) counts as on the floor.
ON_FLOOR = 1.01


def offdiag_ratio(m: np.ndarray) -> np.ndarray:
    """``||M - diag(M)||_F / ||diag(M)||_F`` of each of ``m (N, D, D)``: ``(N,)``."""
    d = np.diagonal(m, axis1=-2, axis2=-1)
    off = m - np.einsum("...i,ij->...ij", d, np.eye(m.shape[-1]))
    return np.linalg.norm(off, axis=(-2, -1)) / np.maximum(np.linalg.norm(d, axis=-1), 1e-300)


def sorted_eig(m: np.ndarray) -> np.ndarray:
    """Eigenvalues of each of ``m (N, D, D)``, sorted by real part then imaginary: ``(N, D)`` complex."""
    e = np.linalg.eigvals(m)
    order = np.lexsort((e.imag, e.real), axis=-1)
    return np.take_along_axis(e, order, -1)


def sym_eig(m: np.ndarray) -> np.ndarray:
    """Eigenvalues of the symmetric parts ``(M + M^T) / 2`` of ``m (N, D, D)``, ascending: ``(N, D)``."""
    return np.linalg.eigvalsh((m + np.swapaxes(m, -1, -2)) / 2)


def loop_gain(c: np.ndarray, axes, signs, half_range: np.ndarray) -> np.ndarray:
    """P-control's loop gain ``G (N, du, du)``: the velocity change per unit of each controlled
    error, ``G_ij = s_i C[axes_i, j] / h_{axes_j}``, for ``c (N, D, du)``. The controller's action
    is ``u_j = K_p s_j (x_goal - x)[axes_j] / h_{axes_j}`` (``control/evaluate.py``, ``OnAxes``)."""
    axes, s = list(axes), np.asarray(signs, float)
    h = np.asarray(half_range, float)[axes]
    return s[None, :, None] * c[:, axes, :] / h[None, None, :]


def as_full(m: np.ndarray) -> np.ndarray:
    """Diagonals ``(N, D)`` as diagonal matrices ``(N, D, D)``; full matrices pass through."""
    return np.einsum("...i,ij->...ij", m, np.eye(m.shape[-1])) if m.ndim == 2 else m


def spread(values: np.ndarray) -> dict:
    """Median and the ``RANGE`` percentiles of ``values`` (N, ...) over N, elementwise."""
    lo, hi = np.percentile(values, RANGE, axis=0)
    return {"median": np.median(values, 0).tolist(), "p5": lo.tolist(), "p95": hi.tolist()}


def complex_spread(values: np.ndarray) -> dict:
    return {"real": spread(values.real), "imag": spread(values.imag)}


def floor_of(model) -> dict:
    """The floor on ``dt^2 C`` the model's settings ask for and whether its transition applies it."""
    from newtonian_vae.models.transition import Transition

    c = model.config
    t = model.transition
    applied = isinstance(t, Transition) and t.c_min > 0
    return {
        "action_gain_min": c.action_gain_min,
        "applied": bool(applied),
        "transition": type(t).__name__,
    }


def matrix_stats(model, x: np.ndarray, u: np.ndarray, dt: float, latent_stats: dict) -> dict:
    """``A, B, C`` of ``model``'s transition along episodes of posterior means ``x (E, T + 1, D)``
    and actions ``u (E, T, du)`` (``u_t`` between frames ``t`` and ``t + 1``), at every step
    ``t = 1 .. T - 1`` with ``v_t = (x_t - x_{t-1}) / dt``; the summary described in the module."""
    xt = torch.as_tensor(x[:, 1:-1], dtype=torch.float32)
    vt = torch.as_tensor((x[:, 1:-1] - x[:, :-2]) / dt, dtype=torch.float32)
    ut = torch.as_tensor(u[:, 1:], dtype=torch.float32)
    with torch.no_grad():
        a, b, c = (m.flatten(0, 1).double().numpy() for m in model.transition.matrices(xt, vt, ut))
    a, b, c = as_full(a), as_full(b), as_full(c)
    dt2c = dt**2 * c
    stats = latent_stats or {}
    axes = stats.get("axes", list(range(c.shape[-1])))
    signs = stats.get("signs", [1] * len(axes))
    half = (np.asarray(stats["high"]) - np.asarray(stats["low"])) / 2 if "high" in stats else np.ones(c.shape[1])
    gain = loop_gain(c, axes, signs, np.maximum(half, 1e-8))
    floor = floor_of(model)
    out = {
        "steps": int(len(c)),
        "mean": {"A": a.mean(0).tolist(), "B": b.mean(0).tolist(), "C": c.mean(0).tolist()},
        "offdiag": {k: spread(offdiag_ratio(m)) for k, m in (("A", a), ("B", b), ("C", c))},
        "eig_A": complex_spread(sorted_eig(a)),
        "eig_C": complex_spread(sorted_eig(c)),
        "eig_dt2C": complex_spread(sorted_eig(dt2c)),
        "eig_symB": spread(sym_eig(b)),
        "eig_dtB": complex_spread(sorted_eig(dt * b)),
        "share_symB_negative": float((sym_eig(b)[:, -1] < 0).mean()),
        "control_axes": list(axes),
        "control_signs": list(signs),
        "eig_gain": complex_spread(sorted_eig(gain)),
        "share_gain_stable": float((sorted_eig(gain).real[:, 0] > 0).mean()),
        "diag_dt2C": spread(np.diagonal(dt2c, axis1=-2, axis2=-1)),
        "floor": floor,
    }
    value = floor["action_gain_min"]  # the floor in latent units
    if value > 0:
        ratio = np.diagonal(dt2c, axis1=-2, axis2=-1) / value
        out["floor"]["diag_dt2C_over_floor"] = spread(ratio)
        out["floor"]["share_on_floor"] = float((np.abs(ratio - 1) < ON_FLOOR - 1).mean())
        out["floor"]["share_below_floor"] = float((ratio <= 2 - ON_FLOOR).mean())  # only where it is not applied
    return out


def analyse(run_path: Path, data: Path | None, episodes: int) -> dict:
    """The matrices of the run at ``run_path`` on ``episodes`` episodes of ``data`` (default: its own)."""
    from newtonian_vae.api import load_run
    from newtonian_vae.data.episodes import load

    run = load_run(run_path)
    source = Path(data) if data is not None else Path(run.config.data)
    eps = load(source, mmap=True)
    n = min(episodes, eps.num_episodes)
    frames = eps.frames[:n]
    x = np.stack([run.encode(np.asarray(f)) for f in frames]).astype(np.float64)
    out = matrix_stats(run.model, x, np.asarray(eps.actions[:n], np.float64), run.config.dt, run.latent_stats)
    settings = json.loads((Path(run_path) / "config.json").read_text())
    model_cfg = run.model.config
    return {
        "run": str(run_path),
        "model": run.config.model,
        "data": str(source),
        "data_is_training_data": source.resolve() == Path(run.config.data).resolve(),
        "episodes": n,
        "dt": run.config.dt,
        "acts_on_transition": {
            "transition": model_cfg.transition,
            "transition_std": model_cfg.transition_std,
            "transition_warmup": model_cfg.transition_warmup,
            "action_gain_init": model_cfg.action_gain_init,
            "floor_applied": out["floor"]["applied"],
        },
        **out,
        "settings": settings,
    }


def _fmt(s: dict, i: int = 0) -> str:
    m, lo, hi = (np.atleast_1d(s[k])[i] for k in ("median", "p5", "p95"))
    return f"{m:+.3g} [{lo:+.3g}, {hi:+.3g}]"


def _fmt_eig(s: dict) -> str:
    parts = []
    for i in range(len(s["real"]["median"])):
        im = s["imag"]["median"][i]
        parts.append(_fmt(s["real"], i) + (f" {im:+.2g}i" if abs(im) > 0 else ""))
    return "; ".join(parts)


def table(rows: list[dict]) -> str:
    """One block per run: median [5%, 95%] of each quantity over the steps."""
    lines = []
    for r in rows:
        f = r["floor"]
        on = f.get("share_on_floor")
        lines += [
            f"{r['run']} ({r['model']}, {r['steps']} steps of {r['episodes']} episodes of {r['data']})",
            f"  offdiag A / B / C    {_fmt(r['offdiag']['A'])} / {_fmt(r['offdiag']['B'])} / {_fmt(r['offdiag']['C'])}",
            f"  eig C                {_fmt_eig(r['eig_C'])}",
            f"  eig dt^2 C           {_fmt_eig(r['eig_dt2C'])}",
            f"  eig sym B            {'; '.join(_fmt(r['eig_symB'], i) for i in range(len(r['eig_symB']['median'])))}"
            f"  (all < 0 on {100 * r['share_symB_negative']:.0f}% of steps)",
            f"  eig dt B             {_fmt_eig(r['eig_dtB'])}",
            f"  eig A                {_fmt_eig(r['eig_A'])}",
            f"  eig P loop gain      {_fmt_eig(r['eig_gain'])}"
            f"  (Re > 0 on {100 * r['share_gain_stable']:.0f}% of steps)",
            f"  floor dt^2 C         {f['action_gain_min']}, "
            f"applied: {f['applied']} ({f['transition']})"
            + (
                f", on / below it: {100 * on:.0f} / {100 * f['share_below_floor']:.0f}% of steps"
                if on is not None
                else ""
            ),
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from newtonian_vae.io import write_json
    from newtonian_vae.provenance import stamped

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="+", help="run folders written by nvae train")
    p.add_argument("--data", type=Path, help="episodes.npz (or its folder) to encode (default: each run's own data)")
    p.add_argument("--episodes", type=int, default=20, help="episodes of the data to encode")
    p.add_argument("--json", type=Path, help="write the results here")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    rows = [analyse(r, a.data, a.episodes) for r in a.runs]
    print(table(rows))
    if a.json:
        write_json(
            a.json,
            stamped(
                {
                    "runs": rows,
                    "command": "python benchmarks/transition_matrices.py "
                    + " ".join(
                        [*map(str, a.runs)]
                        + (["--data", str(a.data)] if a.data else [])
                        + ["--episodes", str(a.episodes)]
                    ),
                }
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
