"""Identification, Sec. 3.3-3.4: eq. (7), zero-phase filtering, fits of eq. (1) and (2)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from feeddrive_ros.core.friction import GaussianBranch
from feeddrive_ros.core.identification import (branch_rms, fit_conventional,
                                               fit_gaussian_branch, friction_estimate,
                                               lowpass, plateaus)


def test_eq7_known_answer():
    # d = f - m r'': f = 2 N, m = 57.65 kg, r'' = 0.01 m/s^2 -> 2 - 0.5765 = 1.4235 N
    assert_allclose(friction_estimate([2.0], 57.65, r_dd=[0.01]), [1.4235], rtol=1e-12)


def test_eq7_from_positions_when_there_is_no_reference():
    T = 0.005
    t = np.arange(4000) * T
    w = 0.475
    x = -0.02 + 0.02 * np.cos(w * t)                   # eq. (6)
    a = -0.02 * w * w * np.cos(w * t)
    f = 57.65 * a + 0.8                                 # a constant 0.8 N friction
    d = friction_estimate(f, 57.65, position=x, sample_period=T, cutoff_hz=2.0)
    assert_allclose(d[200:-200], 0.8, atol=2e-4)        # away from the filter's ends


def test_lowpass_is_zero_phase_and_checks_the_cutoff():
    T = 0.005
    t = np.arange(2000) * T
    slow = np.sin(2 * math.pi * 0.2 * t)
    y = lowpass(slow + 0.3 * np.sin(2 * math.pi * 40 * t), T, 5.0)
    assert np.max(np.abs(y[100:-100] - slow[100:-100])) < 5e-3   # no lag, 40 Hz gone
    with pytest.raises(ValueError, match='cutoff 150'):
        lowpass(slow, T, 150.0)


def test_plateaus_of_a_sweep_and_the_conventional_fit():
    # a piecewise constant-velocity reference, friction a0 sgn(v) + a2 v + noise
    T = 0.005
    speeds = [0.001, -0.001, 0.004, -0.004, 0.008, -0.008]
    v_ref = np.concatenate([np.linspace(0, s, 20).tolist() + [s] * 600 for s in speeds])
    rng = np.random.default_rng(1)
    d = 1.2554 * np.sign(v_ref) + 105.04 * v_ref + rng.normal(0, 0.01, v_ref.size)
    found = plateaus(v_ref, d, T, settle=1.0, min_length=0.5)
    assert [p.velocity for p in found] == speeds
    p = fit_conventional([q.velocity for q in found], [q.friction for q in found])
    assert_allclose([p.coulomb, p.viscous], [1.2554, 105.04], rtol=2e-3)
    assert p.static == p.coulomb and p.stribeck_velocity == 0.0


@pytest.mark.parametrize('positive', [True, False])
def test_gaussian_branch_fit_recovers_a_curve_it_was_not_tuned_to(positive):
    """Synthetic friction from a made-up eq. (2) branch (not Table 1), noisy: the fitted
    curve's RMS error against the truth is under 1 % of the curve's peak over
    0.5 mm/s <= |v| <= 12 mm/s."""
    s = 1.0 if positive else -1.0
    truth = GaussianBranch(coulomb=s * 0.55, viscous=88.0, height=(s * 0.42, s * 0.9),
                           center=(s * 0.0025, s * 0.0085), width=(0.0016, 0.0022))
    rng = np.random.default_rng(7)

    def curve(v):           # eq. (2) written out independently of the package
        terms = zip(truth.height, truth.center, truth.width)
        return truth.coulomb + truth.viscous * v + sum(a * np.exp(-((v - b) / c) ** 2)
                                                       for a, b, c in terms)
    v = s * rng.uniform(0.0005, 0.012, 4000)
    f_true = curve(v)
    fit = fit_gaussian_branch(v, f_true + rng.normal(0, 0.02, v.size), 2, positive)
    grid = s * np.linspace(0.0005, 0.012, 500)
    rms = branch_rms(fit, grid, curve(grid))
    peak = np.max(np.abs(f_true))
    assert rms < 0.01 * peak, (rms, peak)
    assert (fit.coulomb >= 0) == positive and all((b >= 0) == positive for b in fit.center)
