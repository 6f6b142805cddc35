"""Time for the CANopen drive path: the wall clock, or a clock and a bus a test steps.

Every part of the drive path (the master :class:`~feeddrive_ros.drives.master.Cia402Backend`,
its SYNC producer, its heartbeat, the simulated drives' heartbeat and heartbeat consumers)
takes a :class:`Clock`:

:class:`WallClock`
    ``time.monotonic`` / ``time.sleep`` / ``time.time``: real time, with the threads and
    producers of :mod:`~feeddrive_ros.drives.sync_producer` (what the ``plant`` node runs).
:class:`SteppedClock`
    Time that moves only when the caller advances it (:meth:`SteppedClock.sleep`), in
    integer nanoseconds, running the periodic jobs (SYNC, heartbeats, consumer checks) at
    their absolute deadlines in deadline order. Nothing else runs meanwhile.

:class:`SteppedBus` is a CAN medium on a stepped clock: every ``canopen.Network`` made by
:meth:`SteppedBus.network` is connected to it through a python-can bus (real
``can.Message`` frames, encoded and decoded by python-canopen as on any bus). A frame sent
is delivered to every other network at once, in the order frames were sent (a frame sent
while one is being delivered is delivered after it), timestamped with the clock: a
lossless bus with no latency, so a SDO request is answered before ``send`` returns and a
SYNC's TPDOs are in before the SYNC job ends. :meth:`SteppedBus.hold` keeps the frames to
one network back (a receiver that is blocked) until :meth:`SteppedBus.release`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from typing import Callable, Protocol

import can
import canopen

log = logging.getLogger(__name__)


class Clock(Protocol):
    """What the drive path asks of time."""

    #: True: time moves only in :meth:`sleep`, and :meth:`every` schedules jobs
    stepped: bool

    def now(self) -> float:
        """Monotonic time [s]."""

    def sleep(self, dt: float) -> None:
        """Let ``dt`` seconds pass."""

    def bus_time(self) -> float:
        """The time bus frames are stamped with [s] (python-can: ``time.time``)."""

    def time_ns(self) -> int:
        """Stamp time [ns] (the epoch of the feedback stamps)."""


class WallClock:
    """Real time."""

    stepped = False

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        time.sleep(max(0.0, dt))

    def bus_time(self) -> float:
        return time.time()

    def time_ns(self) -> int:
        return time.time_ns()


WALL = WallClock()


class Job:
    """A periodic job of a :class:`SteppedClock` (see :meth:`SteppedClock.every`)."""

    def __init__(self, clock: 'SteppedClock', period_ns: int, due_ns: int,
                 fn: Callable[[float], None], catch_up: bool, name: str, seq: int) -> None:
        self.clock, self.period_ns, self.due_ns = clock, period_ns, due_ns
        self.fn, self.catch_up, self.name, self.seq = fn, catch_up, name, seq
        self.runs = 0
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True
        if self in self.clock.jobs:
            self.clock.jobs.remove(self)

    def __repr__(self) -> str:
        return f'Job({self.name!r}, period {self.period_ns} ns, due {self.due_ns} ns)'


class SteppedClock:
    """Time that the caller advances; jobs at absolute deadlines.

    ``start`` [s] is the time at construction. :meth:`sleep` runs every job
    due up to the new time, earliest deadline first (equal deadlines: the job scheduled
    first), with :meth:`now` at the job's deadline, or later when the job is overdue after
    a :meth:`stall`. A job runs from inside ``sleep`` only, never from another thread.
    """

    stepped = True

    def __init__(self, start: float = 100.0) -> None:
        self.ns = int(round(start * 1e9))
        self.jobs: list[Job] = []
        self._seq = 0
        self._in_job: Job | None = None

    def now(self) -> float:
        return self.ns * 1e-9

    def bus_time(self) -> float:
        return self.ns * 1e-9

    def time_ns(self) -> int:
        return self.ns

    def every(self, period: float, fn: Callable[[float], None], first: float | None = None,
              catch_up: bool = True, name: str = '') -> Job:
        """Run ``fn(deadline)`` at ``first`` (default: one period from now) and every
        ``period`` [s] after. ``catch_up``: each deadline gets its run, in order, however
        late (as the SYNC loop); False: overdue deadlines are skipped to the next one ahead
        (as a heartbeat timer)."""
        period_ns = int(round(period * 1e9))
        if period_ns <= 0:
            raise ValueError(f'period must be > 0 s, not {period!r}')
        due = self.ns + period_ns if first is None else int(round(first * 1e9))
        self._seq += 1
        job = Job(self, period_ns, due, fn, catch_up, name, self._seq)
        self.jobs.append(job)
        return job

    def _next(self, until_ns: int) -> Job | None:
        due = [j for j in self.jobs if j.due_ns <= until_ns]
        return min(due, key=lambda j: (j.due_ns, j.seq)) if due else None

    def sleep(self, dt: float) -> None:
        """Advance by ``dt`` [s] (>= 0), running the jobs due meanwhile."""
        if self._in_job is not None:
            raise RuntimeError(f'SteppedClock.sleep({dt!r}) from inside job '
                               f'{self._in_job.name!r}: a job must not wait')
        target = self.ns + max(0, int(round(dt * 1e9)))
        while True:
            job = self._next(target)
            if job is None:
                break
            self.ns = max(self.ns, job.due_ns)
            deadline = job.due_ns
            if job.catch_up:
                job.due_ns += job.period_ns
            else:
                behind = (self.ns - job.due_ns) // job.period_ns + 1
                job.due_ns += behind * job.period_ns
            job.runs += 1
            self._in_job = job
            try:
                job.fn(deadline * 1e-9)
            finally:
                self._in_job = None
        self.ns = target

    def stall(self, dt: float) -> None:
        """``dt`` [s] pass with no job running (the process frozen, as a machine pause): the
        jobs due meanwhile run, late, at the next :meth:`sleep`."""
        self.ns += max(0, int(round(dt * 1e9)))


class _Task:
    """A periodic frame on a :class:`SteppedBus` (python-can's ``send_periodic`` task)."""

    def __init__(self, port: '_Port', msg: can.Message, period: float) -> None:
        self.port, self.msg = port, msg
        port.hub.deliver(port, msg)                   # the first at once, as python-can's
        self.job = port.hub.clock.every(period, lambda _: port.hub.deliver(port, self.msg),
                                        catch_up=False, name=f'0x{msg.arbitration_id:X}')

    def modify_data(self, msg: can.Message) -> None:
        self.msg = msg

    def stop(self, remove_task: bool = True) -> None:
        self.job.cancel()


class _Port(can.BusABC):
    """One network's connection to a :class:`SteppedBus`."""

    def __init__(self, hub: 'SteppedBus', name: str) -> None:
        self.hub = hub
        self.channel_info = f'Stepped bus {name}'
        self.network: canopen.Network | None = None
        self.backlog: deque = deque()
        self.tasks: list[_Task] = []
        super().__init__(channel=name)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._is_shutdown:
            raise can.CanOperationError('the stepped bus port is shut down')
        self.hub.deliver(self, msg)

    def _recv_internal(self, timeout):
        return None, False

    def send_periodic(self, msgs, period, duration=None, store_task=True, **kwargs):
        msg = msgs[0] if isinstance(msgs, (list, tuple)) else msgs
        task = _Task(self, msg, period)
        self.tasks.append(task)
        return task

    def shutdown(self) -> None:
        for task in self.tasks:
            task.stop()
        self.tasks = []
        if self in self.hub.ports:
            self.hub.ports.remove(self)
        super().shutdown()


class SteppedBus:
    """A lossless CAN medium without latency on a :class:`SteppedClock` (module docstring).

    ``errors`` collects what a receiver's callback raised (python-canopen logs and drops
    those on a real bus; a test asserts the list is empty)."""

    def __init__(self, clock: SteppedClock, name: str = 'stepped') -> None:
        self.clock = clock
        self.name = name
        self.ports: list[_Port] = []
        self.held: set[int] = set()
        self.errors: list[str] = []
        self.frames = 0
        self._queue: deque = deque()
        self._delivering = False

    def network(self) -> canopen.Network:
        """A connected ``canopen.Network`` on this bus."""
        port = _Port(self, f'{self.name}#{len(self.ports)}')
        net = canopen.Network(port)
        # delivery runs inside the sender's send (a receiver may answer from its
        # callback, through the same network): its send lock must be re-entrant
        net.send_lock = threading.RLock()
        port.network = net
        self.ports.append(port)
        return net

    def _port(self, net: canopen.Network) -> _Port:
        if not isinstance(net.bus, _Port) or net.bus.hub is not self:
            raise ValueError('not a network of this stepped bus')
        return net.bus

    def hold(self, net: canopen.Network) -> None:
        """Keep the frames to ``net`` back (its receiver blocked) until :meth:`release`."""
        self.held.add(id(self._port(net)))

    def release(self, net: canopen.Network) -> None:
        """Deliver the frames held for ``net``, in order, now."""
        port = self._port(net)
        self.held.discard(id(port))
        while port.backlog:
            self._queue.append((port, port.backlog.popleft()))
        self._drain()

    def deliver(self, src: _Port, msg: can.Message) -> None:
        """Send ``msg`` from ``src``: stamped now, delivered to every other port."""
        msg = can.Message(arbitration_id=msg.arbitration_id, data=bytes(msg.data),
                          is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                          timestamp=self.clock.bus_time())
        self.frames += 1
        for port in list(self.ports):
            if port is not src:
                self._queue.append((port, msg))
        self._drain()

    def _drain(self) -> None:
        if self._delivering:
            return                          # the outer delivery takes it, in order
        self._delivering = True
        try:
            while self._queue:
                port, msg = self._queue.popleft()
                if port not in self.ports or port.network is None:
                    continue
                if id(port) in self.held:
                    port.backlog.append(msg)
                    continue
                if msg.is_error_frame or msg.is_remote_frame:
                    continue
                try:
                    port.network.notify(msg.arbitration_id, msg.data, msg.timestamp)
                except Exception as exc:  # noqa: BLE001 - as python-canopen's listener
                    log.exception('stepped bus: callback for 0x%X failed', msg.arbitration_id)
                    self.errors.append(f'0x{msg.arbitration_id:X}: {type(exc).__name__}: {exc}')
        finally:
            self._delivering = False
