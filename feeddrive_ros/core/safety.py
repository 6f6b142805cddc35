"""Drive-side safety supervision, per SYNC cycle: pure logic, no bus.

The CANopen backend feeds it what it saw in each cycle; it answers with the first
fault, which stays latched until :meth:`SafetyMonitor.reset`. Every check is counted
in cycles, so detection latencies can be stated (and tested) exactly:

==================  ==============================================  =====================
fault               condition                                       detected after
==================  ==============================================  =====================
``pdo_timeout``     a drive's TPDOs missing after a SYNC             ``pdo_timeout_cycles``
                                                                    consecutive SYNCs
``sync_lost``       a SYNC went out more than ``stall_timeout``      the cycle it resumes
                    late (a stalled master)
``heartbeat_lost``  no heartbeat for ``heartbeat_timeout`` [s]      ceil(timeout / T) + 1
``drive_fault``     statusword reports FAULT / FAULT REACTION       the same cycle
``following_error`` abs(reference - position) > the axis's limit    the same cycle
``command_stale``   the newest command answers a sample older       ``command_timeout_periods``
                    than ``command_timeout_periods`` periods        + 1
``bus_error``       a frame could not be sent (reported by the      the cycle it happens
                    backend through :meth:`SafetyMonitor.trip`)
==================  ==============================================  =====================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from .errors import ConfigError

FAULTS = ('pdo_timeout', 'sync_lost', 'bus_error', 'heartbeat_lost', 'drive_fault', 'following_error', 'command_stale')


@dataclass(frozen=True)
class SafetyLimits:
    """Limits of the supervision.

    Attributes
    ----------
    period : float
        SYNC period T [s].
    pdo_timeout_cycles : int
        Consecutive SYNC cycles without a drive's TPDOs before ``pdo_timeout`` (>= 1).
    heartbeat_timeout : float
        [s] without a heartbeat before ``heartbeat_lost`` (> 0).
    command_timeout_periods : int
        The newest command may answer a sample at most this many periods old (>= 1).
    following_error_limit : sequence of float
        Per axis [m] (> 0).
    stall_timeout : float
        A SYNC this late [s] means the master stalled (> 0).
    """

    period: float
    pdo_timeout_cycles: int = 3
    heartbeat_timeout: float = 0.1
    command_timeout_periods: int = 10
    following_error_limit: Sequence[float] = ()
    stall_timeout: float = 0.5

    def validate(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0):
            raise ConfigError('rate', 'must give a period > 0 s', self.period)
        if isinstance(self.pdo_timeout_cycles, bool) or not isinstance(
                self.pdo_timeout_cycles, int) or self.pdo_timeout_cycles < 1:
            raise ConfigError('can.pdo_timeout_cycles', 'must be an integer >= 1',
                              self.pdo_timeout_cycles)
        if not (math.isfinite(self.heartbeat_timeout) and self.heartbeat_timeout > 0):
            raise ConfigError('can.heartbeat_timeout', 'must be > 0 s', self.heartbeat_timeout)
        if self.command_timeout_periods < 1:
            raise ConfigError('command_timeout_periods', 'must be >= 1',
                              self.command_timeout_periods)
        if not (math.isfinite(self.stall_timeout) and self.stall_timeout > 0):
            raise ConfigError('can.stall_timeout', 'must be > 0 s', self.stall_timeout)
        for i, v in enumerate(self.following_error_limit):
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f'following_error_limit[{i}]', 'must be > 0 m', v)


@dataclass(frozen=True)
class Fault:
    """A latched fault: its kind (one of :data:`FAULTS`), the drive or axis, a text and
    the cycle it was detected in."""

    kind: str
    where: str
    detail: str
    cycle: int

    def __str__(self) -> str:
        return f'{self.kind} ({self.where}) at cycle {self.cycle}: {self.detail}'


class SafetyMonitor:
    """Latching supervisor of ``n`` drives.

    Parameters
    ----------
    names : sequence of str
        One label per drive/axis, used in fault texts (e.g. ``x (node 1)``).
    limits : SafetyLimits
    """

    def __init__(self, names: Sequence[str], limits: SafetyLimits) -> None:
        limits.validate()
        if limits.following_error_limit and len(limits.following_error_limit) != len(names):
            raise ConfigError('following_error_limit', f'needs {len(names)} entries',
                              list(limits.following_error_limit))
        self.names = list(names)
        self.limits = limits
        self.missed = [0] * len(names)
        self.fault: Fault | None = None
        self.counts = {k: 0 for k in FAULTS}

    def reset(self) -> None:
        """Clear the latch (the caller re-enables the drives)."""
        self.fault = None
        self.missed = [0] * len(self.names)

    def trip(self, kind: str, i: int, detail: str, cycle: int) -> Fault:
        """Latch ``kind`` for drive ``i`` (-1: all) unless a fault is latched already;
        returns the latched fault."""
        if kind not in FAULTS:
            raise ValueError(f'fault kind must be one of {FAULTS}, not {kind!r}')
        return self._trip(kind, i, detail, cycle)

    def _trip(self, kind: str, i: int, detail: str, cycle: int) -> Fault:
        if self.fault is None:
            self.fault = Fault(kind, self.names[i] if i >= 0 else 'all', detail, cycle)
            self.counts[kind] += 1
        return self.fault

    def before_sync(self, cycle: int, received: Sequence[bool], heartbeat_age: Sequence[float],
                    command_age_periods: float | None, late: float = 0.0
                    ) -> Fault | None:
        """Checks at SYNC ``cycle``, before it is sent.

        Parameters
        ----------
        received : sequence of bool
            Per drive: were its TPDOs of the previous cycle all received?
        heartbeat_age : sequence of float
            Per drive: seconds since its last heartbeat (inf: never).
        command_age_periods : float or None
            Age of the newest command's stamp at this cycle, in periods (None: no command
            yet; the check is armed by the first command).
        late : float
            How late this SYNC goes out [s].
        """
        lim = self.limits
        if late > lim.stall_timeout:
            self._trip('sync_lost', -1, f'SYNC {late * 1e3:.1f} ms late (limit '
                       f'{lim.stall_timeout * 1e3:g} ms): the master stalled', cycle)
        for i, ok in enumerate(received):
            self.missed[i] = 0 if ok else self.missed[i] + 1
            if self.missed[i] >= lim.pdo_timeout_cycles:
                self._trip('pdo_timeout', i, f'no TPDO for {self.missed[i]} SYNC cycles',
                           cycle)
        for i, age in enumerate(heartbeat_age):
            if age > lim.heartbeat_timeout:
                self._trip('heartbeat_lost', i, f'no heartbeat for {age:.3f} s (limit '
                           f'{lim.heartbeat_timeout:g} s)', cycle)
        if command_age_periods is not None and command_age_periods > lim.command_timeout_periods:
            self._trip('command_stale', -1, f'newest joint_commands answers a sample '
                       f'{command_age_periods:.1f} periods old (limit '
                       f'{lim.command_timeout_periods})', cycle)
        return self.fault

    def on_feedback(self, cycle: int, faulted: Sequence[bool],
                    following_error: Sequence[float] | None) -> Fault | None:
        """Checks of the cycle's feedback: ``faulted`` per drive (statusword FAULT or FAULT
        REACTION ACTIVE), ``following_error`` per axis [m] (None: no reference)."""
        for i, f in enumerate(faulted):
            if f:
                self._trip('drive_fault', i, 'statusword reports fault', cycle)
        if following_error is not None and self.limits.following_error_limit:
            for i, (e, lim) in enumerate(zip(following_error, self.limits.following_error_limit)):
                if abs(e) > lim:
                    self._trip('following_error', i, f'|reference - position| = '
                               f'{abs(e) * 1e3:.4g} mm > {lim * 1e3:.4g} mm', cycle)
        return self.fault


# --- feedback admission (controller side) ---------------------------------------------

@dataclass(frozen=True)
class FeedbackAdmission:
    """Which ``joint_states`` stamps a controller may take: the bound on a stamp's lead.

    A sample is refused when its stamp lies more than ``limit_periods`` periods ahead
    of what the controller can vouch for:

    * wall clock: the node's clock. Plant and controller stamp with the same (or an
      NTP/PTP-disciplined) system clock, and a sample is measured before it is sent, so
      a real stamp is never ahead of the receiver's clock by more than the clock offset
      (micro- to milliseconds);
    * lockstep (sim time): the expected next sample, the last answered stamp + one
      period. A lockstep plant moves one period per answered command, so the next real
      stamp is that one or a re-send of the last. Before the first answered sample the
      node's sim clock is the reference (when it has one).

    ``limit_periods`` is the controller's ``feedback_timeout_periods``: the same margin,
    ahead, that a sample is given behind before the feedback counts as stale (10 x 5 ms
    = 50 ms by default). A stamp of 1e6 s can therefore never become the reference for
    later stamps (which every real sample would then fail as non-increasing).
    """

    period_ns: int
    limit_periods: int
    lockstep: bool

    @property
    def bound_ns(self) -> int:
        return self.limit_periods * self.period_ns

    def refuse(self, stamp_ns: int, last_ns: int | None, now_ns: int | None) -> str | None:
        """Why a sample stamped ``stamp_ns`` is refused (None: it may be taken).

        ``last_ns``: the last answered sample's stamp (None: none yet); ``now_ns``: the
        node's clock (None or <= 0: not known, e.g. sim time before the first /clock).
        """
        if self.lockstep and last_ns is not None:
            ref, what = last_ns + self.period_ns, 'the expected next sample'
        elif now_ns is not None and now_ns > 0:
            ref, what = now_ns, 'the node clock' + (' (sim time)' if self.lockstep else '')
        else:
            return None
        lead = stamp_ns - ref
        if lead <= self.bound_ns:
            return None
        return (f'joint_states.header.stamp {stamp_ns * 1e-9:.9f} s is {lead * 1e-9:.6g} s '
                f'ahead of {what} ({ref * 1e-9:.9f} s; limit {self.limit_periods} periods = '
                f'{self.bound_ns * 1e-6:g} ms)')
