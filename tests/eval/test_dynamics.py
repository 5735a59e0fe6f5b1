import numpy as np

from newtonian_vae.eval.dynamics import best_transition, damping_by_scale


def _second_order(dt_b: float, gain: float, episodes=40, steps=60, seed=0):
    """A damped double integrator per step: d_{t+1} = (1 + dt B) d_t + dt^2 C u_t."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, (episodes, steps))
    q = np.zeros((episodes, steps + 1))
    d = np.zeros(episodes)
    for t in range(steps):
        d = (1 + dt_b) * d + gain * u[:, t]
        q[:, t + 1] = q[:, t] + d
    return q, u


def test_the_fit_recovers_the_damping_and_gain_of_a_second_order_system():
    q, u = _second_order(-0.3, 0.02)
    fit = best_transition(q, u, dt=0.1)
    assert abs(fit["dt_B"] - (-0.3)) < 0.01 and abs(fit["gain"] - 0.02) < 1e-3
    assert fit["rms"] < 1e-6 and not fit["floor_active"]


def test_a_floor_far_above_the_latents_motion_drives_dt_b_towards_minus_two():
    """Issue 32's mechanism: the forced step is cancelled by 1 + b -> 0; at a scale where the
    floor is the latent's own motion the physical damping comes back."""
    q, u = _second_order(-0.3, 0.02)
    collapsed, small, right = damping_by_scale(q, u, 0.1, [0.0, 1.0, 30.0], noise=0.0, gain_min=0.5)
    assert collapsed["dt_B"] < -1.85 and collapsed["floor_active"]
    assert small["dt_B"] < -1.8 and small["floor_active"]
    assert abs(right["dt_B"] - (-0.3)) < 0.02 and not right["floor_active"]
    # without the floor every scale keeps the physical damping
    for r in damping_by_scale(q, u, 0.1, [1.0, 25.0], noise=0.0):
        assert abs(r["dt_B"] - (-0.3)) < 0.02
