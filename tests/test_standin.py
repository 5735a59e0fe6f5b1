"""``standin.score``, Fig. 6's metric, on a synthetic segmentation whose answer is known: the latent
is the true gripper position, and the fitted mixture is replaced by one with given goals and
responsibilities."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from newtonian_vae import standin
from newtonian_vae.imitation import segment

#: Frames of the episode; the last 20 + 20 are held out (validation, then test).
T, VAL, TEST = 120, 20, 20
#: Component ``c`` of the mixture stands for target ``PERM[c]``.
PERM = np.array([3, 0, 5, 1, 4, 2])


def _episode():
    """Positions ``(T, 3)`` and labels ``(T,)``: the arm goes to targets 1, 2, ..., 5, 0, 1, ... in
    segments of 6 frames, 3 on the way and 3 at the target's dwell point, which lies
    ``0.005 (k + 1)`` m above target ``k``."""
    targets = standin.hexagon(np.array([1.2, 0.7, 0.5]), 0.3)
    offsets = 0.005 * np.arange(1, 7)
    dwell = targets + offsets[:, None] * np.array([0.0, 0.0, 1.0])
    positions, labels, here = [], [], dwell[0]
    for n in range(T // 6):
        k = (n + 1) % 6
        positions += [here + s * (dwell[k] - here) for s in (0.25, 0.5, 0.75)] + [dwell[k]] * 3
        labels += [k] * 6
        here = dwell[k]
    return np.array(positions), np.array(labels), targets, offsets, dwell


def _stub_run(monkeypatch, latent: np.ndarray, actions: np.ndarray) -> None:
    """``standin.score``'s run and data replaced: frames are frame indices, encoded to ``latent``, and
    the one episode's actions are ``actions``."""

    class Model:
        def encode_mean(self, frames):
            return torch.from_numpy(latent[frames.numpy()])

        def decode(self, x):
            return torch.zeros(len(x), 3, 8, 8)

    low, high = latent.min(0) - 0.1, latent.max(0) + 0.1
    cfg = SimpleNamespace(train=SimpleNamespace(val_frames=VAL, test_frames=TEST))
    state = {"latent_stats": {"low": low.tolist(), "high": high.tolist()}}
    monkeypatch.setattr(standin, "load_model", lambda run: (Model(), cfg, state))
    monkeypatch.setattr(standin, "load", lambda data: SimpleNamespace(frames=np.arange(T)[None], actions=actions[None]))


def test_score_gives_the_goal_errors_and_segment_accuracy_of_a_known_segmentation(tmp_path, monkeypatch):

    positions, labels, targets, offsets, dwell = _episode()
    inverse = np.argsort(PERM)  # the component of each target
    test = np.arange(T - TEST, T - 1)  # the held-out frames that have an action
    wrong = test[[0, 5, 11]]  # given to the next target's component
    component = np.where(np.isin(test, wrong), inverse[(labels[test] + 1) % 6], inverse[labels[test]])

    _stub_run(monkeypatch, positions, np.zeros((T - 1, 3), np.float32))  # the latent is the true position
    fitted = []

    class Mixture:
        def goals_latent(self):
            return dwell[PERM]  # component c's goal: the dwell point of its target

        def responsibilities(self, x, u):
            assert np.array_equal(x, positions[test]) and u.shape == (len(test), 3)
            return np.eye(6)[component]

    def fit(z, u, speed, cfg, center, scale):
        fitted.append((len(z), len(u), len(speed), cfg.components))
        return Mixture()

    monkeypatch.setattr(segment, "fit_mdn", fit)
    result = standin.score(tmp_path / "run", tmp_path / "data", positions, labels, targets, 0, 1.0, tmp_path, "bound")
    assert fitted == [(T - TEST - 1,) * 3 + (6,)]  # fitted on the training and validation frames
    assert result["goal_components_by_target"] == inverse.tolist()
    assert result["goal_errors_m"] == pytest.approx(offsets)  # target k's goal stands for its dwell point
    assert result["test_frames"] == len(test) == 19
    assert result["segment_accuracy"] == pytest.approx(16 / 19)
    assert (tmp_path / "standin_segmentation.png").exists()
    first = (tmp_path / "standin_segmentation.png").read_bytes()
    again = standin.score(tmp_path / "run", tmp_path / "data", positions, labels, targets, 0, 1.0, tmp_path, "recorded")
    assert again["figure"].endswith("standin_segmentation_recorded.png")  # a second fit keeps the first's figure
    assert (tmp_path / "standin_segmentation.png").read_bytes() == first


def test_score_in_the_action_chart_fits_and_segments_the_charts_coordinates(tmp_path, monkeypatch):
    """``chart="action"``: the mixture sees the chart of the normalised latent (fitted on the training
    and validation frames), not the latent; its goals stand for the nearest training frame's position."""
    positions, labels, targets, offsets, dwell = _episode()
    latent = np.c_[positions[:, 0] + 3 * positions[:, 1] ** 2, positions[:, 1:]]  # a warped latent
    actions = (np.diff(positions, axis=0) / 0.01).astype(np.float32)  # velocity commands: the chart is the position

    _stub_run(monkeypatch, latent, actions)
    test = np.arange(T - TEST, T - 1)
    seen = {}

    class Mixture:
        def goals_latent(self):
            return seen["z"][[int(np.argmax(labels[: T - TEST - VAL] == k)) + 3 for k in PERM]]

        def responsibilities(self, x, u):
            seen["x"] = x
            return np.eye(6)[np.argsort(PERM)[labels[test]]]

    def fit(z, u, speed, cfg, center, scale):
        seen["z"], seen["center"], seen["scale"], seen["restarts"] = z, center, scale, cfg.restarts
        return Mixture()

    monkeypatch.setattr(segment, "fit_mdn", fit)
    result = standin.score(
        tmp_path / "run", tmp_path / "data", positions, labels, targets, 0, 1.0, tmp_path, "recorded", "action", 32
    )
    assert seen["restarts"] == 32 and np.array_equal(seen["center"], np.zeros(3))
    assert seen["z"].shape == (T - TEST - 1, 3)  # one coordinate per action, on the fitted frames
    # the chart of this latent is the position (up to an affine map): its test coordinates are too
    X = np.c_[seen["x"], np.ones(len(test))]
    coef = np.linalg.lstsq(X, positions[test], rcond=None)[0]
    assert np.abs(X @ coef - positions[test]).max() < 1e-3
    assert result["goal_errors_m"] == pytest.approx(offsets, abs=1e-6)
    assert result["segment_accuracy"] == 1.0
    assert result["figure"].endswith("standin_segmentation_action_recorded_r32.png")
