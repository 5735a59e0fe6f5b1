"""Fetch's posture diagnosis (benchmarks/fetch_posture.py) on paths with a known answer."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    "fetch_posture", Path(__file__).parents[2] / "benchmarks" / "fetch_posture.py"
)
fp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fp)


@pytest.fixture(scope="module")
def fetch():
    from newtonian_vae.envs import make

    env = make("fetch")
    yield env
    env.close()


def _path(env, start, goal, steps=60):
    """Gripper positions of a PD law on the true state from ``start`` to ``goal`` (offsets from the centre)."""
    start, goal = env.center + np.asarray(start), env.center + np.asarray(goal)
    env.set_state(np.concatenate([start, [0.05], np.zeros(4)]))
    positions = [env.position()]
    for _ in range(steps):
        s = env.state()
        env.step(np.clip(np.r_[20 * (goal - s[:3]) - 4 * s[4:7], 0.0], -1, 1))
        positions.append(env.position())
    return np.array(positions)


@pytest.mark.slow
def test_a_path_to_a_high_corner_ends_in_another_posture_and_the_roll_spring_removes_it(fetch, tmp_path):
    corner = _path(fetch, [-0.15, 0.15, -0.10], [-0.13, -0.10, 0.14])
    near = _path(fetch, [0.02, 0.0, 0.0], [0.0, 0.02, 0.01], steps=20)
    episodes = [
        {"positions": corner.tolist(), "goal": (corner[-1] + [0.05, 0, 0, 0]).tolist()},  # a miss
        {"positions": near.tolist(), "goal": near[-1].tolist()},
    ]
    control = tmp_path / "control.json"
    control.write_text(json.dumps({"env": "fetch", "threshold": 0.02, "controllers": {"PID": {"episodes": episodes}}}))
    assert fp.main([str(control), "--roll-stiffness", "0", "--json", str(tmp_path / "stock.json")]) == 0
    stock = json.loads((tmp_path / "stock.json").read_text())
    (miss,) = stock["failed_episodes"]
    assert miss["joint"] == "upperarm_roll" and miss["joint_deg"] > 45 and miss["frame"] > 0.5
    assert stock["successes"]["joint_deg"]["max"] < 2
    assert fp.main([str(control), "--roll-stiffness", "500", "--json", str(tmp_path / "spring.json")]) == 0
    spring = json.loads((tmp_path / "spring.json").read_text())
    assert spring["failures"]["joint_deg"]["max"] < 5 and spring["roll_stiffness"] == 500
