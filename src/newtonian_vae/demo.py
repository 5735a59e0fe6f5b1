"""``nvae demo ENV``: collect -> train -> eval -> control, then a short summary."""

from __future__ import annotations

import time
from pathlib import Path

from .pipeline import collect_or_reuse, get_preset, run_config, train_eval_control


def run_demo(env: str, out: Path | None, preset: str, seed: int, device: str = "cpu", log=print) -> dict:
    p = get_preset(env, preset)
    out = Path(out or f"runs/demo_{env}")
    t0 = time.time()
    data_path = out / "data" / "episodes.npz"
    episodes = collect_or_reuse(env, data_path, p, seed, log)
    t_collect = time.time() - t0
    log(f"training a NewtonianVAE for {p.epochs} epochs")
    cfg = run_config(episodes, data_path, p, seed, device)
    result = train_eval_control(out / "run", episodes, cfg, p, seed + 12345, seed + 777, log)
    wall = time.time() - t0
    summary = {"env": env, "preset": preset, "wall_seconds": wall, "collect_seconds": t_collect, **result}
    log("")
    log(f"NewtonianVAE demo on {env} ({preset}), seed {seed}")
    for m in result["correlations"]:
        log(f"  latent axis {m['axis']} <-> true {m['coordinate']}: correlation {m['correlation']:+.4f}")
    for k, rate in result["success"].items():
        log(
            f"  {k:<3} control: {100 * rate:.0f}% of {p.control_episodes} episodes within {result['threshold']:g} "
            f"of the goal (mean final distance {result['mean_final_distance'][k]:.4f})"
        )
    log(f"  wall time {wall / 60:.1f} min (collect {t_collect:.0f} s, train {result['train_seconds']:.0f} s)")
    for w in result["warnings"]:
        log(f"  warning: {w}")
    log(f"  plots: {out / 'run' / 'eval'} and {out / 'run' / 'control'}")
    return summary
