"""DMPs in the latent space: the fit, closed loop on an oracle encoder, and ``nvae dmp`` end to end."""

import json

import numpy as np
import pytest
import torch

from newtonian_vae.cli import main
from newtonian_vae.data.paths import default_start, path_demonstration, unit_path
from newtonian_vae.imitation import path_following as pf
from newtonian_vae.imitation.dmp import DMPConfig, DMPPolicy, LatentDMP, action_for
from newtonian_vae.models.base import LatentModel


def nvae(*args) -> int:
    return main([str(a) for a in args])


def test_a_dmp_fitted_to_a_known_trajectory_reproduces_it_open_loop():
    y = 0.1 * unit_path("g", 100) + np.array([0.3, -0.2])
    dmp = LatentDMP(y, 0.1)
    ol = dmp.open_loop()
    assert np.linalg.norm(ol - y, axis=1).max() < 0.03 * 0.1  # within 3% of the radius
    assert np.linalg.norm(ol[-1] - y[-1]) < 1e-3
    # The PD part alone, from another start, converges to the same goal.
    late = dmp.open_loop(start=y[0] + 0.05, steps=200)
    assert np.linalg.norm(late[-1] - y[-1]) < 1e-3
    held = LatentDMP(np.c_[y, np.linspace(0, 1, 101)], 0.1, DMPConfig(dims=(0, 1)))
    assert np.allclose(held.open_loop()[:, 2], 0.0, atol=1e-9)  # coordinate 2 held at its start
    with pytest.raises(ValueError, match="--dims"):
        LatentDMP(y, 0.1, DMPConfig(dims=(0, 5)))


class Oracle(LatentModel):
    """Latent = the point mass's true position; dynamics = a per-axis linear fit of its steps."""

    def __init__(self, env, episodes):
        super().__init__()
        self.env, self.dt, self.latent_dim = env, env.dt, 2
        self.dummy = torch.nn.Parameter(torch.zeros(1))
        s, u = episodes.states, episodes.actions
        x, v = s[:, :, :2], np.zeros_like(s[:, :, :2])
        v[:, 1:] = np.diff(x, axis=1) / self.dt
        acc = (v[:, 2:] - v[:, 1:-1]) / self.dt  # v_{t+1} = v_t + dt (a x_t + b v_t + c u_t)
        self.abc = []
        for i in range(2):
            design = np.stack([x[:, 1:-1, i].ravel(), v[:, 1:-1, i].ravel(), u[:, 1:, i].ravel()], 1)
            self.abc.append(np.linalg.lstsq(design, acc[..., i].ravel(), rcond=None)[0])
        self.abc = torch.tensor(np.array(self.abc), dtype=torch.float32)

    def encode(self, frames):
        p = torch.tensor(self.env.position(), dtype=torch.float32)[None].expand(len(frames), -1)
        return p, torch.ones_like(p)

    def decode(self, x):
        raise NotImplementedError

    def loss(self, batch, kl_weight):
        raise NotImplementedError

    def imagine(self, x_prev, x, actions):
        a, b, c = self.abc.T
        v, out = (x - x_prev) / self.dt, []
        for k in range(actions.shape[1]):
            v = v + self.dt * (a * x + b * v + c * actions[:, k])
            x = x + self.dt * v
            out.append(x)
        return torch.stack(out, 1)


@pytest.fixture(scope="module")
def oracle(point_mass):
    from newtonian_vae.data.collect import random_rollouts

    return Oracle(point_mass, random_rollouts(point_mass, 20, 30, seed=5, progress=False))


def test_action_for_inverts_the_models_transition(oracle):
    x_prev, x = np.array([0.0, 0.1]), np.array([0.01, 0.1])
    u_true = torch.tensor([[[0.3, -0.6]]])
    target = oracle.imagine(torch.tensor(x_prev[None]).float(), torch.tensor(x[None]).float(), u_true)[0, 0].numpy()
    a = (target - 2 * x + x_prev) / oracle.dt**2
    u = action_for(oracle, x_prev, x, a, oracle.dt, -np.ones(2), np.ones(2))
    assert np.allclose(u, [0.3, -0.6], atol=1e-3)


