import numpy as np

from newtonian_vae.eval.latent import action_response, cubic_fit_r2, latent_summary, linear_fit_error, match_axes


def test_match_axes_finds_permutation_and_sign():
    rng = np.random.default_rng(0)
    pos = rng.uniform(-1, 1, (500, 2))
    x = np.stack([-3 * pos[:, 1] + 0.01 * rng.normal(size=500), 2 * pos[:, 0]], 1)
    m = match_axes(x, pos, ("x", "y"))
    assert [e["coordinate"] for e in m] == ["y", "x"]
    assert [e["sign"] for e in m] == [-1, 1]
    assert m[0]["correlation"] < -0.99 and m[1]["correlation"] > 0.999


def test_linear_fit_error_is_zero_for_affine_latents():
    rng = np.random.default_rng(0)
    pos = rng.uniform(-1, 1, (200, 2))
    x = pos @ np.array([[2.0, 1.0], [-1.0, 3.0]]) + 5
    assert linear_fit_error(x, pos) < 1e-9
    assert latent_summary(x, pos, ("x", "y"))["linear_fit_rmse"] < 1e-9


def test_match_axes_with_more_latent_axes_than_coordinates():
    rng = np.random.default_rng(1)
    pos = rng.uniform(-1, 1, (300, 2))
    x = np.stack([rng.normal(size=300), pos[:, 1], rng.normal(size=300), -pos[:, 0]], 1)
    m = match_axes(x, pos, ("x", "y"))
    assert [(e["axis"], e["coordinate"], e["sign"]) for e in m] == [(1, "y", 1), (3, "x", -1)]


def test_cubic_fit_tells_a_bent_latent_from_noise():
    rng = np.random.default_rng(2)
    pos = rng.uniform(-1, 1, (1000, 2))
    bent = pos[:, 0] + 0.8 * pos[:, 1] ** 2 + 0.5 * pos[:, 0] * pos[:, 1]
    noise = rng.normal(size=1000)
    x = np.stack([bent, noise], 1)
    r2 = cubic_fit_r2(x, pos)
    assert abs(np.corrcoef(bent, pos[:, 0])[0, 1]) < 0.9 and r2[0] > 0.999
    assert r2[1] < 0.05


def test_action_response_finds_a_flipped_axis_with_the_right_time_index():
    rng = np.random.default_rng(3)
    u = rng.uniform(-1, 1, (8, 40, 2))
    gain = np.array([0.3, -0.2])  # axis 1 moves against its action
    x = np.zeros((8, 41, 2))
    x[:, 1] = rng.normal(size=(8, 2))
    for t in range(1, 40):  # u_t takes I_t to I_{t+1}
        x[:, t + 1] = 2 * x[:, t] - x[:, t - 1] + gain * u[:, t]
    r = action_response(x, u)
    assert np.allclose(r, np.diag(gain), atol=1e-9)
    shifted = action_response(x, np.concatenate([u[:, 1:], u[:, :1]], 1))  # u_{t+1} in place of u_t
    assert np.abs(shifted).max() < 0.1


def test_fold_map_is_one_for_an_affine_latent_and_negative_where_it_folds():
    from newtonian_vae.eval.latent import fold_map, fold_summary

    g0, g1 = np.linspace(-1, 1, 21), np.linspace(0, 2, 11)
    p0, p1 = np.meshgrid(g0, g1, indexing="ij")
    affine = np.stack([-3 * p0 + 0.5 * p1, 2 * p1 + 1], -1)  # negative orientation: the sign is free
    rel = fold_map(affine, g0, g1)
    assert rel.shape == (19, 9) and np.allclose(rel, 1.0)
    assert fold_summary(rel) == {"folded_fraction": 0.0, "weak_fraction": 0.0}
    # x0 = |p0| + 0.1 p0 folds the half p0 < 0 onto the half p0 > 0 (slope -0.9 against +1.1).
    folded = np.stack([np.abs(p0) + 0.1 * p0, p1], -1)
    s = fold_summary(fold_map(folded, g0, g1))
    assert 0.4 < s["folded_fraction"] < 0.55 and s["weak_fraction"] >= s["folded_fraction"]


