"""Small helpers shared by the node tests (real DDS, localhost only)."""

from __future__ import annotations

import time

from rclpy.executors import SingleThreadedExecutor


def spin_until(executor: SingleThreadedExecutor, predicate, timeout: float = 10.0,
               step: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` [s] passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return bool(predicate())


def spin_for(executor: SingleThreadedExecutor, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)


def diag_values(msg, prefix: str) -> dict | None:
    """Key/values of the first status in a DiagnosticArray whose name starts with prefix
    (the status names start with the node's fully qualified name: '/controller: ...')."""
    for s in msg.status:
        if s.name.startswith(prefix) or s.name.lstrip('/').startswith(prefix):
            return {'level': s.level[0], 'message': s.message,
                    **{kv.key: kv.value for kv in s.values}}
    return None
