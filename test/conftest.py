"""Test-wide set-up: DDS stays on this machine, each test run in domains of its own.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` keeps discovery on 127.0.0.1. Domain
ids 120-219 are handed out from a per-process offset, one new id per test that
asks for ``domain_id``, so parallel runs and consecutive tests do not meet.
"""

from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# FEEDDRIVE_TEST_DOMAIN_BASE (0-99) pins the offset, so several suites run side by side
# on one machine (each with its own base) never share a domain.
_BASE = int(os.environ.get('FEEDDRIVE_TEST_DOMAIN_BASE', os.getpid())) % 100
_IDS = (120 + (_BASE + k) % 100 for k in itertools.count())
os.environ['ROS_DOMAIN_ID'] = str(next(_IDS))

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


@pytest.fixture
def domain_id() -> int:
    """A ROS domain id no other test of this run uses."""
    return next(_IDS)


@pytest.fixture
def ros_context(domain_id):
    """A fresh rclpy context in its own domain (torn down after the test)."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def node_env(domain_id) -> dict:
    """Environment for node subprocesses of this test."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    return env


@pytest.fixture
def first_undisturbed():
    """``first_undisturbed(attempt, disturbance, tries=3)``: run ``attempt()`` up to
    ``tries`` times and return the first result in which ``disturbance(result)`` finds
    nothing (it returns a reason, or a false value); else skip the test with the reasons.

    For checks that a pause of this VM can spoil: ``disturbance`` judges a timing figure
    of the run (how late a loop was), never the result the test then asserts on.
    """
    def run(attempt, disturbance, tries: int = 3):
        reasons = []
        for _ in range(tries):
            result = attempt()
            why = disturbance(result)
            if not why:
                return result
            reasons.append(why)
        pytest.skip(f'the machine disturbed each of {tries} runs: {reasons}')
    return run
