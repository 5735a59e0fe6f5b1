"""Issue 32's diagnosis on recorded rollouts: the damping ``dt B`` the prior prefers per latent scale.

    python benchmarks/damping_diagnosis.py DATA [--floor 0.5] [--relative-floor 0.01] [--json OUT]

For each joint of the episodes in DATA (true coordinates, random actions), a latent
``x = k * theta + N(0, 0.05^2)`` is fitted by :func:`newtonian_vae.eval.dynamics.best_transition`
at several scales ``k`` (latent units per radian), once with the absolute floor ``dt^2 C >= floor``
(today's reacher default, 0.5) and once with a floor relative to the latent's spread,
``dt^2 C >= rho * std(x)`` (issue 32's approach 1).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from newtonian_vae.data.episodes import load
from newtonian_vae.eval.dynamics import damping_by_scale

SCALES = (0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 40.0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    p.add_argument("data")
    p.add_argument("--floor", type=float, default=0.5, help="absolute floor on dt^2 C (default: 0.5)")
    p.add_argument("--relative-floor", type=float, default=0.01, help="rho of the relative floor (default: 0.01)")
    p.add_argument("--noise", type=float, default=0.05, help="posterior noise added to the latent (default: 0.05)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    ep = load(Path(a.data))
    n = min(a.episodes, ep.num_episodes)
    rows = []
    for j in range(ep.action_dim):
        q, u = ep.states[:n, :, j], ep.actions[:n, :, j]
        spread = q.std()
        for label in ("none", f"abs {a.floor}", f"rel {a.relative_floor}"):
            for k in SCALES:
                floor = {"n": 0.0, "a": a.floor, "r": a.relative_floor * max(k * spread, a.noise)}[label[0]]
                r = damping_by_scale(q, u, ep.dt, [k], a.noise, floor, a.seed)[0]
                rows.append({"joint": j, "floor": label, **r})
    print(f"{a.data}: dt {ep.dt}, {n} episodes; per-step motion per unit action / spread of each joint:")
    for j in range(ep.action_dim):
        print(f"  joint {j}: spread {ep.states[:n, :, j].std():.3f} rad")
    print(f"{'joint':>5} {'floor':>10} {'k':>6} {'dt B':>7} {'dt^2 C':>8} {'rms':>8} floor binds")
    for r in rows:
        print(
            f"{r['joint']:>5} {r['floor']:>10} {r['scale']:>6.1f} {r['dt_B']:>7.2f} {r['gain']:>8.4f} "
            f"{r['rms']:>8.4f} {r['floor_active']}"
        )
    if a.json:
        a.json.write_text(json.dumps({"data": str(a.data), "noise": a.noise, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
