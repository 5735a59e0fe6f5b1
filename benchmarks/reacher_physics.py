"""Table 1's ceiling on both reacher arms: the scripted demonstrator's sequential reward at several
action-noise levels, and how much noise-only torques move each arm.

This project's reacher has 5x dm_control's joint damping and a rotor inertia (``PHYSICS["project"]``);
``reacher_stock`` has dm_control's damping and none (``PHYSICS["stock"]``). For each arm and each
noise std, the true-state demonstrator (:class:`DemonstratorPolicy`) runs from the demonstrations'
starts (clean: 120 steps, noisy: 220, as Table 1) and is scored by the task's reward; noise-only
torques ``N(0, std^2)`` from the same starts give the share of steps below the reward's speed
bound and the median joint speed::

    python benchmarks/reacher_physics.py --rollouts 100 --seed 7 --json benchmarks/reacher_physics.json
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from newtonian_vae.envs import make
from newtonian_vae.envs.reacher_task import CLEAN_HORIZON, NOISY_HORIZON, SPEED_TOLERANCE
from newtonian_vae.imitation.policies import DemonstratorPolicy
from newtonian_vae.imitation.rollout import evaluate, mean_ci95, starts
from newtonian_vae.io import write_json
from newtonian_vae.provenance import code_version

ARMS = ("reacher", "reacher_stock")
NOISE = (0.0, 0.25, 0.5, 1.0)


def noise_only(env, start_states: np.ndarray, std: float, steps: int, seed: int) -> dict:
    """Share of steps below the speed bound and median joint speed under torques ``N(0, std^2)``."""
    speeds = []
    for i, s in enumerate(start_states):
        rng = np.random.default_rng([seed, i])
        env.place(s)
        for _ in range(steps):
            env.advance(np.clip(std * rng.normal(size=2), -1, 1))
            speeds.append(float(np.linalg.norm(env.state()[2:4])))
    speeds = np.asarray(speeds)
    return {"below_speed_bound": float(np.mean(speeds < SPEED_TOLERANCE)), "median_speed": float(np.median(speeds))}


def measure(rollouts: int, seed: int) -> dict:
    start_states = starts(rollouts, seed)
    out = {}
    for arm in ARMS:
        env = make(arm)
        rows = []
        for std in NOISE:
            steps = CLEAN_HORIZON if std == 0 else NOISY_HORIZON
            t0 = time.time()
            policy = DemonstratorPolicy(env.demonstrator())
            rewards = [r.reward for r in evaluate(env, None, policy, start_states, steps, std, seed + 202)]
            mean, ci = mean_ci95(rewards)
            row = {"noise_std": std, "steps": steps, "demonstrator_reward": mean, "ci95": ci}
            if std > 0:
                row["noise_only"] = noise_only(env, start_states, std, steps, seed + 303)
            row["seconds"] = time.time() - t0
            rows.append(row)
            line = f"{arm} noise {std:g}: demonstrator {mean:.2f} ± {ci:.2f}"
            if std > 0:
                moved = row["noise_only"]
                line += (
                    f"; noise only: {100 * moved['below_speed_bound']:.0f}% of steps below the speed bound, "
                    f"median speed {moved['median_speed']:.2f} rad/s"
                )
            print(line, flush=True)
        env.close()
        out[arm] = rows
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    p.add_argument("--rollouts", type=int, default=100, help="start states per arm and noise level")
    p.add_argument("--seed", type=int, default=7, help="seed of the starts and the noise (Table 1's rollouts: 7)")
    p.add_argument("--json", type=Path, required=True, help="where to write the results")
    a = p.parse_args(argv)
    if a.rollouts < 1:
        p.error(f"--rollouts must be at least 1, got {a.rollouts}")
    results = measure(a.rollouts, a.seed)
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "python": sys.version.split()[0]}
    command = f"python benchmarks/reacher_physics.py --rollouts {a.rollouts} --seed {a.seed} --json {a.json}"
    write_json(
        a.json,
        {
            "rollouts": a.rollouts,
            "seed": a.seed,
            "arms": results,
            "code_version": code_version(),
            "machine": machine,
            "command": command,
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
