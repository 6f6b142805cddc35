"""Bounds of a published reference: points, sampling for the motion, axis limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from feeddrive_ros.core.errors import ConfigError
from feeddrive_ros.core.trajectory import (
    DEFAULT_AXIS_LIMITS,
    MAX_POINTS,
    PRESETS,
    AxisLimits,
    check_limits,
    check_sampling,
    generate,
    peak_motion,
    point_count,
    spec_with,
)


@pytest.mark.parametrize('preset', sorted(k for k, v in PRESETS.items()
                                            if v.shape in ('circle', 'sine', 'sweep')))
def test_the_presets_are_within_every_bound(preset):
    spec = PRESETS[preset]
    check_sampling(spec)
    check_limits(spec, ['x', 'y'], {})
    assert point_count(spec) == len(generate(spec)) <= MAX_POINTS


@pytest.mark.parametrize('preset, overrides', [
    ('paper_circle_high', {}), ('paper_sine', {'axes_mask': (True, False)}),
    ('paper_sweep', {'axes_mask': (False, True)}), ('paper_circle_low', {'radius': 0.3})])
def test_closed_form_peaks_match_the_generated_reference(preset, overrides):
    spec = spec_with(PRESETS[preset], sample_period=0.001, **overrides)
    ref = generate(spec)
    peaks, _ = peak_motion(spec)
    for i in range(2):
        v, a, j = peaks[i]
        np.testing.assert_allclose(np.abs(ref.v[:, i]).max(), v, rtol=1e-4, atol=1e-15)
        np.testing.assert_allclose(np.abs(ref.a[:, i]).max(), a, rtol=1e-3, atol=1e-15)
        assert np.abs(ref.jerk[:, i]).max() <= j * 1.01 + 1e-15


def test_too_many_points_are_refused_before_anything_is_allocated():
    spec = spec_with(PRESETS['paper_circle_high'], sample_period=1e-6)
    with pytest.raises(ConfigError) as err:
        check_sampling(spec)
    assert err.value.key == 'sample_period' and 'at most 100000' in str(err.value)
    assert '2.646e+07 points' in str(err.value)
    edge = spec.duration / (MAX_POINTS - 1)
    check_sampling(spec_with(spec, sample_period=edge * 1.0001))
    with pytest.raises(ConfigError):
        check_sampling(spec_with(spec, sample_period=edge * 0.999))


@pytest.mark.parametrize('preset, ts, words', [
    ('paper_circle_high', 100.0, ['100 points per period', '13.2278 s', '<= 0.132278']),
    ('paper_circle_high', 0.14, ['100 points per period']),
    ('paper_sweep', 0.03, ['10 points per velocity blend of 0.25 s', '<= 0.025']),
])
def test_a_period_too_long_for_the_motion_is_refused(preset, ts, words):
    with pytest.raises(ConfigError) as err:
        check_sampling(spec_with(PRESETS[preset], sample_period=ts))
    for w in words:
        assert w in str(err.value), str(err.value)
    check_sampling(spec_with(PRESETS['paper_circle_high'], sample_period=0.13))
    check_sampling(spec_with(PRESETS['paper_sweep'], sample_period=0.025))


@pytest.mark.parametrize('field, value, key', [
    ('center', (math.nan, 0.0), 'center[0]'), ('offset', (0.0, math.inf), 'offset[1]'),
    ('radius', math.nan, 'radius'), ('amplitude', -math.inf, 'amplitude'),
    ('omega', math.inf, 'omega'), ('speeds', (0.001, math.nan), 'speeds[1]'),
    ('plateau_time', math.nan, 'plateau_time'), ('sample_period', math.inf, 'sample_period'),
])
def test_non_finite_values_are_refused(field, value, key):
    shape = 'sweep' if field in ('speeds', 'plateau_time') else 'circle'
    spec = spec_with(PRESETS['paper_circle_high'], shape=shape, **{field: value})
    with pytest.raises(ConfigError) as err:
        spec.validate()
    assert err.value.key == key


def test_axis_limits_refuse_a_fast_circle_naming_axis_limit_and_peak():
    spec = spec_with(PRESETS['paper_circle_high'], radius=1000.0)     # a 475 m/s circle
    with pytest.raises(ConfigError) as err:
        check_limits(spec, ['x', 'y'], {})
    assert err.value.key == 'x.limits.velocity'
    assert 'reaches 475 m/s on axis x' in str(err.value) and "is 0.05 m/s" in str(err.value)
    # acceleration: 10 mm at 4 rad/s is 0.04 m/s (allowed) and 0.16 m/s^2, over 0.1 m/s^2
    fast = spec_with(PRESETS['paper_circle_high'], radius=0.01, omega=4.0)
    check_limits(fast, ['x', 'y'], {})
    lim = AxisLimits(velocity=1.0, acceleration=0.1, jerk=100.0)
    with pytest.raises(ConfigError) as err:
        check_limits(fast, ['x', 'y'], {'y': lim, 'x': lim})
    assert err.value.key == 'x.limits.acceleration' and '0.16 m/s^2' in str(err.value)
    # a sine on y only: x's tight limit does not matter
    sine = spec_with(PRESETS['paper_sine'], axes_mask=(False, True))
    check_limits(sine, ['x', 'y'], {'x': AxisLimits(1e-9, 1e-9, 1e-9)})
    with pytest.raises(ConfigError, match='y.limits.jerk'):
        check_limits(sine, ['x', 'y'], {'y': AxisLimits(1.0, 1.0, 1e-3)})
    with pytest.raises(ConfigError, match="'x.limits.velocity' must be a finite number"):
        check_limits(sine, ['x', 'y'], {'x': AxisLimits(math.nan, 1.0, 1.0)})
    assert DEFAULT_AXIS_LIMITS == AxisLimits(0.05, 1.0, 20.0)


def test_peaks_of_the_points_for_a_shape_without_a_closed_form():
    from feeddrive_ros.core.trajectory import reference_peaks
    spec = spec_with(PRESETS['paper_circle_high'], sample_period=0.001)
    ref = generate(spec)
    closed, _ = peak_motion(spec)
    for got, want in zip(reference_peaks(ref), closed):
        np.testing.assert_allclose(got[:2], want[:2], rtol=1e-3)
        np.testing.assert_allclose(got[2], want[2], rtol=2e-2)
    assert peak_motion(spec_with(spec, shape='other')) is None


def test_iso230_4_and_multisine_sample_periods_are_bounded_before_sampling():
    import tracemalloc
    iso = PRESETS['iso230_4_circle']
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match='at most 100000'):
            check_sampling(spec_with(iso, sample_period=1e-6))     # 4e7 points: refused
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6                      # planned, not sampled (4e7 points: > 1 GB)
    with pytest.raises(ConfigError, match=r'100 points per period 2 pi / omega'):
        check_sampling(spec_with(iso, sample_period=0.5))
    with pytest.raises(ConfigError, match=r'2 pi / \(harmonics omega\) = 1.25 s'):
        check_sampling(spec_with(PRESETS['ident_multisine'], sample_period=0.5))
    check_sampling(spec_with(PRESETS['ident_multisine'], sample_period=0.001))
