"""Reference trajectories: presets eq. (6), (12), (13), the Sec. 3.3 sweep, the buffer."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from feeddrive_ros.core.errors import ConfigError
from feeddrive_ros.core.trajectory import (
    PAPER_SWEEP_SPEEDS,
    PRESETS,
    Reference,
    ReferenceBuffer,
    TrajectorySpec,
    generate,
    spec_with,
)

# Sec. 3.3, as printed, mm/s
SWEEP_MM_S = [0.01, 0.04, 0.08, 0.15, 0.2, 0.4, 0.5, 1.0, 1.5, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0,
              5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5, 9.0]


def test_sweep_speeds_are_section_3_3():
    assert len(PAPER_SWEEP_SPEEDS) == 23
    assert_allclose(PAPER_SWEEP_SPEEDS, [v / 1000 for v in SWEEP_MM_S], rtol=1e-12)


def test_circle_high_eq13_values():
    ref = generate(PRESETS['paper_circle_high'])
    # t = 0: p = (R, 0) = (0.02, 0); v = (0, R w) = (0, 0.02*0.475) = (0, 0.0095);
    #        a = (-R w^2, 0) = (-0.02*0.225625, 0) = (-0.0045125, 0)
    assert_allclose(ref.p[0], [0.02, 0.0], atol=1e-15)
    assert_allclose(ref.v[0], [0.0, 0.0095], atol=1e-15)
    assert_allclose(ref.a[0], [-0.0045125, 0.0], atol=1e-15)
    # t = 1 s (sample 200): w t = 0.475; cos = 0.889293, sin = 0.457338
    #   p = 0.02 (0.889293, 0.457338) = (0.01778586, 0.00914676)
    #   v = 0.0095 (-0.457338, 0.889293) = (-0.00434471, 0.00844828)
    assert ref.t[200] == pytest.approx(1.0, abs=1e-12)
    assert_allclose(ref.p[200], [0.02 * math.cos(0.475), 0.02 * math.sin(0.475)], rtol=1e-12)
    assert_allclose(ref.p[200], [0.01778586, 0.00914676], atol=1e-8)
    assert_allclose(ref.v[200], [-0.0095 * math.sin(0.475), 0.0095 * math.cos(0.475)],
                    rtol=1e-12)
    assert_allclose(ref.v[200], [-0.00434471, 0.00844828], atol=1e-8)
    # speed 9.5 mm/s and radius 20 mm everywhere
    assert_allclose(np.hypot(*ref.v.T), 0.0095, rtol=1e-12)
    assert_allclose(np.hypot(*ref.p.T), 0.02, rtol=1e-12)


def test_circle_low_eq12_values():
    ref = generate(PRESETS['paper_circle_low'])
    # R = 10 mm, w = 0.3 rad/s: v(0) = (0, 0.003) (3 mm/s); a(0) = (-0.01*0.09, 0) = (-0.0009, 0)
    assert_allclose(ref.p[0], [0.01, 0.0], atol=1e-15)
    assert_allclose(ref.v[0], [0.0, 0.003], atol=1e-15)
    assert_allclose(ref.a[0], [-0.0009, 0.0], atol=1e-15)
    # quarter turn at t = pi/(2w) = 5.235988 s: p = (0, R), v = (-Rw, 0)
    k = int(round(math.pi / (2 * 0.3) / 0.005))        # 1047, t = 5.235 s (0.988 ms early)
    tk = k * 0.005
    assert_allclose(ref.p[k], [0.01 * math.cos(0.3 * tk), 0.01 * math.sin(0.3 * tk)], rtol=1e-12)
    # 0.988 ms early: x = R sin(w * 0.988e-3) = 0.01 * 2.963e-4 = 2.963e-6 m
    assert_allclose(ref.p[k], [2.963e-6, 0.01], atol=1e-9)


def test_sine_eq6_values():
    spec = PRESETS['paper_sine']
    ref = generate(spec)
    # r = -20 + 20 cos(0.475 t) mm on both axes
    assert_allclose(ref.p[0], [0.0, 0.0], atol=1e-15)          # -0.02 + 0.02
    assert_allclose(ref.v[0], [0.0, 0.0], atol=1e-15)
    # a(0) = -A w^2 = -0.02*0.225625 = -0.0045125
    assert_allclose(ref.a[0], [-0.0045125, -0.0045125], atol=1e-15)
    # t = 2 s: -0.02 + 0.02 cos(0.95) = -0.02 + 0.02*0.581683 = -0.00836635
    #          (0.02*0.58168309 = 0.01163366 -> -0.00836634)
    #          v = -0.02*0.475 sin(0.95) = -0.0095*0.8134155 = -0.00772745
    assert_allclose(ref.p[400], [-0.02 + 0.02 * math.cos(0.95)] * 2, rtol=1e-12)
    assert_allclose(ref.p[400], [-0.00836634] * 2, atol=1e-8)
    assert_allclose(ref.v[400], [-0.00772745] * 2, atol=1e-8)
    # minimum -40 mm at t = pi/w; the 5 ms grid misses it by <= 2.5 ms:
    #   A (1 - cos(w * 2.5e-3)) <= 0.02 * (1.1875e-3)^2 / 2 = 1.4e-8 m
    assert ref.p[:, 0].min() == pytest.approx(-0.04, abs=1.5e-8)
    assert ref.p[:, 0].max() == pytest.approx(0.0, abs=1e-12)


def test_sine_one_axis_holds_the_other():
    spec = spec_with(PRESETS['paper_sine'], axes_mask=[True, False], repeat=1)
    ref = generate(spec)
    # the held axis sits at offset + amplitude (= the moving axis's start), at rest
    assert_allclose(ref.p[:, 1], 0.0, atol=1e-15)
    assert_array_equal(ref.v[:, 1], 0.0)
    assert_array_equal(ref.a[:, 1], 0.0)
    assert ref.p[:, 0].min() == pytest.approx(-0.04, abs=1.5e-8)


@pytest.mark.parametrize('name, w, reps', [('paper_circle_high', 0.475, 1),
                                           ('paper_circle_low', 0.3, 1),
                                           ('paper_sine', 0.475, 3)])
def test_durations_are_4pi_over_w(name, w, reps):
    # 4 pi / 0.475 = 26.4554 s; 4 pi / 0.3 = 41.8879 s; the sine is repeated 3 times
    spec = PRESETS[name]
    assert spec.duration == pytest.approx(reps * 4 * math.pi / w, rel=1e-12)
    ref = generate(spec)
    assert ref.t[0] == 0.0
    assert np.all(np.abs(np.diff(ref.t) - 0.005) < 1e-12)
    assert spec.duration - 0.005 < ref.t[-1] <= spec.duration + 1e-9


def _check_derivatives(ref, v_tol, a_tol):
    h = ref.t[1] - ref.t[0]
    fd_v = (ref.p[2:] - ref.p[:-2]) / (2 * h)
    fd_a = (ref.v[2:] - ref.v[:-2]) / (2 * h)
    assert np.max(np.abs(fd_v - ref.v[1:-1])) < v_tol
    assert np.max(np.abs(fd_a - ref.a[1:-1])) < a_tol


@pytest.mark.parametrize('name', ['paper_circle_high', 'paper_circle_low', 'paper_sine'])
def test_smooth_presets_derivatives_are_consistent(name):
    # central differences on a 5 ms grid: error <= h^2/6 |p'''| = h^2/6 R w^3
    #   (eq. 13: 4.17e-6 * 0.02 * 0.10717 = 8.9e-9 m/s); the same for a with R w^4
    spec = PRESETS[name]
    r = spec.radius if spec.shape == 'circle' else spec.amplitude
    w, h = spec.omega, spec.sample_period
    _check_derivatives(generate(spec), h ** 2 / 6 * r * w ** 3 * 1.01,
                       h ** 2 / 6 * r * w ** 4 * 1.01)


def test_sweep_derivatives_are_consistent():
    # a blend from v_a to v_b in d = 0.25 s has |jerk| <= pi^2 |dv| / (2 d^2); the largest
    # dv is 9 -> -9 mm/s: 9.8696 * 0.018 / 0.125 = 1.4212 m/s^3.
    # velocity: central-difference error <= h^2/6 * jmax = 4.17e-6 * 1.4212 = 5.9e-6 m/s;
    # acceleration: the jerk jumps at each blend end (a is only C0 there), so the
    #   central difference of v can be off by up to h/2 * jmax = 3.6e-3 m/s^2
    h, jmax = 0.005, math.pi ** 2 * 0.018 / (2 * 0.25 ** 2)
    assert_allclose(jmax, 1.4212, rtol=1e-4)
    ref = generate(PRESETS['paper_sweep'])
    _check_derivatives(ref, h ** 2 / 6 * jmax * 1.01, h / 2 * jmax)
    # a itself is continuous: no sample-to-sample jump above h * jmax
    assert np.max(np.abs(np.diff(ref.a[:, 0]))) <= h * jmax * 1.0001


def _plateaus(ref, axis=0):
    """Runs of samples with a == 0 exactly and v != 0: (v, duration)."""
    a, v, t = ref.a[:, axis], ref.v[:, axis], ref.t
    flat = (a == 0.0) & (v != 0.0)
    out = []
    k = 0
    while k < len(t):
        if flat[k]:
            j = k
            while j + 1 < len(t) and flat[j + 1] and v[j + 1] == v[k]:
                j += 1
            out.append((v[k], t[j] - t[k]))
            k = j + 1
        else:
            k += 1
    return out


def test_sweep_visits_all_23_speeds_both_ways_and_ends_at_rest():
    spec = PRESETS['paper_sweep']
    ref = generate(spec)
    plateaus = _plateaus(ref)
    expected = []
    for s in SWEEP_MM_S:
        expected += [s / 1000, -s / 1000]
    assert len(plateaus) == 46
    assert_allclose([v for v, _ in plateaus], expected, rtol=1e-12)
    # each plateau lasts plateau_time = 3 s (the 5 ms sample at the blend start joins it)
    assert_allclose([d for _, d in plateaus], 3.0, atol=0.0051)
    # duration: 47 blends of 0.25 s + 46 plateaus of 3 s = 11.75 + 138 = 149.75 s
    assert spec.duration == pytest.approx(149.75, rel=1e-12)
    assert ref.t[-1] == pytest.approx(149.75, abs=1e-9)
    # starts and ends at rest; the y axis is moved too (axes_mask default both)
    assert_array_equal(ref.v[0], 0.0)
    assert_allclose(ref.v[-1], 0.0, atol=1e-15)
    assert_allclose(ref.a[-1], 0.0, atol=1e-15)
    assert_allclose(ref.p[0], 0.0, atol=0)
    # net displacement: every +s plateau is undone by the -s one (and the blends cancel)
    assert_allclose(ref.p[-1], 0.0, atol=1e-12)
    assert_allclose(ref.p[:, 1], ref.p[:, 0], rtol=0)


def test_sweep_position_at_end_of_first_plateau():
    spec = spec_with(PRESETS['paper_sweep'], speeds=[0.002], plateau_time=1.0, blend_time=0.2)
    ref = generate(spec)
    # blend 0 -> 2 mm/s over 0.2 s covers 0.2 * (0 + 0.002)/2 = 0.0002 m; then 1 s at
    # 0.002 m/s: p(1.2 s) = 0.0002 + 0.002 = 0.0022 m
    k = int(round(1.2 / 0.005))
    assert_allclose(ref.p[k, 0], 0.0022, rtol=1e-12)
    # blend midpoint t = 0.1 s: v = 0.002 * 0.5 (1 - cos(pi/2)) = 0.001,
    #   a = 0.002 * 0.5 * pi / 0.2 * sin(pi/2) = 0.0157080
    assert_allclose(ref.v[20, 0], 0.001, rtol=1e-12)
    assert_allclose(ref.a[20, 0], 0.002 * 0.5 * math.pi / 0.2, rtol=1e-12)


def test_spec_validation():
    with pytest.raises(ConfigError, match="'shape'"):
        TrajectorySpec(shape='square').validate()
    with pytest.raises(ConfigError, match="'omega'"):
        generate(TrajectorySpec(omega=0.0))
    with pytest.raises(ConfigError, match=r"'speeds\[1\]'"):
        generate(TrajectorySpec(shape='sweep', speeds=(0.001, -0.002)))
    with pytest.raises(ConfigError, match="'repeat'"):
        TrajectorySpec(repeat=0).validate()


def test_reference_jerk_is_derivative_of_acceleration():
    ref = generate(PRESETS['paper_circle_high'])
    # r''' = R w^3 (sin wt, -cos wt); at t = 1 s: 0.02 * 0.107172 (0.457338, -0.889293)
    j = ref.jerk
    t = ref.t[200]
    expected = 0.02 * 0.475 ** 3 * np.array([math.sin(0.475 * t), -math.cos(0.475 * t)])
    assert_allclose(j[200], expected, rtol=1e-5)


# --- ReferenceBuffer ------------------------------------------------------------------

def _cubic_reference(t0=1.0, n=11, h=0.1):
    # p = (tau^3, -2 tau^2 + tau), tau = t - t0; analytic v and a: Hermite interpolation
    # of a cubic from (p, v) at both ends is exact, and v, a are linear in tau for axis 1
    tau = np.arange(n) * h
    p = np.stack([tau ** 3, -2 * tau ** 2 + tau], 1)
    v = np.stack([3 * tau ** 2, -4 * tau + 1], 1)
    a = np.stack([6 * tau, -4 + 0 * tau], 1)
    return Reference(t0 + tau, p, v, a)


def test_buffer_hold_before_start_and_after_end():
    buf = ReferenceBuffer(2)
    with pytest.raises(LookupError):
        buf.sample(0.0)
    buf.insert(_cubic_reference())
    before = buf.sample(0.5)
    assert not before.active
    assert_array_equal(before.p, [0.0, 0.0])
    assert_array_equal(before.v, 0.0)
    assert_array_equal(before.a, 0.0)
    after = buf.sample(5.0)
    assert not after.active
    # last point tau = 1: p = (1, -2 + 1) = (1, -1)
    assert_allclose(after.p, [1.0, -1.0], rtol=1e-12)
    assert_array_equal(after.v, 0.0)
    assert_array_equal(after.a, 0.0)
    assert buf.end_time == pytest.approx(2.0)


def test_buffer_exact_at_grid_points():
    ref = _cubic_reference()
    buf = ReferenceBuffer(2)
    buf.insert(ref)
    for k in (0, 3, 10):
        s = buf.sample(float(ref.t[k]))
        assert s.active and s.index == k
        assert_array_equal(s.p, ref.p[k])
        assert_array_equal(s.v, ref.v[k])
        assert_array_equal(s.a, ref.a[k])


def test_buffer_interpolates_between_points():
    buf = ReferenceBuffer(2)
    buf.insert(_cubic_reference())
    # t = 1.35: tau = 0.35 -> p = (0.042875, -2*0.1225 + 0.35) = (0.042875, 0.105)
    s = buf.sample(1.35)
    assert s.active
    assert_allclose(s.p, [0.042875, 0.105], rtol=1e-12)
    # v, a linear between the points 0.3 and 0.4: axis 1 exact (-4*0.35 + 1 = -0.4);
    # axis 0: (3*0.09 + 3*0.16)/2 = 0.375 (the lerp of 3 tau^2, not 3*0.1225)
    assert_allclose(s.v, [0.375, -0.4], rtol=1e-12)
    assert_allclose(s.a, [6 * 0.35, -4.0], rtol=1e-12)
    assert s.index in (3, 4)


def test_buffer_later_message_replaces_points_after_its_first_time():
    buf = ReferenceBuffer(2)
    first = _cubic_reference(t0=0.0, n=11)              # 0.0 .. 1.0
    buf.insert(first)
    second = Reference(0.5 + np.arange(11) * 0.1, np.full((11, 2), 7.0), np.zeros((11, 2)),
                       np.zeros((11, 2)))               # 0.5 .. 1.5, constant (7, 7)
    buf.insert(second)
    assert buf.end_time == pytest.approx(1.5)
    assert len(buf.ref) == 5 + 11                       # 0.0..0.4 kept, then the new 11
    # before the new message's start: the old points
    assert_array_equal(buf.sample(0.4).p, first.p[4])
    # at and after it: the new message (the old point at t = 0.5 is replaced too)
    assert_array_equal(buf.sample(0.5).p, [7.0, 7.0])
    assert_array_equal(buf.sample(0.8).p, [7.0, 7.0])
    # a streamed single point extends the buffer
    buf.insert(Reference(np.array([1.6]), np.array([[8.0, 8.0]]), np.zeros((1, 2)),
                         np.zeros((1, 2))))
    assert buf.end_time == pytest.approx(1.6)
    assert_array_equal(buf.sample(1.6).p, [8.0, 8.0])


def test_buffer_rejects_wrong_axis_count():
    buf = ReferenceBuffer(2)
    with pytest.raises(ValueError):
        buf.insert(Reference(np.array([0.0]), np.zeros((1, 3)), np.zeros((1, 3)),
                             np.zeros((1, 3))))


def test_identification_multisine_reverses_often_and_sweeps_the_speeds():
    spec = PRESETS['ident_multisine']
    ref = generate(spec)
    assert ref.t[-1] == pytest.approx(60.0)
    assert_allclose(ref.p[0], spec.offset, atol=1e-15)
    assert_allclose(ref.p[-1], spec.offset, atol=1e-15)
    assert_allclose([ref.v[0], ref.v[-1], ref.a[0], ref.a[-1]], 0.0, atol=1e-15)
    for i in range(2):
        v = ref.v[:, i]
        assert np.max(np.abs(v)) == pytest.approx(spec.max_speed, rel=0.05)
        reversals = np.count_nonzero(np.sign(v[1:]) * np.sign(v[:-1]) < 0)
        assert reversals >= 40                                  # about one a second
        # every tenth of the speed range is visited for at least 1.5 s
        counts = np.histogram(np.abs(v), bins=10, range=(0, spec.max_speed))[0]
        assert counts.min() * spec.sample_period > 1.5, counts
        # consistent derivatives
        assert_allclose(np.gradient(ref.p[:, i], ref.t)[1:-1], v[1:-1], atol=2e-6)
        assert_allclose(np.gradient(v, ref.t)[1:-1], ref.a[1:-1, i], atol=3e-4)
    assert not np.allclose(ref.v[:, 0], ref.v[:, 1])           # independent phases
    assert_array_equal(generate(spec).p, ref.p)                  # seeded: reproducible
    with pytest.raises(ConfigError, match='harmonics'):
        spec_with(spec, harmonics=0).validate()
    with pytest.raises(ConfigError, match='blend_time'):
        spec_with(spec, blend_time=40.0).validate()
