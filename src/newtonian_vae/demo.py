"""``nvae demo ENV``: collect -> train -> eval -> control, then a short summary."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .errors import UserError


@dataclass
class DemoPreset:
    """Budget of one demo run."""

    episodes: int
    steps: int
    epochs: int
    kl_start: float
    kl_end: float
    eval_episodes: int
    control_episodes: int
    control_steps: int


#: ``default`` fits the 15-minute CPU budget of a 2-core machine; ``tiny`` is for tests.
PRESETS = {
    "point_mass": {
        "default": DemoPreset(200, 100, 16, 3.0, 6.0, 20, 50, 50),
        "tiny": DemoPreset(6, 12, 1, 0.0, 1.0, 2, 2, 4),
    },
}


def run_demo(env: str, out: Path | None, preset: str, seed: int, device: str = "cpu", log=print) -> dict:
    from . import commands
    from .control.pid import PIDGains
    from .data.collect import random_rollouts
    from .data.episodes import load

    if env not in PRESETS:
        commands._make_env(env)  # unknown names get the registry's message
        raise UserError(f"no demo for environment {env!r} yet; demos exist for: {', '.join(sorted(PRESETS))}")
    if preset not in PRESETS[env]:
        raise UserError(f"--preset must be one of {', '.join(PRESETS[env])}, got {preset!r}")
    p = PRESETS[env][preset]
    out = Path(out or f"runs/demo_{env}")
    t0 = time.time()

    data_path = out / "data" / "episodes.npz"
    if data_path.exists():
        episodes = load(data_path)
        log(f"[1/4] reusing {data_path}")
    else:
        e = commands._make_env(env)
        try:
            log(f"[1/4] collecting {p.episodes} random episodes x {p.steps} steps")
            episodes = random_rollouts(e, p.episodes, p.steps, seed)
        finally:
            e.close()
        episodes.save(data_path)
    t_collect = time.time() - t0

    log(f"[2/4] training a NewtonianVAE for {p.epochs} epochs")
    from .models.newtonian import NewtonianConfig
    from .train.trainer import RunConfig, TrainConfig

    cfg = RunConfig(
        data=str(data_path.resolve()), env=episodes.env, dt=episodes.dt, action_dim=episodes.action_dim,
        image_size=episodes.image_size, newtonian=NewtonianConfig(dt=episodes.dt),
        train=TrainConfig(epochs=p.epochs, kl_start=p.kl_start, kl_end=p.kl_end, seed=seed, device=device),
    )  # fmt: skip
    run = out / "run"
    _, train_summary = commands.run_training(run, episodes, cfg)
    t_train = time.time() - t0 - t_collect

    log("[3/4] evaluating the latent space on held-out rollouts")
    ev = commands.evaluate_run(run, p.eval_episodes, p.steps, seed + 12345, device)
    log(f"[4/4] P and PID control, {p.control_episodes} episodes")
    ctl = commands.control_run(
        run, [PIDGains(8.0, 0.0, 0.0), PIDGains()], p.control_episodes, p.control_steps, seed + 777, device=device
    )
    wall = time.time() - t0
    summary = {
        "env": env, "preset": preset, "seed": seed, "wall_seconds": wall,
        "collect_seconds": t_collect, "train_seconds": t_train,
        "train_frames_per_s": train_summary["frames_per_s"],
        "correlations": ev["axes"], "min_abs_correlation": ev["min_abs_correlation"],
        "linear_fit_rmse": ev["linear_fit_rmse"],
        "success": {k: v["success_rate"] for k, v in ctl["controllers"].items()},
        "mean_final_distance": {k: v["mean_final_distance"] for k, v in ctl["controllers"].items()},
        "threshold": ctl["threshold"], "warnings": train_summary["warnings"],
        "figures": ev["figures"] + ctl["figures"], "run": str(run),
    }  # fmt: skip
    log("")
    log(f"NewtonianVAE demo on {env} ({preset}), seed {seed}")
    for m in ev["axes"]:
        log(f"  latent axis {m['axis']} <-> true {m['coordinate']}: correlation {m['correlation']:+.4f}")
    for k, v in ctl["controllers"].items():
        log(
            f"  {k:<3} control: {100 * v['success_rate']:.0f}% of {len(v['episodes'])} episodes within "
            f"{ctl['threshold']:g} of the goal (mean final distance {v['mean_final_distance']:.4f})"
        )
    log(f"  wall time {wall / 60:.1f} min (collect {t_collect:.0f} s, train {t_train:.0f} s)")
    for w in train_summary["warnings"]:
        log(f"  warning: {w}")
    log(f"  plots: {out / 'run' / 'eval'} and {out / 'run' / 'control'}")
    return summary
