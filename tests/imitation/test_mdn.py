import numpy as np
import pytest
import torch

from newtonian_vae.imitation.demos import LatentDemos
from newtonian_vae.imitation.mdn import MDNConfig, MixtureOfPControllers
from newtonian_vae.imitation.mdn_fit import choose_components, fit_demos, fit_mdn, ordered_segments

GOALS = np.array([[-0.6, 0.5], [0.5, 0.4], [0.1, -0.6]])
K = np.array([[1.5, 0.2], [-0.1, 1.2]])


def synthetic_demos(
    n: int, seed: int = 0, steps: int = 90, dt: float = 0.1, noise: float = 0.02, gain: float = 1.0, rate: float = 3.0
) -> LatentDemos:
    """Trajectories of x_{t+1} = x_t + rate dt u_t under u_t = clip(gain K (g_k - x_t) + noise, -1, 1),
    switching to the next goal every 30 steps (a P-controlled sequential task with known goals
    and gains, saturating far from the goal as the reacher's demonstrator does)."""
    rng = np.random.default_rng(seed)
    xs, us = [], []
    for _ in range(n):
        x = rng.uniform(-0.2, 0.2, 2)
        xi, ui = [x.copy()], []
        for t in range(steps):
            u = np.clip(gain * K @ (GOALS[t // 30] - x) + noise * rng.normal(size=2), -1, 1)
            x = x + dt * rate * u
            xi.append(x.copy())
            ui.append(u)
        xs.append(xi)
        us.append(ui)
    x, u = np.array(xs), np.array(us)
    v = np.zeros_like(x)
    v[:, 1:] = np.diff(x, axis=1) / dt
    return LatentDemos(x, u, v, np.zeros((*x.shape[:2], 4)), dt, np.ones(2), np.zeros(2))


def _match(found: np.ndarray) -> np.ndarray:
    """For every true goal, the index of the nearest found goal."""
    return np.linalg.norm(found[None] - GOALS[:, None], axis=-1).argmin(1)


def test_recovers_known_goals_and_gains_from_p_controlled_trajectories():
    # Noisy actions push the state off the straight approach, so every direction of K is seen.
    fitted = fit_demos(synthetic_demos(6, noise=0.1), MDNConfig(components=3, gain="full", restarts=2, seed=1))
    goals = fitted.goals_latent()
    idx = _match(goals)
    assert sorted(idx) == [0, 1, 2]
    assert np.abs(goals[idx] - GOALS).max() < 0.03
    for k in idx:
        assert np.abs(fitted.gains_latent()[k] - K).max() < 0.5
    assert np.allclose(fitted.model.sigma().detach().numpy(), 0.1, atol=0.02)


def test_saturated_actions_are_censored_not_fitted_by_a_constant_law():
    """With most actions on the bounds the paper's plain Gaussian can explain them by a component
    of constant action and a vanishing std; the censored likelihood recovers the goals."""
    demos = synthetic_demos(3, noise=0.02, gain=4.0, rate=0.5)
    assert (np.abs(demos.u) == 1).any(-1).mean() > 0.4
    fitted = fit_demos(demos, MDNConfig(components=3, gain="full", restarts=2, seed=0))
    goals = fitted.goals_latent()
    assert sorted(_match(goals)) == [0, 1, 2] and np.abs(goals[_match(goals)] - GOALS).max() < 0.03
    plain = fit_demos(demos, MDNConfig(components=3, gain="full", restarts=2, seed=0, censored=False)).goals_latent()
    assert np.abs(plain[_match(plain)] - GOALS).max() > 0.05


def test_diagonal_gains_are_positive_and_mlp_gate_fits():
    fitted = fit_demos(synthetic_demos(2), MDNConfig(components=3, gain="diagonal", gate="mlp", restarts=2))
    gains = fitted.gains_latent()
    assert (np.diagonal(gains, axis1=1, axis2=2) > 0).all() and np.allclose(gains[:, 0, 1], 0)
    assert np.abs(fitted.goals_latent()[_match(fitted.goals_latent())] - GOALS).max() < 0.08


def test_goals_come_back_in_the_latents_own_units():
    demos = synthetic_demos(2)
    center, scale = np.array([3.0, -2.0]), np.array([2.0, 0.5])
    shifted = LatentDemos(center + scale * demos.x, demos.u, demos.v * scale, demos.states, demos.dt, scale, center)
    fitted = fit_demos(shifted, MDNConfig(components=3, restarts=2, seed=1))
    goals = (fitted.goals_latent() - center) / scale
    assert np.abs(goals[_match(goals)] - GOALS).max() < 0.03


def test_entropy_term_is_smallest_when_every_component_is_used():
    m = MixtureOfPControllers(2, 2, 3)
    z = torch.randn(50, 2)
    with torch.no_grad():
        m.gate.weight.zero_()
        m.gate.bias.zero_()
        uniform = float(m.entropy_term(z))
        m.gate.bias.copy_(torch.tensor([10.0, 0.0, 0.0]))
        collapsed = float(m.entropy_term(z))
    assert uniform == pytest.approx(np.log(3), abs=1e-5)
    assert collapsed > uniform + 1


@pytest.mark.slow
def test_automatic_choice_finds_three_components():
    chosen, rows = choose_components(synthetic_demos(4), MDNConfig(restarts=1), candidates=range(1, 6))
    assert chosen == 3 and len(rows) == 5
    chosen_one, rows_one = choose_components(synthetic_demos(1), MDNConfig(restarts=1), candidates=range(1, 6))
    assert chosen_one == 3 and all("bic" in r for r in rows_one)


def test_config_rejects_bad_settings():
    with pytest.raises(ValueError, match="gate"):
        MDNConfig(gate="tree")
    with pytest.raises(ValueError, match="min_gain_unit"):
        MDNConfig(min_gain_unit="volts")
    with pytest.raises(ValueError, match="diagonal"):
        MixtureOfPControllers(3, 2, 2, gain="diagonal")


def test_entropy_term_matches_its_formula_on_a_known_pi():
    m = MixtureOfPControllers(1, 1, 3)
    p = torch.tensor([0.5, 0.3, 0.2])
    z = torch.cat([-torch.ones(40, 1), torch.ones(60, 1)])
    with torch.no_grad():
        m.gate.weight.zero_()
        m.gate.bias.copy_(p.log())
        assert float(m.entropy_term(z)) == pytest.approx(float(-p.log().mean()), rel=1e-5)
        # pi depends on x: component 0 for the first 40 frames, component 1 for the other 60.
        m.gate.weight.copy_(torch.tensor([[-50.0], [50.0], [0.0]]))
        m.gate.bias.copy_(torch.tensor([0.0, 0.0, -50.0]))
        batch_mean = torch.tensor([0.4, 0.6, 0.0])
        expected = -torch.log(batch_mean + 1e-12).mean()
        assert float(m.entropy_term(z)) == pytest.approx(float(expected), rel=1e-4)


def sequential_demo(seed: int, steps: int = 100, dt: float = 0.1) -> tuple[LatentDemos, np.ndarray]:
    """One demonstration in the reacher's manner: a second-order system (``v += dt (3 u - 2 v)``)
    started at rest far from every goal, driven by ``u = clip(4 K (g_k - x) - 0.3 v, -1, 1)``,
    moving on once it has been within 0.03 of its goal and slow for 4 steps; returns the
    demonstration and the goal index of every step."""
    rng = np.random.default_rng(seed)
    x, v, k, held = np.array([0.9, -0.9]) + rng.uniform(-0.1, 0.1, 2), np.zeros(2), 0, 0
    xs, us, target = [x.copy()], [], []
    for _ in range(steps):
        if k < 2 and np.linalg.norm(x - GOALS[k]) < 0.03 and np.linalg.norm(v) < 0.2:
            held += 1
            if held >= 4:
                k, held = k + 1, 0
        target.append(k)
        u = np.clip(4.0 * K @ (GOALS[k] - x) - 0.3 * v + 0.02 * rng.normal(size=2), -1, 1)
        v = v + dt * (3.0 * u - 2.0 * v)
        x = x + dt * v
        xs.append(x.copy())
        us.append(u)
    x, u = np.array([xs]), np.array([us])
    vel = np.zeros_like(x)
    vel[:, 1:] = np.diff(x, axis=1) / dt
    return LatentDemos(x, u, vel, np.zeros((*x.shape[:2], 4)), dt, np.ones(2), np.zeros(2)), np.array(target)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ordered_segments_finds_the_switches_of_a_sequential_demonstration(seed):
    demo, target = sequential_demo(seed)
    u = demo.u[0]
    labels = ordered_segments(demo.x[0, :-1], u, np.abs(u) < 1 - 1e-4, 3)
    assert np.array_equal(np.flatnonzero(np.diff(labels)), np.flatnonzero(np.diff(target)))


@pytest.mark.slow
def test_ordered_start_finds_the_goals_where_the_k_means_starts_do_not():
    """k-means++ starts placed among frames of the first transit (``speed`` says only those are
    slow) end in a wrong basin; the start from the time order reaches every goal."""
    demo, _ = sequential_demo(2)
    z, u = demo.x[0, :-1], demo.u[0]
    speed = np.where(np.arange(len(z)) < 25, 0.0, 1.0)

    def worst_goal_error(ordered: bool) -> float:
        cfg = MDNConfig(components=3, restarts=2, seed=2, ordered_start=ordered)
        fitted = fit_mdn(z, u, speed, cfg, demo.center, demo.scale, lengths=[len(z)])
        assert len(fitted.restart_log_likelihoods) == 2 + ordered
        goals = fitted.goals_latent()
        return float(np.abs(goals[_match(goals)] - GOALS).max())

    assert worst_goal_error(False) > 0.05
    assert worst_goal_error(True) < 0.02


def test_ordered_start_needs_lengths_that_cover_every_step():
    demo, _ = sequential_demo(0)
    with pytest.raises(ValueError, match="lengths"):
        fit_mdn(demo.x[0, :-1], demo.u[0], np.ones(100), MDNConfig(restarts=1), demo.center, demo.scale, lengths=[50])


def _cyclic_with_a_still_action(seed: int, dt: float = 0.1):
    """Three goals visited in turn by ``u = clip(4 (g_k - x), -1, 1)`` on two latent axes, and a
    third axis that moves with them nonlinearly (as the recorded stand-in's small-data latent
    mixes the gripper's x and y into every axis) while its action is always 0."""
    rng = np.random.default_rng(seed)
    x, xs, us = GOALS[2].copy(), [], []
    for _ in range(3):
        for k in range(3):
            for _ in range(14):
                u = np.clip(4.0 * (GOALS[k] - x) + 0.01 * rng.normal(size=2), -1, 1)
                xs.append(x.copy())
                us.append(u)
                x = x + 2.0 * dt * u
    x, u = np.array(xs), np.array(us)
    z = np.concatenate([x, (np.sin(2.5 * x[:, 0]) * np.cos(2.0 * x[:, 1]))[:, None]], 1)
    return z, np.concatenate([u, np.zeros((len(u), 1))], 1)


def test_an_action_the_demonstrations_never_move_gets_no_gain_floor(seed=0):
    """With the floor in units of the action bound every law predicts an action on the still
    coordinate wherever its latent axis differs from the goal's; in units of the recorded
    actions that coordinate has no floor and its laws predict (almost) nothing."""
    z, u = _cyclic_with_a_still_action(seed)
    speed = np.linalg.norm(np.diff(z, axis=0, prepend=z[:1]), axis=1)

    def still_action(unit: str) -> float:
        cfg = MDNConfig(components=3, restarts=1, iterations=50, seed=seed, min_gain_unit=unit)
        fitted = fit_mdn(z, u, speed, cfg, np.zeros(3), np.ones(3))
        return float(fitted.model.means(torch.as_tensor(z, dtype=torch.float32)).detach()[..., 2].abs().max())

    assert still_action("bound") > 0.5
    assert still_action("recorded") < 0.05


def test_the_floors_unit_does_not_matter_when_the_demonstrations_reach_the_bounds():
    """The reacher's demonstrations saturate every torque, so its fits are the same in both units."""
    demos = synthetic_demos(1, noise=0.02, gain=4.0, rate=0.5)
    assert np.array_equal(np.abs(demos.u).max((0, 1)), [1.0, 1.0])
    goals = [
        fit_demos(demos, MDNConfig(components=3, restarts=1, iterations=30, seed=0, min_gain_unit=unit)).goals_latent()
        for unit in ("recorded", "bound")
    ]
    assert np.array_equal(goals[0], goals[1])
