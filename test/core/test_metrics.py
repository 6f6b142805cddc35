"""Contour error, axis reversals and the Tables 2-3 summary."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from feeddrive_ros.core.metrics import (
    circle_contour_error,
    contour_error,
    point_segment_distance,
    reversal_times,
    summarize,
)
from feeddrive_ros.core.trajectory import PRESETS, generate


def test_point_segment_distance_hand_values():
    a, b = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    q = np.array([[1.0, 1.0],      # above the middle: 1
                  [3.0, 4.0],      # beyond b: |(1, 4)| = sqrt(17)
                  [-3.0, -4.0],    # before a: 5
                  [0.5, 0.0]])     # on it: 0
    assert_allclose(point_segment_distance(q, a, b), [1.0, math.sqrt(17.0), 5.0, 0.0],
                    rtol=1e-15)
    # degenerate segment: distance to the point
    assert_allclose(point_segment_distance(q[:1], a, a), [math.sqrt(2.0)], rtol=1e-15)


def test_polyline_contour_error_agrees_with_exact_circle():
    # eq. (13) sampled at 5 ms: chord angle w T = 0.475*0.005 = 2.375e-3 rad; a chord's
    # sag is R (1 - cos(wT/2)) = 0.02 * (1.1875e-3)^2 / 2 = 1.41e-8 m < 2e-8 m
    R, w, T = 0.02, 0.475, 0.005
    ref = generate(PRESETS['paper_circle_high'])
    path = ref.p
    n = len(path) - 1
    rng = np.random.default_rng(7)
    # points between samples k and k+1 (half-way in angle: worst case for the sag),
    # off the circle by up to +-20 um inwards and outwards
    ang = w * (ref.t[:n] + T / 2)
    off = rng.uniform(-2e-5, 2e-5, n)
    q = np.stack([(R + off) * np.cos(ang), (R + off) * np.sin(ang)], 1)
    exact = circle_contour_error(q, (0.0, 0.0), R)
    assert_allclose(exact, np.abs(off), atol=1e-17, rtol=1e-9)
    poly = contour_error(q, path)
    sag = R * (1 - math.cos(w * T / 2))
    assert_allclose(sag, 1.41e-8, rtol=1e-2)
    diff = poly - exact
    assert np.max(np.abs(diff)) < 2e-8
    # and the difference is the sag itself: outside the chord the polyline is farther
    # (+sag), inside nearer (-sag); points closer to the circle than the sag aside
    far = np.abs(off) > 2 * sag
    assert_allclose(diff[far], np.sign(off[far]) * sag, atol=2e-11)


def test_contour_error_window_ignores_far_parts_of_a_crossing_path():
    # a figure-eight-like polyline returns near the same point later; with the window
    # the early sample is measured against its own part of the path
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 0.1],
                     [1.0, -1.0]] + [[1.0, -1.0 - k] for k in range(1, 60)])
    q = np.array([[1.0, 0.05]])
    # unrestricted nearest: the downward leg at x = 1 (distance 0) vs the first leg (0.05)
    assert contour_error(q, path, index=[1], window=2)[0] == pytest.approx(0.05)
    assert contour_error(q, path, index=[1], window=50)[0] == pytest.approx(0.0, abs=1e-15)


def test_circle_contour_error_hand_values():
    q = np.array([[0.03, 0.0], [0.0, 0.01], [0.0, 0.0]])
    # | |q - c| - R | with c = (0.01, 0), R = 0.02: |0.02 - 0.02| = 0; |sqrt(2)*0.01 - 0.02|;
    # |0.01 - 0.02| = 0.01
    assert_allclose(circle_contour_error(q, (0.01, 0.0), 0.02),
                    [0.0, 0.02 - math.sqrt(2) * 0.01, 0.01], atol=1e-17)


def test_reversal_times_circle_eq13():
    w = 0.475
    ref = generate(PRESETS['paper_circle_high'])
    rev = reversal_times(ref.t, ref.v)
    # v_x = -R w sin(w t) changes sign at pi/w, 2 pi/w, 3 pi/w (not at 0 or 4 pi/w);
    # v_y = R w cos(w t) at pi/2w, 3pi/2w, 5pi/2w, 7pi/2w.  pi/w = 6.613879 s
    expected = sorted([(0, k * math.pi / w) for k in (1, 2, 3)]
                      + [(1, k * math.pi / (2 * w)) for k in (1, 3, 5, 7)], key=lambda x: x[1])
    assert [a for a, _ in rev] == [1, 0, 1, 0, 1, 0, 1]
    assert [a for a, _ in rev] == [a for a, _ in expected]
    # linear interpolation across a sine zero crossing is exact to ~ (wT)^3: < 1 us
    assert_allclose([t for _, t in rev], [t for _, t in expected], atol=1e-6)
    assert_allclose(rev[0][1], 3.306940, atol=1e-6)


def test_reversal_times_skips_zero_samples_and_interpolates():
    t = np.arange(8) * 0.1
    v = np.array([[0.0, 1.0], [1.0, 1.0], [0.0, 1.0], [0.0, 1.0], [-3.0, 1.0],
                  [-1.0, 1.0], [1.0, 1.0], [0.0, 0.0]])
    # axis 0: +1 at 0.1 then -3 at 0.4 (zeros between skipped): 0.1 + 0.3 * 1/4 = 0.175;
    #         -1 at 0.5 then +1 at 0.6: 0.55.  the start (0 -> 1) and the stop are not
    #         reversals; axis 1 never changes sign
    rev = reversal_times(t, v)
    assert [a for a, _ in rev] == [0, 0]
    assert_allclose([x for _, x in rev], [0.175, 0.55], rtol=1e-12)


def _synthetic():
    # 1001 samples at 10 ms; reversal of axis 0 between 5.00 s (-0.005) and 5.01 s (+0.005)
    # -> t_r = 5.005 s; axis 1 moves at constant speed (no reversal)
    t = np.arange(1001) * 0.01
    v = np.stack([t - 5.005, np.ones_like(t)], 1)
    e = np.full(1001, 2e-6)           # 2 um everywhere
    e[520] = 10e-6                    # glitch at 5.20 s, inside 5.005 +- 0.5 s
    e[560] = 11e-6                    # 5.60 s: just outside the window (5.505 s)
    e[800] = 12e-6                    # 8.00 s: the maximum, far from the reversal
    return t, e, v


def test_summarize_known_values():
    t, e, v = _synthetic()
    m = summarize(t, e, v)
    # sum e = 998*2 + 10 + 11 + 12 = 2029 um, sum e^2 = 998*4 + 100 + 121 + 144 = 4357 um^2
    # rms = sqrt(4357/1001) = sqrt(4.352647) = 2.086300 um
    # mean = 2029/1001 = 2.026973; std = sqrt(4.352647 - 4.108620) = sqrt(0.244027)
    #      = 0.493992 um
    assert m.samples == 1001
    assert_allclose(m.max_error, 12e-6, rtol=1e-12)
    assert_allclose(m.max_glitch, 10e-6, rtol=1e-12)
    assert_allclose(m.rms, math.sqrt(4357 / 1001) * 1e-6, rtol=1e-12)
    assert_allclose(m.rms, 2.086300e-6, rtol=1e-6)
    assert_allclose(m.std, math.sqrt(4357 / 1001 - (2029 / 1001) ** 2) * 1e-6, rtol=1e-9)
    assert_allclose(m.std, 0.493992e-6, rtol=1e-5)
    assert len(m.glitches) == 1
    axis, tr, g = m.glitches[0]
    assert axis == 0
    assert_allclose(tr, 5.005, rtol=1e-12)
    assert_allclose(g, 10e-6, rtol=1e-12)
    um = m.as_um()
    assert_allclose(um['max_contour_error_um'], 12.0, rtol=1e-12)
    assert_allclose(um['max_quadrant_glitch_um'], 10.0, rtol=1e-12)


def test_summarize_window_and_skip():
    t, e, v = _synthetic()
    # a 0.6 s window reaches 5.605 s and catches the 11 um spike at 5.60 s
    assert_allclose(summarize(t, e, v, glitch_window=0.6).max_glitch, 11e-6, rtol=1e-12)
    # a 0.1 s window sees only the 2 um baseline
    assert_allclose(summarize(t, e, v, glitch_window=0.1).max_glitch, 2e-6, rtol=1e-12)
    # skipping the first 9 s leaves 101 samples of 2 um and no reversal in them
    m = summarize(t, e, v, skip=9.0)
    assert m.samples == 101
    assert_allclose([m.max_error, m.rms], [2e-6, 2e-6], rtol=1e-12)
    assert m.std == pytest.approx(0.0, abs=1e-18)
    assert m.max_glitch == 0.0
    with pytest.raises(ValueError):
        summarize([], [], np.zeros((0, 2)))


@pytest.mark.parametrize('window', [1, 5, 50, 500])
def test_polyline_one_point_equals_the_batch_contour_error(window):
    """The control loop's one-point search gives the batch function's value, bit for bit,
    at the path's ends, with windows wider than the path, and across a zero-length
    segment (a reference at rest)."""
    from feeddrive_ros.core.metrics import Polyline
    rng = np.random.default_rng(3)
    th = np.linspace(0, 1.5 * np.pi, 200)
    path = np.c_[0.02 * np.cos(th), 0.02 * np.sin(th)]
    path = np.insert(path, 50, path[50], axis=0)           # a repeated point
    poly = Polyline(path)
    idx = np.r_[0, 1, 49, 50, 51, rng.integers(0, len(path), 40), len(path) - 2, len(path) - 1]
    q = path[idx] + rng.normal(0, 1e-4, (idx.size, 2))
    batch = contour_error(q, path, idx, window=window)
    one = np.array([poly.contour_error(tuple(qk), int(k), window) for qk, k in zip(q, idx)])
    np.testing.assert_array_equal(one, batch)
    # and the value is a real distance: never more than to the aligned reference point
    assert np.all(one <= np.hypot(*(q - path[idx]).T) + 1e-18)


def test_polyline_known_answer():
    from feeddrive_ros.core.metrics import Polyline
    poly = Polyline([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert poly.contour_error((0.5, 0.25), 0) == 0.25        # above the first segment
    assert poly.contour_error((2.0, 0.5), 1) == 1.0          # right of the second
    assert poly.contour_error((-3.0, -4.0), 0) == 5.0        # before the start: the end point
    assert Polyline([[1.0, 1.0]]).contour_error((4.0, 5.0), 0) == 5.0
