"""Controllers checked on systems whose answer is known: an oracle encoder of the point mass
(latent = true position) and a known linear latent system for MPC."""

import numpy as np
import pytest
import torch

from newtonian_vae.control.cem import MPC, CEMConfig
from newtonian_vae.control.evaluate import ControlConfig, run_control
from newtonian_vae.control.pid import PIDGains
from newtonian_vae.models.base import LatentModel


class TruePosition(LatentModel):
    """``x`` = the true position at which a frame was rendered (looked up by its bytes)."""

    def __init__(self, seen: dict):
        super().__init__()
        self.seen, self.latent_dim = seen, 2
        self.dummy = torch.nn.Parameter(torch.zeros(1))

    def encode(self, frames):
        p = torch.tensor(np.array([self.seen[f.numpy().tobytes()] for f in frames]), dtype=torch.float32)
        return p, torch.ones_like(p)

    def decode(self, x):
        raise NotImplementedError

    def loss(self, batch, kl_weight):
        raise NotImplementedError


@pytest.mark.slow
def test_pid_on_an_oracle_encoder_reaches_95_percent_of_point_mass_goals():
    from newtonian_vae.envs.point_mass import PointMass

    seen = {}

    class Recording(PointMass):
        def step(self, u):
            frame = super().step(u)
            seen[frame.tobytes()] = self.position()
            return frame

        def set_state(self, state):
            frame = super().set_state(state)
            seen[frame.tobytes()] = self.position()
            return frame

    env = Recording()
    try:
        stats = {"low": [-0.29, -0.29], "high": [0.29, 0.29]}
        for gains in (PIDGains(8.0, 0.0, 0.0), PIDGains()):
            cfg = ControlConfig(episodes=20, steps=50, gains=gains, seed=3)
            result = run_control(TruePosition(seen), env, cfg, stats)
            assert result["success_rate"] >= 0.95, (gains, result["success_rate"])
    finally:
        env.close()


class DoubleIntegrator(LatentModel):
    """A known linear latent system: ``v' = v + dt u``, ``x' = x + dt v'``."""

    def __init__(self, dt=0.1):
        super().__init__()
        self.dt, self.latent_dim = dt, 2

    def encode(self, frames):
        raise NotImplementedError

    def decode(self, x):
        raise NotImplementedError

    def loss(self, batch, kl_weight):
        raise NotImplementedError

    def imagine(self, x_prev, x, actions):
        v, out = (x - x_prev) / self.dt, []
        for k in range(actions.shape[1]):
            v = v + self.dt * actions[:, k]
            x = x + self.dt * v
            out.append(x)
        return torch.stack(out, 1)


def test_mpc_drives_a_known_linear_system_to_its_goal():
    model = DoubleIntegrator()
    mpc = MPC(model, -np.ones(2), np.ones(2), CEMConfig(horizon=10, population=300, elites=30), [0, 1], np.ones(2))
    x_prev = x = np.array([0.4, -0.3])
    goal = np.array([-0.2, 0.25])
    start_error = np.linalg.norm(x - goal)
    for _ in range(40):
        u = mpc(x, goal)
        assert np.all(np.abs(u) <= 1)
        nxt = model.imagine(
            torch.tensor(x_prev[None]).float(), torch.tensor(x[None]).float(), torch.tensor(u[None, None]).float()
        )[0, 0].numpy()
        x_prev, x = x, nxt.astype(np.float64)
    assert np.linalg.norm(x - goal) < 0.05 * start_error
    assert np.linalg.norm(x - x_prev) / model.dt < 0.1  # and stopped there
