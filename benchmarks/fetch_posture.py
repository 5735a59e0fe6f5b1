"""Does Fetch's frame depend on the path the gripper took? The arm's posture, replayed.

Fetch's arm has 7 joints for a 3-D gripper position: the posture around a given gripper position
(the upper arm's roll, above all) is not fixed by it. Goal images are rendered by ``set_state``
(the arm pulled there from its home posture); a control episode reaches its end by its own path.
For every episode of a control result (``nvae control RUN --json CONTROL.json``) this replays the
recorded gripper path (the mocap target set to each step's recorded gripper position), holds it
1 s, and compares the arm's 7 joints and the frame with ``set_state`` at the same gripper position:

- ``joint_deg``: the largest joint difference (degrees) and ``joint`` the joint it is on;
- ``frame``: sum |A - B| over the pixels, over the same sum for a 2 cm move of the gripper;
- with ``--run``: ``latent``, the distance between the episode's own last latent and the run's
  latent of the ``set_state`` frame at that position (what the controller saw, against what a goal
  image there would have shown).

``--roll-stiffness K`` sets the joint spring (N m / rad) toward the home posture on the upper arm's
roll joint (0: none, the stock arm; 500 makes the posture a function of the gripper position); by
default the environment's own. With the flag given the replays show what that arm would do, and the
latents are not compared.

::

    python benchmarks/fetch_posture.py CONTROL.json [--run RUN] [--roll-stiffness K] --json PATH
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import mujoco
import numpy as np

from newtonian_vae.envs import make
from newtonian_vae.io import write_json
from newtonian_vae.provenance import code_version

ARM = ("shoulder_pan", "shoulder_lift", "upperarm_roll", "elbow_flex", "forearm_roll", "wrist_flex", "wrist_roll")


def _frame(env) -> np.ndarray:
    mujoco.mj_forward(env.model, env.data)
    return env._renderer.render(env.data).astype(np.float64)


def replay(env, positions: np.ndarray, hold_steps: int = 10) -> np.ndarray:
    """Drive the mocap target through ``positions`` (one per control step) from ``set_state`` at the
    first, then hold the last for ``hold_steps``; returns the frame."""
    env.set_state(np.concatenate([positions[0], np.zeros(4)]))
    for p in list(positions[1:]) + [positions[-1]] * hold_steps:
        env._target, env._speed = np.asarray(p, float).copy(), np.zeros(4)
        env._apply_target()
        mujoco.mj_step(env.model, env.data, nstep=env._n_substeps)
    return _frame(env)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    p.add_argument("control", type=Path, help="nvae control RUN --json output of a Fetch run")
    p.add_argument("--run", type=Path, help="the run, to compare its latents too")
    p.add_argument("--controller", default="PID")
    p.add_argument("--roll-stiffness", type=float, default=None, help="spring on the upper arm's roll (N m / rad)")
    p.add_argument("--json", type=Path, required=True)
    a = p.parse_args(argv)
    result = json.loads(a.control.read_text())
    if result.get("env") != "fetch":
        print(f"error: {a.control}: a control result of {result.get('env')!r}, not fetch", file=sys.stderr)
        return 2
    ctl = result["controllers"][a.controller]
    env = make("fetch")
    joints = [env.model.joint(f"robot0:{n}_joint") for n in ARM]
    adr = [j.qposadr[0] for j in joints]
    if a.roll_stiffness is not None:
        env.set_roll_stiffness(a.roll_stiffness)
    model = axes = None
    if a.run:
        import torch

        from newtonian_vae.train.run_files import load_model

        torch.set_num_threads(1)
        model, _, _ = load_model(a.run, "cpu")
        axes = ctl["axes"][:3]

    def encode(frame):
        with torch.no_grad():
            return model.encode_mean(torch.from_numpy(frame.astype(np.uint8)[None])).numpy()[0][axes]

    centre = np.concatenate([env.center, [0.05]])
    here = env.set_state(np.r_[centre, np.zeros(4)]).astype(np.float64)
    two_cm = np.abs(here - env.set_state(np.r_[centre + [0.02, 0, 0, 0], np.zeros(4)])).sum()
    rows = []
    for e in ctl["episodes"]:
        pos = np.asarray(e["positions"], float)
        replayed = replay(env, pos)
        q_path = env.data.qpos[adr].copy()
        at = env.position()
        rest = env.set_state(np.concatenate([at, np.zeros(4)])).astype(np.float64)
        dq = np.degrees(np.abs(q_path - env.data.qpos[adr]))
        row = {
            "final_error": float(np.linalg.norm(pos[-1, :3] - np.asarray(e["goal"])[:3])),
            "joint_deg": float(dq.max()),
            "joint": ARM[int(dq.argmax())],
            "frame": float(np.abs(replayed - rest).sum() / two_cm),
        }
        if model is not None and a.roll_stiffness is None:
            row["latent"] = float(np.linalg.norm(np.asarray(e["latents"])[-1][axes] - encode(rest)))
        rows.append(row)
    env.close()
    threshold = result["threshold"]
    fail = [r for r in rows if r["final_error"] >= threshold]
    ok = [r for r in rows if r["final_error"] < threshold]

    def summary(group):
        out = {"episodes": len(group)}
        for k in ("joint_deg", "frame", "latent"):
            v = [r[k] for r in group if k in r]
            if v:
                out[k] = {"median": float(np.median(v)), "max": float(np.max(v))}
        return out

    doc = {
        "control": str(a.control),
        "run": str(a.run) if a.run else None,
        "roll_stiffness": a.roll_stiffness,
        "failures": summary(fail),
        "successes": summary(ok),
        "failed_episodes": fail,
        "episodes": rows,
        "command": "python benchmarks/fetch_posture.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "code_version": code_version(),
    }
    write_json(a.json, doc)
    for name, group in (("failures", fail), ("successes", ok)):
        s = summary(group)
        parts = [f"{k} median {v['median']:.3g} max {v['max']:.3g}" for k, v in s.items() if k != "episodes"]
        print(f"{name} ({s['episodes']}): " + "; ".join(parts))
    print(
        "failures, each: " + "; ".join(f"{r['joint_deg']:.0f} deg ({r['joint']}), frame {r['frame']:.2f}" for r in fail)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
