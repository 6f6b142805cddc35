"""The drives' supervision of the master as pure logic (core.cia402): the 0x1016 entry,
the heartbeat consumer on a clock the test advances, and the 0x6007 reactions."""

from __future__ import annotations

import pytest

from feeddrive_ros.core import cia402 as c4
from feeddrive_ros.core.cia402 import HeartbeatConsumer, State


def test_consumer_entry_round_trip():
    assert c4.consumer_entry(127, 0.5) == 0x007F01F4
    assert c4.decode_consumer_entry(0x007F01F4) == (127, 0.5)
    with pytest.raises(ValueError, match='0x1016 entry'):
        c4.consumer_entry(128, 0.5)
    with pytest.raises(ValueError, match='0x1016 entry'):
        c4.consumer_entry(1, 70.0)


def test_consumer_starts_with_the_first_heartbeat_and_expires_once():
    hc = HeartbeatConsumer()
    hc.configure(1, c4.consumer_entry(127, 0.3))
    assert hc.expired(1000.0) == []                  # nothing heard yet: not monitoring
    hc.heard(5, 10.0)                                # another producer: ignored
    hc.heard(127, 10.0)
    assert hc.expired(10.299) == []                  # within the consumer time
    assert hc.expired(10.301) == [(127, 10.0)]
    assert hc.expired(20.0) == []                    # reported once
    hc.heard(127, 30.0)                              # back: armed again
    assert hc.expired(30.2) == [] and hc.expired(30.31) == [(127, 30.0)]


def test_consumer_entry_zero_disables_and_clear_forgets():
    hc = HeartbeatConsumer()
    hc.configure(1, c4.consumer_entry(127, 0.3))
    hc.heard(127, 0.0)
    hc.configure(1, 0)
    assert hc.nodes == set() and hc.expired(100.0) == []
    hc.configure(1, c4.consumer_entry(127, 0.3))
    hc.heard(127, 0.0)
    hc.clear()
    assert hc.expired(100.0) == []


@pytest.mark.parametrize('option, before, after', [
    (3, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE),
    (3, State.SWITCHED_ON, State.SWITCH_ON_DISABLED),
    (2, State.OPERATION_ENABLED, State.SWITCH_ON_DISABLED),
    (1, State.OPERATION_ENABLED, State.FAULT_REACTION_ACTIVE),
    (0, State.OPERATION_ENABLED, State.OPERATION_ENABLED),
    (3, State.SWITCH_ON_DISABLED, State.SWITCH_ON_DISABLED),
])
def test_abort_connection_reactions(option, before, after):
    assert c4.abort_connection(before, option) is after
