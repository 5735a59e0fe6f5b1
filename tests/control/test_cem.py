import numpy as np
import torch

from newtonian_vae.control.axes import select_axes
from newtonian_vae.control.cem import CEMConfig, cem_plan


def test_cem_improves_a_known_quadratic_cost():
    target = torch.tensor([[0.3, -0.6], [0.5, 0.1], [-0.2, 0.8]])

    def cost(actions):
        return ((actions - target) ** 2).sum((-1, -2))

    g = torch.Generator().manual_seed(0)
    cfg = CEMConfig(horizon=3, population=200, elites=20, iterations=6)
    plan = cem_plan(cost, -np.ones(2), np.ones(2), cfg, g)
    zero_cost = cost(torch.zeros(1, 3, 2)).item()
    assert cost(torch.as_tensor(plan)[None]).item() < 0.01 * zero_cost
    assert np.abs(plan - target.numpy()).max() < 0.1


def test_cem_respects_the_action_bounds():
    g = torch.Generator().manual_seed(0)
    plan = cem_plan(lambda a: -a.sum((-1, -2)), -np.ones(1), np.ones(1), CEMConfig(2, 50, 5, 3), g)
    assert (plan <= 1).all() and plan.min() > 0.9


def test_select_axes_picks_correlated_coordinates_and_signs():
    rng = np.random.default_rng(0)
    pos = rng.uniform(-1, 1, (400, 2))
    noise = rng.normal(size=(400, 2))
    x = np.stack([noise[:, 0], -2 * pos[:, 1], noise[:, 1], 3 * pos[:, 0] + 0.1 * noise[:, 0]], 1)
    axes, signs = select_axes(x, pos)
    assert axes == [3, 1] and signs == [1, -1]
