"""Why a single reacher demonstration can give switching-P a wrong goal: the mixture's starts.

For each demonstration folder (``nvae collect reacher --demos 1 --seed S``) the mixture of
P-controllers is fitted to the run's latent three ways, each scored by its objective
(``-mean log P(u | x)``, lower is better) and by where each goal's P-law alone takes the arm
(``table.goal_report``, the ball it ends nearest and its distance, cm):

- ``kmeans``: the k-means++ starts alone (``nvae imitate --no-ordered-start``);
- ``demonstrator``: one start from the scripted demonstrator's own segmentation (the ball it was
  heading for, from the true state: a diagnosis, not a method), refined as every start is;
- ``ordered``: the k-means++ starts plus the start from the time order (the default), with the
  cut points of :func:`newtonian_vae.imitation.mdn_fit.ordered_segments` beside the demonstrator's.

::

    python benchmarks/mdn_starts.py RUN DEMOS [DEMOS ...] --json PATH
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from newtonian_vae.data.episodes import load
from newtonian_vae.envs.reacher_task import ScriptedReacher
from newtonian_vae.imitation import mdn_fit as M
from newtonian_vae.imitation.demos import encode_demos
from newtonian_vae.imitation.table import ImitateConfig, fit_switching_p, goal_report
from newtonian_vae.io import write_json
from newtonian_vae.protocol import TEST_ROLLOUT_SEED
from newtonian_vae.provenance import code_version
from newtonian_vae.train.run_files import load_model
from newtonian_vae.workflow import run_env


def _demonstrator_targets(states: np.ndarray, steps: int) -> np.ndarray:
    demonstrator, targets = ScriptedReacher(), []
    for t in range(steps):
        demonstrator(states[t])
        targets.append(demonstrator.target)
    return np.array(targets)


def _objective(m, z, u) -> float:
    with torch.no_grad():
        return float(M._objective(m, M.as_tensor(z), M.as_tensor(u), 0.0))


def _goals(sp, lat, env, model, cfg) -> dict:
    report = goal_report(sp, lat, env, model, cfg)
    return {
        "goal_error_cm_by_ball": {str(r["ball"]): round(100 * r["end_effector_error"], 3) for r in report},
        "balls_found": sorted({r["ball"] for r in report}),
        "worst_goal_error_cm": round(100 * max(r["end_effector_error"] for r in report), 3),
    }


def one(model, state, env, demos_dir: Path, cfg: ImitateConfig) -> dict:
    lat = encode_demos(model, load(demos_dir / "episodes.npz"), state["latent_stats"]).first(1)
    z, u = lat.normalise(lat.x[0][:-1]), lat.u[0]
    targets = _demonstrator_targets(lat.states[0], len(u))
    row: dict = {"demos": str(demos_dir)}
    fits = {}
    for name, ordered in (("kmeans", False), ("ordered", True)):
        sp = fits[name] = fit_switching_p(lat, replace(cfg, mdn=replace(cfg.mdn, ordered_start=ordered)))
        row[name] = {"objective": _objective(sp.mdn.model, z, u), **_goals(sp, lat, env, model, cfg)}
    lls = fits["ordered"].mdn.restart_log_likelihoods  # the ordered start is the last one
    row["ordered"]["ordered_start_kept"] = bool(np.nanargmax(lls) == len(lls) - 1)
    # The demonstrator's segmentation as the one start (on the k-means fit's model, already
    # recorded): closed-form laws and gate on it, then the joint refinement every start gets.
    sp = fits["kmeans"]
    m = sp.mdn.model
    M._em(m, z, u, None, cfg.mdn, M.EM_ITERATIONS, targets)
    M._lbfgs(list(m.parameters()), lambda: M._objective(m, M.as_tensor(z), M.as_tensor(u), 0.0), cfg.mdn.iterations)
    with torch.no_grad():
        labels = m.responsibilities(z, u).argmax(1)
    sp.labels[0] = np.concatenate([labels, labels[-1:]])
    row["demonstrator"] = {"objective": _objective(m, z, u), **_goals(sp, lat, env, model, cfg)}
    cuts = M._ordered_assignment(z, u, [len(u)], cfg.mdn.components, (-1.0, 1.0))
    row["cuts"] = {
        "demonstrator": (np.flatnonzero(np.diff(targets)) + 1).tolist(),
        "ordered_segments": (np.flatnonzero(np.diff(cuts)) + 1).tolist(),
    }
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    p.add_argument("run", type=Path, help="a trained reacher run")
    p.add_argument("demos", type=Path, nargs="+", help="folders of one demonstration each")
    p.add_argument("--json", type=Path, required=True, help="where to write the report")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    model, run_cfg, state = load_model(a.run, "cpu")
    env = run_env(run_cfg, a.run)
    cfg = ImitateConfig(demos=[1], methods=["switching-p"], seed=TEST_ROLLOUT_SEED)
    cfg = replace(cfg, mdn=replace(cfg.mdn, seed=cfg.seed))  # as nvae imitate seeds the fit
    rows = []
    for d in a.demos:
        rows.append(one(model, state, env, d, cfg))
        r = rows[-1]
        print(
            f"{d.name}: worst goal kmeans {r['kmeans']['worst_goal_error_cm']:.2f} cm "
            f"(objective {r['kmeans']['objective']:.3f}), demonstrator's segmentation "
            f"{r['demonstrator']['worst_goal_error_cm']:.2f} ({r['demonstrator']['objective']:.3f}), ordered "
            f"{r['ordered']['worst_goal_error_cm']:.2f} ({r['ordered']['objective']:.3f}); cuts {r['cuts']}",
            flush=True,
        )
    summary = {
        name: {
            "demos_with_a_goal_beyond_1.5_cm": sum(r[name]["worst_goal_error_cm"] > 1.5 for r in rows),
            "worst_goal_error_cm_max": max(r[name]["worst_goal_error_cm"] for r in rows),
        }
        for name in ("kmeans", "demonstrator", "ordered")
    }
    summary["demonstrator_below_kmeans_objective"] = sum(
        r["demonstrator"]["objective"] < r["kmeans"]["objective"] for r in rows
    )
    summary["ordered_cuts_equal_demonstrator"] = sum(
        r["cuts"]["demonstrator"] == r["cuts"]["ordered_segments"] for r in rows
    )
    summary["ordered_start_kept"] = sum(r["ordered"]["ordered_start_kept"] for r in rows)
    report = {
        "run": str(a.run),
        "rows": rows,
        "summary": summary,
        "code_version": code_version(),
        "command": f"python benchmarks/mdn_starts.py {a.run} {' '.join(map(str, a.demos))} --json {a.json}",
    }
    write_json(a.json, report)
    print(summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
