import numpy as np

from newtonian_vae.train.collapse import CollapseMonitor, collapse_warnings


def test_detector_fires_on_a_collapsed_latent():
    rng = np.random.default_rng(0)
    collapsed = 1e-4 * rng.normal(size=(256, 2)) + 3.0
    assert len(collapse_warnings(collapsed)) == 2
    pos = rng.uniform(-1, 1, size=256)
    same = np.stack([pos, 2 * pos + 0.01 * rng.normal(size=256)], 1)
    assert any("same coordinate" in w for w in collapse_warnings(same))


def test_detector_is_quiet_on_a_healthy_latent():
    rng = np.random.default_rng(0)
    assert collapse_warnings(rng.uniform(-2, 2, size=(256, 2))) == []


def _row(epoch, s0, s1, corr=0.1):
    return {"epoch": epoch, "spread_0": s0, "spread_1": s1, "axis_corr": corr}


def test_monitor_quiet_on_a_healthy_run_that_starts_small():
    mon = CollapseMonitor(2)
    for epoch, s in enumerate([0.004, 0.9, 2.0, 2.5, 3.0], start=1):
        assert mon.update(_row(epoch, s, s)) == []
    assert mon.warnings == []


def test_monitor_fires_when_the_spread_falls_or_axes_merge():
    mon = CollapseMonitor(2)
    mon.update(_row(1, 0.004, 0.004))
    mon.update(_row(2, 1.5, 1.2))
    assert mon.update(_row(3, 0.05, 1.2)) and "axis 0" in mon.warnings[-1]
    assert any("same coordinate" in w for w in mon.update(_row(4, 1.0, 1.2, corr=0.99)))
    dead = CollapseMonitor(2)
    for epoch in (1, 2, 3):
        dead.update(_row(epoch, 1e-3, 1e-3))
    assert len(dead.warnings) == 2 and all("epoch 3" in w for w in dead.warnings)


def test_monitor_fires_once_when_c_decays():
    mon = CollapseMonitor(2)
    c0 = [0.88, 0.71, 0.57, 0.49, 0.42, 0.36, 0.28, 0.2]  # seed 4 of the default sweep, axis 0
    c1 = [1.33, 1.15, 1.02, 0.95, 0.86, 0.77, 0.76, 0.92]
    for epoch, (a, b) in enumerate(zip(c0, c1, strict=True), start=1):
        mon.update({"epoch": epoch, "spread_0": 3.0, "spread_1": 2.5, "C_0": a, "C_1": b})
    assert len(mon.warnings) == 1 and "axis 0" in mon.warnings[0] and "epoch 7" in mon.warnings[0]


def test_monitor_quiet_when_c_grows():
    mon = CollapseMonitor(2)
    for epoch, c in enumerate([0.92, 0.9, 0.97, 1.19, 1.46, 1.8, 2.33, 2.84], start=1):
        assert mon.update({"epoch": epoch, "spread_0": 3.0, "spread_1": 2.5, "C_0": c, "C_1": c}) == []


def test_monitor_fires_once_on_an_axis_that_stays_flipped():
    m = CollapseMonitor(2)
    rows = [
        {"epoch": e, "spread_0": 1.0, "spread_1": 1.0, "response_0": 0.2, "response_1": r}
        for e, r in enumerate([0.1, -0.1, 0.1, -0.1, -0.2, -0.3, -0.3], 1)
    ]
    fired = [m.update(r) for r in rows]
    assert [len(f) for f in fired] == [0, 0, 0, 0, 0, 1, 0]
    assert "axis 1 accelerates against action 1" in fired[5][0]


def test_monitor_warns_once_on_an_axis_that_stays_weak_late_and_not_on_one_that_unfolds():
    m = CollapseMonitor(2)
    stuck = [0.35, 0.38, 0.40, 0.41, 0.41, 0.42, 0.42, 0.42]  # a run that stayed folded, epochs 13-20
    unfolding = [0.31, 0.30, 0.29, 0.27, 0.27, 0.26, 0.25, 0.25]
    rows = [
        {"epoch": e, "spread_0": 1.0, "spread_1": 1.0, "weak_response_0": u, "weak_response_1": w}
        for e, u, w in zip(range(13, 21), unfolding, stuck, strict=True)
    ]
    fired = [m.update(r) for r in rows]
    assert [len(f) for f in fired] == [0, 0, 0, 0, 0, 0, 0, 1]  # epochs 16-20 above 0.3 on axis 1
    assert "latent axis 1 is weak or reversed on 42%" in fired[-1][0]
    assert m.update({"epoch": 21, "spread_0": 1.0, "spread_1": 1.0, "weak_response_1": 0.5}) == []
    early = CollapseMonitor(1)
    assert all(early.update({"epoch": e, "spread_0": 1.0, "weak_response_0": 0.9}) == [] for e in range(1, 16))


def test_early_check_fails_a_flipped_axis_and_a_point_posterior_and_passes_a_healthy_run():
    from newtonian_vae.train.collapse import early_failures

    healthy = {"posterior_std": 0.055, "response_0": 0.077, "response_1": 0.044}  # reacher seed 0, epoch 3
    assert early_failures(healthy) == []
    assert early_failures({**healthy, "recon_gain": 562.5}) == []  # seed 0, epoch 7
    ignored = early_failures({**healthy, "recon_gain": 0.0})  # seeds 2 and 10002: the mean image
    assert len(ignored) == 1 and "decoder ignores" in ignored[0]
    flipped = {"posterior_std": 0.066, "response_0": -0.031, "response_1": 0.021}  # seed 1, epoch 3
    assert len(early_failures(flipped)) == 1 and "axis 0" in early_failures(flipped)[0]
    assert early_failures(flipped, flips=False) == []  # Full-NewtonianVAE: any sign of C is allowed
    point = {"posterior_std": 4.5e-5, "response_0": 0.065, "response_1": 0.035, "recon_gain": 207.4}  # 10001
    assert early_failures(point) == []  # a point posterior alone is no dead end
    point_b = {**point, "B_0": -9.0, "B_1": -8.0}  # dt |B| 0.9 at dt = 0.1: damped, not reversed
    assert early_failures(point_b, dt=0.1) == []
    reversed_ = {**point_b, "B_0": -17.6, "B_1": -19.5}  # tip-offset seed 2, epoch 3: never left it
    (reason,) = early_failures(reversed_, dt=0.1)
    assert "point posterior" in reason and "1.95" in reason
    assert early_failures(reversed_) == []  # without dt (no Newtonian transition): not checked
    assert early_failures({**reversed_, "posterior_std": 0.055}, dt=0.1) == []  # a healthy std: damping alone is fine
    assert early_failures({"posterior_std": 0.1}) == []  # no response measured: nothing to check


def test_early_check_can_fail_an_axis_the_action_barely_moves():
    from newtonian_vae.train.collapse import early_failures

    mixed = {"posterior_std": 0.001, "response_0": 0.187, "response_1": 0.021}  # point mass, data 4242, seed 100
    assert early_failures(mixed) == []  # off by default
    (reason,) = early_failures(mixed, weak_ratio=0.25)
    assert "barely moves latent axis 1" in reason
    good = {"posterior_std": 0.004, "response_0": 0.425, "response_1": 0.591}  # seed 101, epoch 3
    assert early_failures(good, weak_ratio=0.25) == []
    assert early_failures(mixed, weak_ratio=0.25, flips=False) == []  # no action direction to judge
    flipped = {"response_0": -0.212, "response_1": 0.39}  # a flip is reported once, as a flip
    assert len(early_failures(flipped, weak_ratio=0.25)) == 1
