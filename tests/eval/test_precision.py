import json

import numpy as np
import pytest

from newtonian_vae.eval.precision import error_budget, main


def _result(bias: float, still: bool) -> dict:
    """Latents ``x = 2 p + 1`` on every step; the goal image's code is off by ``bias`` metres in x."""
    rng = np.random.default_rng(0)
    episodes = []
    for _ in range(6):
        goal = rng.uniform(-0.2, 0.2, 2)
        start = rng.uniform(-0.2, 0.2, 2)
        end = goal + np.array([0.05, 0.0])  # 5 cm short of the goal in x
        w = np.linspace(0, 1, 11)[:, None] if not still else np.minimum(np.linspace(0, 2, 11), 1)[:, None]
        p = start + w * (end - start)
        x = 2 * p + 1
        x_goal = 2 * (goal + np.array([bias, 0.0])) + 1
        episodes.append(
            {"goal": goal.tolist(), "positions": p.tolist(), "latents": x.tolist(), "x_goal": x_goal.tolist()}
        )
    return {"controller": "PID", "axes": [0, 1], "threshold": 0.02, "episodes": episodes}


def test_an_error_the_latent_reports_is_seen_and_one_from_a_biased_goal_code_is_not():
    honest = error_budget(_result(bias=0.0, still=True))
    assert honest["median"]["true"] == pytest.approx(0.05) and honest["mean_true"] == pytest.approx(0.05)
    assert honest["median"]["seen"] == pytest.approx(0.05) and honest["median"]["unseen"] == pytest.approx(0, abs=1e-9)
    assert honest["failures"] == 6 and honest["failures_seen_close"] == 0 and honest["failures_still_moving"] == 0
    assert honest["failure_error_per_coordinate"] == pytest.approx([0.05, 0.0])  # the misses lie along x
    biased = error_budget(_result(bias=0.05, still=True))  # the goal's code sits where the mass ended
    assert biased["median"]["seen"] == pytest.approx(0, abs=1e-9) and biased["median"]["unseen"] == pytest.approx(0.05)
    assert biased["failures_seen_close"] == 6
    moving = error_budget(_result(bias=0.0, still=False))
    assert moving["failures_still_moving"] == 6


def test_the_command_reads_control_json_and_names_a_missing_controller(tmp_path, capsys):
    path = tmp_path / "control.json"
    path.write_text(json.dumps({"threshold": 0.02, "controllers": {"PID": _result(0.0, True)}}))
    assert main([str(path), "--json", str(tmp_path / "split.json")]) == 0
    assert json.loads((tmp_path / "split.json").read_text())["PID"]["failures"] == 6
    assert main([str(path), "--controller", "P"]) == 2
    assert "--controller P" in capsys.readouterr().err
    assert main([str(tmp_path / "missing.json")]) == 2


def test_a_final_position_at_the_lowest_or_highest_visited_coordinate_counts_at_the_edge():
    result = _result(bias=0.0, still=True)
    pos = np.concatenate([np.asarray(e["positions"]) for e in result["episodes"]])
    inside = error_budget(result)
    pinned = result["episodes"][0]
    pinned["positions"][-1][1] = float(pos[:, 1].max())  # the last step at the top of the visited y range
    pinned["latents"][-1] = (2 * np.asarray(pinned["positions"][-1]) + 1).tolist()
    edged = error_budget(result)
    assert edged["per_episode"][0]["at_edge"] and edged["failures_at_edge"] == inside["failures_at_edge"] + 1
    assert edged["share_at_edge"] == pytest.approx(inside["share_at_edge"] + 1 / 6)
