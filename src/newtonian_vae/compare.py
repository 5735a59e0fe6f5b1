"""``nvae compare ENV``: the controllability contrast of section 6 (Figs. 2 and 4).

Trains (or reuses) every model on the same data with the same budget and seed, evaluates
each with the same code, runs P, PID and (for models with latent dynamics) MPC with CEM from
the same starts and goals, and writes a report directory::

    OUT/data/episodes.npz
    OUT/MODEL/...                   one run directory per model
    OUT/latent_spaces.png           Fig. 2: every model's latent, coloured by true position
    OUT/convergence_PID.png         Fig. 4: PID (K_p 8, K_i 2, K_d 0.5) per model, plus MPC
    OUT/convergence_P.png           P-only per model
    OUT/report.md, OUT/report.json  the table and the command lines
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

from .io import atomic_path, write_json, write_text  # noqa: E402
from .pipeline import collect_or_reuse, folded_percent, get_preset, run_config, task_cell  # noqa: E402

EVAL_SEED, CONTROL_SEED = 12345, 777
#: Models that get MPC: those with latent dynamics (the paper applied MPC to E2C).
MPC_MODELS = ("newtonian", "e2c")


def run_compare(env: str, out: Path, preset: str, seed: int, models, device: str = "cpu", log=print) -> dict:
    from . import commands
    from .control.cem import CEMConfig
    from .control.pid import PIDGains
    from .eval import plots

    p = get_preset(env, preset)
    out = Path(out)
    data_path = out / "data" / "episodes.npz"
    episodes = collect_or_reuse(env, data_path, p, seed, log)
    rows, controls = {}, {}
    for name in models:
        log(f"{name}: training {p.epochs} epochs")
        run = out / name
        _, summary = commands.run_training(run, episodes, run_config(episodes, data_path, p, seed, device, model=name))
        ev = commands.evaluate_run(run, p.eval_episodes, p.steps, EVAL_SEED, device)
        log(f"{name}: P, PID{' and MPC' if name in MPC_MODELS else ''} control, {p.control_episodes} episodes")
        ctl = commands.control_run(
            run, [PIDGains(8.0, 0.0, 0.0), PIDGains()], p.control_episodes, p.control_steps, CONTROL_SEED,
            device=device, mpc=CEMConfig() if name in MPC_MODELS else None,
        )  # fmt: skip
        controls[name] = ctl["controllers"]
        first = next(iter(ctl["controllers"].values()))
        rows[name] = {
            "correlations": ev["axes"], "min_abs_correlation": ev["min_abs_correlation"], "fold": ev.get("fold"),
            "control_axes": first["axes"], "control_signs": first["signs"],
            "success": {k: v["success_rate"] for k, v in ctl["controllers"].items()},
            "mean_final_distance": {k: v["mean_final_distance"] for k, v in ctl["controllers"].items()},
            "task_precision": {k: v.get("task_precision") for k, v in ctl["controllers"].items()},
            "ms_per_step": {k: 1e3 * v["seconds_per_step"] for k, v in ctl["controllers"].items()},
            "train_seconds": summary["run_seconds"], "epochs": summary["epochs"], "warnings": summary["warnings"],
            "commands": [
                f"nvae train {data_path} --out {run} --model {name} --epochs {p.epochs} --kl-start {p.kl_start:g} "
                f"--kl-end {p.kl_end:g} --seed {seed}",
                f"nvae eval {run} --episodes {p.eval_episodes} --steps {p.steps} --seed {EVAL_SEED}",
                f"nvae control {run} --episodes {p.control_episodes} --steps {p.control_steps} --seed {CONTROL_SEED}"
                f" --gains 8 --gains 8,2,0.5" + (" --mpc" if name in MPC_MODELS else ""),
            ],
        }  # fmt: skip
    threshold = ctl["threshold"]
    for label in ("PID", "P"):
        curves = {f"{m} {label}": c[label] for m, c in controls.items() if label in c}
        if label == "PID":
            curves.update({f"{m} MPC": c["MPC"] for m, c in controls.items() if "MPC" in c})
        plots.convergence(curves, threshold, out / f"convergence_{label}.png", "true distance to goal")
    _tile([out / m / "eval" / "latent_space.png" for m in models], list(models), out / "latent_spaces.png")
    result = {
        "env": env, "preset": preset, "seed": seed, "threshold": threshold, "models": rows,
        "command": f"nvae compare {env} --preset {preset} --seed {seed} --out {out}",
    }  # fmt: skip
    write_json(out / "report.json", result)
    write_text(out / "report.md", markdown(result))
    return result


def _tile(paths: list[Path], titles: list[str], path: Path) -> None:
    fig, axes = plt.subplots(1, len(paths), figsize=(3.6 * len(paths), 3.6), squeeze=False)
    for ax, p, t in zip(axes[0], paths, titles, strict=True):
        ax.imshow(mpimg.imread(p))
        ax.set_title(t)
        ax.axis("off")
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)


def markdown(result: dict) -> str:
    lines = [
        f"# Controllability contrast on `{result['env']}` ({result['preset']} preset, seed {result['seed']})",
        "",
        f"Regenerate: `{result['command']}`. Success: final true distance to the goal < {result['threshold']:g}.",
        "PID gains K_p = 8, K_i = 2, K_d = 0.5 (P: K_p = 8), error in units of each latent's training range;",
        "models without designated position coordinates act on the coordinates matched to the true",
        "position (axes and signs in the table). Folded: share of a grid of true positions where the",
        "latent's orientation on the matched axes reverses, so that a goal image there is ambiguous",
        "(`MODEL/eval/fold_map.png`). Task precision (reacher): mean final finger error to the goal's finger",
        "position and the share of episodes ending within the imitation task's reward condition (0.015, speed < 0.2).",
        "",
        "![latent spaces](latent_spaces.png)",
        "",
        "| model | correlation (axis: coordinate) | folded | control axes (signs) | P success | PID success "
        "| MPC success | mean final distance P / PID / MPC | PID task precision | MPC ms/step | train s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in result["models"].items():
        corr = "; ".join(f"{m['axis']}: {m['coordinate']} {m['correlation']:+.3f}" for m in r["correlations"])
        pairs = zip(r["control_axes"], r["control_signs"], strict=True)
        axes = ", ".join(f"{a} ({'+' if sign > 0 else '-'})" for a, sign in pairs)
        success, d = r["success"], r["mean_final_distance"]
        pct = {k: f"{100 * success[k]:.0f}%" if k in success else "n/a" for k in ("P", "PID", "MPC")}
        dist = " / ".join(f"{d[k]:.3f}" if k in d else "n/a" for k in ("P", "PID", "MPC"))
        mpc_ms = f"{r['ms_per_step']['MPC']:.0f}" if "MPC" in r["ms_per_step"] else "n/a"
        lines.append(
            f"| {name} | {corr} | {folded_percent(r)} | {axes} | {pct['P']} | {pct['PID']} | {pct['MPC']} | {dist} "
            f"| {task_cell(r)} | {mpc_ms} | {r['train_seconds']:.0f} |"
        )
    lines += ["", "![PID convergence](convergence_PID.png) ![P convergence](convergence_P.png)", "", "Commands:", ""]
    for name, r in result["models"].items():
        lines += [f"- {name}:"] + [f"  - `{c}`" for c in r["commands"]]
    return "\n".join(lines) + "\n"
