import numpy as np

from newtonian_vae.eval.latent import cubic_fit_r2, latent_summary, linear_fit_error, match_axes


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
