"""Recorded episodes end to end, with no true state anywhere: ``nvae import`` (unpadded frame
names) -> ``nvae train`` (one tiny epoch) -> ``nvae export`` (checked on the recorded frames,
action bounds from the recorded actions) -> the runtime policy driven by the recorded episodes."""

import json

import numpy as np
import pytest
from PIL import Image

from newtonian_vae.cli import main

#: Recorded actions span these per dimension; the exported bounds must be exactly their min / max.
LOW, HIGH = np.array([-0.3, -2.0]), np.array([0.7, 2.0])


def nvae(*args) -> int:
    return main([str(a) for a in args])


def _square_frames(positions, size=48):
    """A white 8-pixel square at each ``(row, col)`` in ``positions`` on a dark background."""
    frames = []
    for r, c in positions:
        im = np.full((size, size, 3), 20, np.uint8)
        im[r : r + 8, c : c + 8] = 255
        frames.append(im)
    return frames


def _record(root, episodes=4, steps=11, seed=0):
    """A robot's recording: frames ``0.png ... 11.png`` (unpadded) of a square that moves by the actions."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    (root / "meta.json").write_text(json.dumps({"dt": 0.1}))
    all_actions = []
    for e in range(episodes):
        u = rng.uniform(LOW, HIGH, (steps, 2)).astype(np.float32)
        u[e % steps] = LOW if e % 2 else HIGH  # every bound is reached, so the export's must equal them
        p = np.cumsum(np.vstack([rng.integers(8, 32, 2), np.round(u * 2)]), axis=0).clip(0, 40).astype(int)
        d = root / f"run{e}"
        (d / "frames").mkdir(parents=True)
        for t, im in enumerate(_square_frames(p)):
            Image.fromarray(im).save(d / "frames" / f"{t}.png")
        np.savetxt(d / "actions.csv", u, delimiter=",", fmt="%.9g")
        all_actions.append(u)
    return np.concatenate(all_actions)


@pytest.mark.slow
def test_recorded_episodes_import_train_export_and_drive_the_runtime_policy(tmp_path, capsys):
    from newtonian_vae.control.evaluate import OnAxes, encode_frame, latent_half_range
    from newtonian_vae.control.pid import PID, PIDGains
    from newtonian_vae.data.episodes import load
    from newtonian_vae.export.runtime import LatentPIDPolicy
    from newtonian_vae.train.run_files import load_model

    actions = _record(tmp_path / "robot")
    data, run, policy_dir = tmp_path / "data", tmp_path / "run", tmp_path / "policy"
    assert nvae("import", tmp_path / "robot", "--out", data) == 0
    episodes = load(data)
    assert episodes.states.shape[-1] == 0 and episodes.env == "recorded"
    assert nvae("train", data, "--out", run, "--epochs", 1, "--batch-size", 4, "--window", 5, "--no-progress") == 0
    js = tmp_path / "export.json"
    assert (
        nvae(
            "export",
            run,
            "--out",
            policy_dir,
            "--gains",
            "0.05,0.01,0.005",
            "--benchmark",
            "--seconds",
            0.2,
            "--json",
            js,
        )
        == 0
    )
    meta = json.loads((policy_dir / "policy.json").read_text())
    assert meta["action_bounds_from"] == "recorded actions"
    assert np.array_equal(meta["action_low"], actions.min(0)) and np.array_equal(meta["action_high"], actions.max(0))
    assert np.allclose(meta["action_low"], LOW) and np.allclose(meta["action_high"], HIGH)
    result = json.loads(js.read_text())
    assert result["frames_from"] == str(data.resolve()) and result["frames_checked"] == 16
    assert result["seconds"] >= 0.2 and result["frames"] >= 1 and result["median_ms"] > 0
    assert abs(result["loop_hz"] * result["seconds"] - result["frames"]) < 1

    # The runtime policy along every recorded episode, against the in-package PID on PyTorch's latents.
    model, cfg, state = load_model(run)
    stats = state["latent_stats"]
    inside = []
    for e in range(episodes.num_episodes):
        goal = episodes.frames[(e + 1) % episodes.num_episodes, -1]
        policy = LatentPIDPolicy(policy_dir, goal_frame=goal)
        pid = OnAxes(
            PID(
                PIDGains(0.05, 0.01, 0.005),
                cfg.dt,
                actions.min(0),
                actions.max(0),
                scale=latent_half_range(stats)[stats["axes"]],
            ),
            stats["axes"],
            stats["signs"],
        )
        x_goal = encode_frame(model, goal)
        for frame in episodes.frames[e]:
            u = policy(frame)
            assert np.abs(u - pid(encode_frame(model, frame), x_goal)).max() <= 1e-4
            assert np.all((actions.min(0) <= u) & (u <= actions.max(0)))
            inside.append(np.all((actions.min(0) < u) & (u < actions.max(0))))
    assert np.mean(inside) > 0.5  # mostly not clipped: the comparison is of the controller, not the bounds
