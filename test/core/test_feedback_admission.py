"""FeedbackAdmission: the bound on how far ahead a joint_states stamp may be."""

from __future__ import annotations

from feeddrive_ros.core.safety import FeedbackAdmission

MS = 1_000_000


def test_wall_clock_bound_is_the_feedback_timeout_ahead_of_the_node_clock():
    a = FeedbackAdmission(period_ns=5 * MS, limit_periods=10, lockstep=False)
    now = 1_800_000_000 * 1000 * MS
    assert a.bound_ns == 50 * MS
    assert a.refuse(now + 50 * MS, None, now) is None
    assert a.refuse(now - 10_000 * MS, now, now) is None           # old samples: not this check
    why = a.refuse(now + 50 * MS + 1, now - 5 * MS, now)            # the last stamp is ignored
    assert why is not None and 'ahead of the node clock' in why and '50 ms' in why
    assert 'joint_states.header.stamp' in why


def test_lockstep_bound_is_relative_to_the_expected_next_sample():
    a = FeedbackAdmission(period_ns=5 * MS, limit_periods=4, lockstep=True)
    last = 1000 * MS
    # the sim clock plays no part once a sample was answered (it may lag or lead)
    assert a.refuse(last + 5 * MS + 20 * MS, last, 0) is None
    assert a.refuse(last + 5 * MS + 20 * MS, last, 10**18) is None
    why = a.refuse(last + 5 * MS + 20 * MS + 1, last, last + 10**12)
    assert why is not None and 'expected next sample' in why and '(1.005000000 s' in why
    bogus = 10**6 * 10**9
    assert a.refuse(bogus, last, last) is not None


def test_lockstep_first_sample_against_the_sim_clock_when_there_is_one():
    a = FeedbackAdmission(period_ns=5 * MS, limit_periods=4, lockstep=True)
    assert a.refuse(10**15, None, 0) is None          # no /clock yet: nothing to compare with
    assert a.refuse(10**15, None, None) is None
    assert a.refuse(20 * MS, None, 1) is None
    why = a.refuse(10**15, None, 2000 * MS)
    assert why is not None and 'node clock (sim time)' in why