def test_the_dmp_in_closed_loop_on_an_oracle_encoder_tracks_the_demonstrated_g(oracle, point_mass):
    env = point_mass
    start = default_start(env, "g", 60)
    demo = path_demonstration(env, "g", 60, start)
    dmp = LatentDMP(demo.states[0, :, :2], env.dt)
    policy = DMPPolicy(dmp, oracle, env.action_low, env.action_high)
    r = pf.rollout(oracle, env, policy, start, 72)
    score = pf.path_error(r["positions"], demo.states[0, :, :2], env)
    assert score["rms_m"] < 0.005 and score["final_error_m"] < 0.005
    moved = pf.rollout(oracle, env, policy, start + np.array([0.05, 0.0]), 72)
    assert pf.path_error(moved["positions"], demo.states[0, :, :2], env)["rms_m"] < 0.02


def test_path_error_finds_the_delay():
    from newtonian_vae.envs.point_mass import PointMass

    demo = np.c_[np.linspace(0, 1, 11), np.zeros(11)]
    late = np.concatenate([np.repeat(demo[:1], 3, 0), demo])
    score = pf.path_error(late, demo, PointMass.__new__(PointMass))
    assert score["lag_steps"] == 3 and score["rms_m"] == 0.0 and score["final_error_m"] == 0.0
    no_delay = np.sqrt(np.mean(np.linalg.norm(late[: len(demo)] - demo, axis=-1) ** 2))
    assert score["rms_m_no_delay"] == pytest.approx(no_delay) and no_delay > 0.2


@pytest.mark.parametrize("demo", ["visual", "latent"])
@pytest.mark.slow
def test_tiny_dmp_runs_end_to_end_and_is_reproducible(tiny_pm_run, tmp_path, demo):
    args = [
        "dmp",
        tiny_pm_run,
        "--demo",
        demo,
        "--preset",
        "tiny",
        "--rollouts",
        2,
        "--start-offsets",
        "0,0.05",
        "--seed",
        4,
    ]
    assert nvae(*args, "--out", tmp_path / "a", "--json", tmp_path / "a.json") == 0
    result = json.loads((tmp_path / "a.json").read_text())
    assert [(r["demo"], r["start_offset"]) for r in result["rollouts"]] == [(demo, 0.0)] * 2 + [(demo, 0.05)] * 2
    for r in result["rollouts"]:
        assert r["rms_m"] >= 0 and r["final_error_m"] >= 0 and np.isfinite(r["rms_m"])
    moved = [np.array(r["start"][:2]) for r in result["rollouts"][2:]]
    base = np.array(result["rollouts"][0]["start"][:2])
    assert all(np.linalg.norm(m - base) == pytest.approx(0.05) for m in moved)
    for f in result["figures"]:
        assert (tmp_path / "a" / f.split("/")[-1]).stat().st_size > 1000
    assert nvae(*args, "--out", tmp_path / "b", "--json", tmp_path / "b.json") == 0
    again = json.loads((tmp_path / "b.json").read_text())
    assert again["rollouts"] == result["rollouts"]


def test_bad_input_gives_one_line_errors(tiny_pm_run, tmp_path, capsys, tiny_episodes):
    from dataclasses import replace

    other = tmp_path / "other.npz"
    replace(tiny_episodes, env="reacher").save(other)
    short = tmp_path / "short.npz"
    one = tiny_episodes.subset(slice(0, 1))
    replace(one, frames=one.frames[:, :6], actions=one.actions[:, :5], states=one.states[:, :6]).save(short)
    cases = [
        (["--demo-episodes", other], "an episode of reacher, but the run is on point_mass"),
        (["--demo-episodes", short], "6 frames; a path needs at least 10"),
        (["--start-offsets", "0,0.5"], "--start-offsets 0.5: a start"),
        (["--start-offsets", "near"], "--start-offsets must be"),
        (["--rollouts", "0"], "--rollouts must be at least 1"),
        (["--demo", "latent", "--demo-episodes", other], "--demo-episodes goes with --demo visual"),
    ]
    for flags, message in cases:
        out = tmp_path / "out"
        assert nvae("dmp", tiny_pm_run, "--preset", "tiny", "--out", out, *flags) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, (flags, err)
        assert not (out / "dmp.json").exists()
