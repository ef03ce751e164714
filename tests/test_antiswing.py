"""The anti-swing gains k_theta(L), k_omega(L) must give the natural frequency and damping they claim."""

import math

import numpy as np
import pytest

from crane_mjx.sim.controller import antiswing_gains, low_pass
from crane_mjx.sim.model import GRAVITY


def simulate_cart_pendulum(length, k_theta, k_omega, theta0, t_end=12.0, dt=1e-3):
    """Nonlinear pendulum under a pivot whose horizontal acceleration is a = k_th th + k_w th'.

    Exact dynamics of a point mass on a rod of length L whose pivot accelerates horizontally by a:
    L th'' = -g sin(th) - a cos(th).  RK4.
    """

    def f(s):
        th, om = s
        a = k_theta * th + k_omega * om
        return np.array([om, (-GRAVITY * math.sin(th) - a * math.cos(th)) / length])

    s = np.array([theta0, 0.0])
    out = [s[0]]
    for _ in range(int(t_end / dt)):
        k1 = f(s)
        k2 = f(s + dt / 2 * k1)
        k3 = f(s + dt / 2 * k2)
        k4 = f(s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(s[0])
    return np.arange(len(out)) * dt, np.array(out)


def second_order_response(t, theta0, omega_n, zeta):
    wd = omega_n * math.sqrt(1 - zeta**2)
    return theta0 * np.exp(-zeta * omega_n * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


@pytest.mark.parametrize("length", [1.25, 3.0])
@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.7])
@pytest.mark.parametrize("omega_scale", [0.8, 1.0, 1.3])
def test_closed_loop_matches_second_order(length, zeta, omega_scale):
    omega_n = omega_scale * math.sqrt(GRAVITY / length)
    k_theta, k_omega = antiswing_gains(length, omega_n, zeta)
    theta0 = 0.01  # small angle: the linearisation of the paper holds
    t, theta = simulate_cart_pendulum(length, k_theta, k_omega, theta0)
    expected = second_order_response(t, theta0, omega_n, zeta)
    assert np.max(np.abs(theta - expected)) < 0.01 * theta0


@pytest.mark.parametrize("zeta", [0.05, 0.15, 0.3])
def test_log_decrement_gives_damping_ratio(zeta):
    length = 1.25
    omega_n = math.sqrt(GRAVITY / length)
    t, theta = simulate_cart_pendulum(length, *antiswing_gains(length, omega_n, zeta), theta0=0.02)
    peaks = [i for i in range(1, len(theta) - 1) if theta[i - 1] < theta[i] > theta[i + 1] and theta[i] > 0]
    assert len(peaks) >= 2
    delta = math.log(theta[peaks[0]] / theta[peaks[1]])
    zeta_measured = delta / math.sqrt(4 * math.pi**2 + delta**2)
    period = t[peaks[1]] - t[peaks[0]]
    omega_measured = 2 * math.pi / period / math.sqrt(1 - zeta_measured**2)
    assert zeta_measured == pytest.approx(zeta, rel=0.02)
    assert omega_measured == pytest.approx(omega_n, rel=0.01)


def test_no_antiswing_is_the_free_pendulum():
    """With zero gains the pendulum keeps swinging at sqrt(g/L) (sanity of the simulator itself)."""
    length = 2.0
    t, theta = simulate_cart_pendulum(length, 0.0, 0.0, 0.01, t_end=6.0)
    expected = second_order_response(t, 0.01, math.sqrt(GRAVITY / length), 1e-9)
    assert np.max(np.abs(theta - expected)) < 1e-4
    k_theta, k_omega = antiswing_gains(length, math.sqrt(GRAVITY / length), 0.0)
    assert abs(k_theta) < 1e-12 and k_omega == 0.0


def test_low_pass_filter_converges_with_alpha():
    x = 0.0
    for _ in range(50):
        x = float(low_pass(x, 1.0, 0.3))
    assert x == pytest.approx(1.0 - 0.7**50)
