import numpy as np
import pytest

from newtonian_vae.control.pid import PID, PIDGains


def test_parse_gains():
    assert PIDGains.parse("8,2,0.5") == PIDGains(8, 2, 0.5)
    assert PIDGains.parse("8") == PIDGains(8, 0, 0)
    assert PIDGains.parse("8").label() == "P" and PIDGains().label() == "PID"
    for bad in ("a", "1,2,3,4", "nan", ""):
        with pytest.raises(ValueError, match="--gains"):
            PIDGains.parse(bad)


def test_p_only_is_proportional_and_clipped():
    pid = PID(PIDGains(2, 0, 0), 0.5, -np.ones(2), np.ones(2))
    assert np.allclose(pid(np.zeros(2), np.array([0.1, -0.2])), [0.2, -0.4])
    assert np.allclose(pid(np.zeros(2), np.array([3.0, -3.0])), [1.0, -1.0])


def test_derivative_term_damps_motion():
    """Moving towards +x with a fixed goal: the D term pushes back (-K_d v)."""
    pid = PID(PIDGains(0, 0, 1.0), 0.5, -np.ones(1) * 10, np.ones(1) * 10, anti_windup=False)
    pid(np.array([0.0]), np.array([1.0]))
    u = pid(np.array([0.1]), np.array([1.0]))
    assert u[0] == pytest.approx(-0.1 / 0.5)


def test_scale_divides_the_error():
    pid = PID(PIDGains(1, 0, 0), 0.5, -np.ones(2) * 10, np.ones(2) * 10, scale=np.array([2.0, 4.0]))
    assert np.allclose(pid(np.zeros(2), np.array([1.0, 1.0])), [0.5, 0.25])


def test_anti_windup_stops_integrating_while_saturated():
    gains = PIDGains(8, 2, 0)
    plain = PID(gains, 0.5, -np.ones(1), np.ones(1), anti_windup=False)
    guarded = PID(gains, 0.5, -np.ones(1), np.ones(1), anti_windup=True)
    for _ in range(20):
        plain(np.zeros(1), np.ones(1))
        guarded(np.zeros(1), np.ones(1))
    assert plain.integral[0] == pytest.approx(20)
    assert guarded.integral[0] == pytest.approx(0)


def _simulate(gains, anti_windup, steps=80, dt=0.1):
    """Damped unit mass x'' = u - v, from 0 to goal 1."""
    pid = PID(gains, dt, -np.ones(1), np.ones(1), anti_windup)
    x, v = np.zeros(1), np.zeros(1)
    for _ in range(steps):
        u = pid(x, np.ones(1))
        v = v + dt * (u - v)
        x = x + dt * v
    return x[0]


def test_pid_drives_a_damped_mass_to_its_goal():
    assert _simulate(PIDGains(8, 0, 0), True) == pytest.approx(1.0, abs=0.02)
    assert _simulate(PIDGains(8, 0.2, 2.0), True, steps=300) == pytest.approx(1.0, abs=0.02)
