"""``nvae demo ENV``: collect -> train -> eval -> control, then a short summary."""

from __future__ import annotations

import time
from pathlib import Path

from .io import claim_folder, recorded_in, write_json, write_text
from .pipeline import collect_or_reuse, get_preset, run_config, train_eval_control
from .protocol import EVAL_SEED, VALIDATION_CONTROL_SEED
from .provenance import stamped
from .train.config import is_run
from .train.run_files import read_checkpoint


def run_demo(
    env: str,
    out: Path | None,
    preset: str,
    seed: int,
    device: str = "cpu",
    log=print,
    epochs: int | None = None,
    measure_every: int = 1,
) -> dict:
    p = get_preset(env, preset, epochs)
    out = Path(out or f"runs/demo_{env}")
    key = {"env": env, "preset": preset, "seed": seed, "epochs": p.epochs}
    claim_folder(out, "demo", key, legacy=recorded_in("summary.json", "env", "preset", "seed"))
    t0 = time.time()
    data_path = out / "data" / "episodes.npz"
    episodes = collect_or_reuse(env, data_path, p, seed, log)
    t_collect = time.time() - t0
    if not _finished(out / "run", p.epochs):
        log(f"training a NewtonianVAE for {p.epochs} epochs")
    cfg = run_config(episodes, data_path, p, seed, device, measure_every=measure_every)
    result = train_eval_control(out / "run", episodes, cfg, p, seed + EVAL_SEED, seed + VALIDATION_CONTROL_SEED, log)
    wall = time.time() - t0
    summary = {"env": env, "preset": preset, "seed": seed, "wall_seconds": wall, "collect_seconds": t_collect, **result}
    lines = _summary_lines(summary, p, out)
    log("")
    for line in lines:
        log(line)
    write_json(out / "summary.json", stamped(summary))
    write_text(out / "summary.md", "# " + lines[0] + "\n\n" + "\n".join(f"-{line[1:]}" for line in lines[1:]) + "\n")
    return summary


def _finished(run: Path, epochs: int) -> bool:
    path = run / "checkpoint.pt"
    return is_run(run) and path.exists() and read_checkpoint(path).get("epoch", 0) >= epochs


def _summary_lines(summary: dict, p, out: Path) -> list[str]:
    env, preset, seed, result = summary["env"], summary["preset"], summary["seed"], summary
    lines = [f"NewtonianVAE demo on {env} (preset {preset}, {p.epochs} epochs), seed {seed}"]
    for m in result["correlations"]:
        lines.append(f"  latent axis {m['axis']} <-> true {m['coordinate']}: correlation {m['correlation']:+.4f}")
    for k, rate in result["success"].items():
        lines.append(
            f"  {k:<3} control: {100 * rate:.0f}% of {p.control_episodes} episodes within {result['threshold']:g} "
            f"of the goal (mean final distance {result['mean_final_distance'][k]:.4f})"
        )
    trained = "reused the finished run" if result["reused_run"] else f"train {result['call_seconds']:.0f} s"
    if result.get("reused_row"):
        phases = "eval and control reused"
    else:
        phases = f"eval {result['eval_seconds']:.0f} s, control {result['control_seconds']:.0f} s"
    lines.append(
        f"  wall time {summary['wall_seconds'] / 60:.1f} min: collect {summary['collect_seconds']:.0f} s, {trained}, "
        f"{phases} "
        f"(the run's training took {result['train_seconds']:.0f} s over all its sessions)"
    )
    for w in result["warnings"]:
        lines.append(f"  warning: {w}")
    lines.append(f"  plots: {out / 'run' / 'eval'} and {out / 'run' / 'control'}; summary: {out / 'summary.md'}")
    return lines
