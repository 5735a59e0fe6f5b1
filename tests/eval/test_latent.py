import numpy as np

from newtonian_vae.eval.latent import latent_summary, linear_fit_error, match_axes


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
