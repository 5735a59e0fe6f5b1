import numpy as np

from newtonian_vae.pipeline import PRESETS, Preset, collect_or_reuse


def test_presets_draw_a_new_random_action_every_step():
    assert all(p.action_hold == 1 for env in PRESETS.values() for p in env.values())


def test_collect_uses_the_presets_action_hold(tmp_path):
    preset = Preset(
        episodes=2,
        steps=7,
        epochs=1,
        kl_start=0.0,
        kl_end=1.0,
        eval_episodes=1,
        control_episodes=1,
        control_steps=1,
        action_hold=3,
    )
    ep = collect_or_reuse("point_mass", tmp_path / "episodes.npz", preset, seed=0, log=lambda *_: None)
    u = ep.actions
    assert u.shape == (2, 7, 2)
    for start in (0, 3):
        assert np.array_equal(u[:, start], u[:, start + 1]) and np.array_equal(u[:, start], u[:, start + 2])
    assert not np.array_equal(u[:, 2], u[:, 3]) and not np.array_equal(u[:, 5], u[:, 6])
