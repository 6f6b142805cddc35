"""Disturbance observer, eqs. (5)/(11) in the stable reading of NOTES.md 5.3."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from feeddrive_ros.core.errors import ConfigError
from feeddrive_ros.core.observer import DisturbanceObserver, continuous_matrices, error_poles

# s^2 + 40 s + 20 = 0  ->  s = (-40 +- sqrt(40^2 - 4*20)) / 2 = (-40 +- sqrt(1520)) / 2
#   sqrt(1520) = 38.987177;  s1 = -0.506411,  s2 = -39.493589
SLOW = (-40.0 + math.sqrt(1520.0)) / 2.0
FAST = (-40.0 - math.sqrt(1520.0)) / 2.0


def test_error_poles_paper_gains():
    p = np.sort(error_poles(40.0, 20.0).real)
    assert_allclose(p, [FAST, SLOW], rtol=1e-12)
    assert_allclose(p, [-39.4936, -0.5064], atol=1e-4)
    assert np.all(np.abs(error_poles(40.0, 20.0).imag) == 0)


def test_continuous_matrices_have_the_error_poles():
    a, _ = continuous_matrices(57.65, 40.0, 20.0)
    # det(sI - A) = s (s + k_ev) + (1/m)(m k_ed) = s^2 + k_ev s + k_ed: independent of m
    assert_allclose(np.sort(np.linalg.eigvals(a).real), [FAST, SLOW], rtol=1e-10)


def test_discrete_poles_are_exp_pT():
    T = 0.005
    obs = DisturbanceObserver([57.65, 58.93], 40.0, 20.0, T)
    # z = exp(p T): exp(-0.506411*0.005) = 0.9974712,
    #               exp(-39.493589*0.005) = exp(-0.197468) = 0.8208065
    expected = np.sort([math.exp(FAST * T), math.exp(SLOW * T)])
    assert_allclose(expected, [0.8208065, 0.9974711], atol=1e-7)
    z = obs.discrete_poles()
    assert z.shape == (2, 2)
    for axis in range(2):
        assert_allclose(np.sort(z[axis].real), expected, rtol=1e-10)


def _run_mass_plant(obs, m, d, f, ff, T, n, v0=0.0):
    """Exact plant m v' = f - d (constant f, d): v(t) = v0 + (f - d) t / m.

    The observer sees the exact velocity at each sample and the held f - F_f.
    Returns the sample times and d_hat at those times.
    """
    t = np.arange(n + 1) * T
    v = v0 + (f - d) / m * t
    dh = np.empty(n + 1)
    obs.reset(velocity=v0, disturbance=0.0)
    dh[0] = obs.d_hat[0]
    for k in range(n):
        obs.update([f - ff], [v[k]])
        dh[k + 1] = obs.d_hat[0]
    return t, dh


def _fit_rate(t, err):
    slope, _ = np.polyfit(t, np.log(np.abs(err)), 1)
    return slope


def test_observer_with_constant_velocity_equals_two_pole_solution():
    # f = d: the table coasts at constant v, so the held inputs are exact and the
    # discrete estimate equals the continuous solution at every sample.
    # Error e = d_hat - d with e(0) = -d, e'(0) = m k_ed (v_hat(0) - v(0)) = 0:
    #   e(t) = -d (FAST e^{SLOW t} - SLOW e^{FAST t}) / (FAST - SLOW)
    m, d, T = 57.65, 0.8, 0.005
    obs = DisturbanceObserver([m], 40.0, 20.0, T)
    t, dh = _run_mass_plant(obs, m, d, f=d, ff=0.0, T=T, n=int(14.0 / T), v0=0.003)
    e_hand = -d * (FAST * np.exp(SLOW * t) - SLOW * np.exp(FAST * t)) / (FAST - SLOW)
    assert_allclose(dh - d, e_hand, rtol=1e-9, atol=1e-12)
    # e.g. at t = 10 s: -0.8 * 39.493589/38.987177 * exp(-5.064113) = -5.1198e-3
    assert_allclose(dh[2000] - d, -0.8 * 39.493589 / 38.987177 * math.exp(-5.064113),
                    rtol=1e-6)


def test_observer_converges_to_d_with_slow_pole_rate():
    # accelerating table: m v' = f - d = 1.0 - 0.8 = 0.2 N, v(t) = v0 + 0.2 t / 57.65
    m, d, f, T = 57.65, 0.8, 1.0, 0.005
    obs = DisturbanceObserver([m], 40.0, 20.0, T)
    t, dh = _run_mass_plant(obs, m, d, f, ff=0.0, T=T, n=int(14.0 / T), v0=0.003)
    # the fast mode (39.5 rad/s) is gone after ~0.3 s; from then on
    # d_hat - d ~ -0.8 * 1.013 exp(-0.5064 t); fit its log over 2..12 s
    tail = (t >= 2.0) & (t <= 12.0)
    rate = _fit_rate(t[tail], dh[tail] - d)
    assert rate == pytest.approx(SLOW, rel=0.02)
    assert rate == pytest.approx(-0.5064, rel=0.02)
    # converged: after 14 s the slow mode is at 0.81 exp(-7.09) = 6.7e-4 N
    assert abs(dh[-1] - d) < 1e-3
    assert np.all(np.diff(dh[t >= 1.0]) > 0)      # monotone approach, no overshoot


def test_observer_estimates_only_what_the_feedforward_misses():
    # eq. (11): with F_f = 0.3 N subtracted from the force, d_hat -> d - F_f = 0.5 N
    m, d, f, ff, T = 58.93, 0.8, 2.0, 0.3, 0.005
    obs = DisturbanceObserver([m], 40.0, 20.0, T)
    t, dh = _run_mass_plant(obs, m, d, f, ff, T, n=int(30.0 / T), v0=-0.002)
    tail = (t >= 2.0) & (t <= 12.0)
    assert _fit_rate(t[tail], dh[tail] - (d - ff)) == pytest.approx(SLOW, rel=0.02)
    # At the end the only error left is the bias of holding the sampled velocity of
    # an accelerating table over each period (a = (f - d)/m = 1.2/58.93 = 0.020363 m/s^2):
    # v_held - v is a sawtooth -a tau; its zero-mean part, integrated by the
    # high-frequency gain m k_ed / s of v -> d_hat, is + m k_ed a T^2 / 12 at the
    # sample instants = 58.93*20*0.020363*0.005^2/12 = 5.000e-5 N.
    bias = m * 20.0 * (f - d) / m * T ** 2 / 12.0
    assert_allclose(bias, 5.0e-5, rtol=1e-3)
    assert abs(dh[-1] - (d - ff) - bias) < 3e-6
    assert abs(dh[-1] - (d - ff)) < 1e-4


def test_observer_is_vectorised_over_axes_and_batch():
    T = 0.005
    obs = DisturbanceObserver([57.65, 58.93], 40.0, 20.0, T, batch_shape=(3,))
    assert obs.state.shape == (3, 2, 2)
    single = DisturbanceObserver([58.93], 40.0, 20.0, T)
    rng = np.random.default_rng(1)
    for _ in range(50):
        u = rng.normal(size=(3, 2))
        v = rng.normal(size=(3, 2)) * 1e-3
        obs.update(u, v)
        single.update(u[1, 1:], v[1, 1:])
    assert_allclose(obs.d_hat[1, 1], single.d_hat[0], rtol=1e-12)
    assert_allclose(obs.v_hat[1, 1], single.v_hat[0], rtol=1e-12)


def test_zoh_step_matches_continuous_solution_for_constant_inputs():
    # with u = f - F_f = 0, v = 0 held and state (v_hat, d_hat) = (0, 1): one step of the
    # discrete model equals expm(A T) applied to the state
    from scipy.linalg import expm
    m, T = 57.65, 0.005
    obs = DisturbanceObserver([m], 40.0, 20.0, T)
    obs.reset(0.0, 1.0)
    obs.update([0.0], [0.0])
    a, _ = continuous_matrices(m, 40.0, 20.0)
    assert_allclose(obs.state[0], expm(a * T) @ [0.0, 1.0], rtol=1e-12)


@pytest.mark.parametrize('kw, key', [({'k_ev': 0.0}, 'observer.k_ev'),
                                     ({'k_ev': -40.0}, 'observer.k_ev'),
                                     ({'k_ed': 0.0}, 'observer.k_ed'),
                                     ({'period': 0.0}, 'period'),
                                     ({'k_ev': float('nan')}, 'observer.k_ev')])
def test_bad_gains_raise_config_error(kw, key):
    args = {'mass': [57.65], 'k_ev': 40.0, 'k_ed': 20.0, 'period': 0.005}
    args.update(kw)
    with pytest.raises(ConfigError) as info:
        DisturbanceObserver(**args)
    assert info.value.key == key
    assert f"'{key}'" in str(info.value)


def test_bad_mass_raises_config_error():
    with pytest.raises(ConfigError, match="'mass'"):
        DisturbanceObserver([57.65, 0.0], 40.0, 20.0, 0.005)