def test_scattered_fold_fraction_sees_the_fold_without_a_grid():
    from newtonian_vae.eval.latent import scattered_fold_fraction

    p = np.random.default_rng(0).uniform(-1, 1, size=(3000, 2))
    assert scattered_fold_fraction(np.stack([3 * p[:, 0] + p[:, 1], -p[:, 1]], -1), p) == 0.0
    # As in the grid test: x0 = |p0| + 0.1 p0 folds the half p0 < 0 onto the other half.
    folded = np.stack([np.abs(p[:, 0]) + 0.1 * p[:, 0], p[:, 1]], -1)
    assert 0.4 < scattered_fold_fraction(folded, p) < 0.55


def test_scattered_fold_fraction_reads_the_first_two_coordinates_of_a_larger_state():
    from newtonian_vae.eval.latent import scattered_fold_fraction

    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, size=(3000, 4))
    # Fetch-like: x, y, z learned, the gripper's opening not (an axis of noise).
    x = np.stack([p[:, 0] + 0.2 * p[:, 2], p[:, 1], p[:, 2], rng.normal(size=len(p))], -1)
    assert scattered_fold_fraction(x, p) == 0.0


def _damped_rollouts(seed: int, episodes: int = 40, steps: int = 100):
    """True angles of a damped two-joint system under random torques, and the torques."""
    rng = np.random.default_rng(seed)
    dt, u = 0.1, rng.uniform(-1, 1, (episodes, steps, 2))
    theta, vel = np.zeros((episodes, steps + 1, 2)), np.zeros((episodes, 2))
    theta[:, 0] = rng.uniform(-1, 1, (episodes, 2))
    for t in range(steps):  # u_t takes I_t to I_{t+1}
        vel = vel + dt * (-5 * vel + 10 * u[:, t])
        theta[:, t + 1] = theta[:, t] + dt * vel
    return theta, u


def test_local_action_response_is_one_on_a_regular_latent():
    from newtonian_vae.eval.latent import local_action_response, weak_response_fraction

    theta, u = _damped_rollouts(0)
    x = np.stack([10 * theta[..., 0], 4 * theta[..., 1] + theta[..., 0]], -1)
    rel = local_action_response(x, u)
    assert rel.shape == (2048, 2)
    assert np.allclose(np.median(rel, 0), 1, atol=0.15)
    assert max(weak_response_fraction(rel)) < 0.05


def test_local_action_response_sees_a_folded_axis_without_the_true_state():
    from newtonian_vae.eval.latent import local_action_response, weak_response_fraction

    theta, u = _damped_rollouts(1)
    folded = 10 * np.abs(theta[..., 1] + 0.5)  # axis 1 reversed below theta2 = -0.5
    x = np.stack([10 * theta[..., 0], folded], -1)
    weak = weak_response_fraction(local_action_response(x, u))
    reversed_share = (theta[:, 1:-1, 1] < -0.5).mean()
    assert weak[0] < 0.05
    # near the fold a neighbourhood mixes both sheets, so it reads part of the reversed share
    assert weak[1] > 0.5 * reversed_share > 0.1


def test_min_abs_correlation_counts_only_the_goal_coordinates():
    rng = np.random.default_rng(3)
    pos = rng.uniform(-1, 1, (400, 3))
    x = np.stack([pos[:, 0], -pos[:, 1], rng.normal(size=400)], 1)
    names = ("x", "y", "opening")
    assert latent_summary(x, pos, names)["min_abs_correlation"] < 0.2
    counted = latent_summary(x, pos, names, goal_names=("x", "y"))
    assert counted["min_abs_correlation"] > 0.999
    assert [m["coordinate"] for m in counted["axes"]] == ["x", "y", "opening"]
