"""Safety supervision: each fault is detected in the cycle its table says, and latches."""

from __future__ import annotations

import math

import pytest

from feeddrive_ros.core.errors import ConfigError
from feeddrive_ros.core.safety import SafetyLimits, SafetyMonitor

T = 0.005
LIMITS = SafetyLimits(period=T, pdo_timeout_cycles=3, heartbeat_timeout=0.1,
                      command_timeout_periods=10, following_error_limit=(1e-3, 1e-3),
                      stall_timeout=0.5)


def ok_cycle(mon, k, **kw):
    args = dict(received=[True, True], heartbeat_age=[0.01, 0.01], command_age_periods=1.0,
                late=0.0)
    args.update(kw)
    return mon.before_sync(k, **args)


def test_nothing_trips_in_normal_cycles():
    mon = SafetyMonitor(['x', 'y'], LIMITS)
    for k in range(1000):
        assert ok_cycle(mon, k) is None
        assert mon.on_feedback(k, [False, False], [1e-6, -1e-6]) is None


def test_pdo_timeout_after_the_configured_consecutive_misses():
    mon = SafetyMonitor(['x', 'y'], LIMITS)
    ok_cycle(mon, 0)
    ok_cycle(mon, 1, received=[True, False])
    ok_cycle(mon, 2, received=[True, True])          # an isolated miss is not a fault
    for k in range(3, 6):
        f = ok_cycle(mon, k, received=[True, False])
    assert f is not None and f.kind == 'pdo_timeout' and f.where == 'y' and f.cycle == 5


def test_heartbeat_lost_once_the_age_passes_the_timeout():
    mon = SafetyMonitor(['x', 'y'], LIMITS)
    for k in range(100):
        age = k * T                                   # the heartbeat stopped at cycle 0
        f = ok_cycle(mon, k, heartbeat_age=[age, 0.0])
        if f:
            break
    assert f.kind == 'heartbeat_lost' and f.where == 'x'
    assert f.cycle == math.floor(0.1 / T) + 1           # first age above 0.1 s


def test_command_stale_after_the_configured_periods():
    mon = SafetyMonitor(['x', 'y'], LIMITS)
    assert ok_cycle(mon, 0, command_age_periods=None) is None      # not armed yet
    assert ok_cycle(mon, 1, command_age_periods=10.0) is None
    f = ok_cycle(mon, 2, command_age_periods=11.0)
    assert f.kind == 'command_stale' and f.cycle == 2


def test_drive_fault_and_following_error_in_the_same_cycle():
    mon = SafetyMonitor(['x', 'y'], LIMITS)
    f = mon.on_feedback(7, [False, True], None)
    assert f.kind == 'drive_fault' and f.where == 'y' and f.cycle == 7
    mon.reset()
    f = mon.on_feedback(8, [False, False], [0.0, -1.5e-3])
    assert f.kind == 'following_error' and f.where == 'y' and '1.5 mm' in f.detail


def test_stall_detected_by_a_late_sync():
    mon = SafetyMonitor(['x', 'y'], LIMITS)
    assert ok_cycle(mon, 0, late=0.09) is None                       # a VM hiccup
    f = ok_cycle(mon, 1, late=0.6)
    assert f.kind == 'sync_lost' and f.where == 'all'


def test_first_fault_latches_until_reset():
    mon = SafetyMonitor(['x', 'y'], LIMITS)
    first = mon.on_feedback(1, [True, False], None)
    again = ok_cycle(mon, 2, command_age_periods=50.0)
    assert again is first and mon.counts['command_stale'] == 0
    ok_cycle(mon, 3)
    assert mon.fault is first
    mon.reset()
    assert mon.fault is None and ok_cycle(mon, 4) is None
    assert mon.counts['drive_fault'] == 1


@pytest.mark.parametrize('field, value, key', [
    ('pdo_timeout_cycles', 0, 'can.pdo_timeout_cycles'),
    ('heartbeat_timeout', 0.0, 'can.heartbeat_timeout'),
    ('stall_timeout', -1.0, 'can.stall_timeout'),
    ('command_timeout_periods', 0, 'command_timeout_periods')])
def test_bad_limits_name_the_parameter(field, value, key):
    import dataclasses
    with pytest.raises(ConfigError, match=key):
        SafetyMonitor(['x', 'y'], dataclasses.replace(LIMITS, **{field: value}))
