"""``mode:=lockstep``: the simulated plant owns time.

It publishes ``/clock`` and ``joint_states`` for t_k = k T, waits for the command stamped
t_k, applies it for one period and moves to t_{k+1}. Nothing depends on the wall clock,
so the same seed gives bit-identical ``joint_states``. A command with another stamp is
ignored; a sample without an answer for ``lockstep_resend`` seconds is sent again.
"""

from __future__ import annotations

import time

from .config import LockstepConfig
from .simulated import SimulatedBackend


class LockstepBackend(SimulatedBackend):
    """Steps once per command answering the current sample (from the data path's thread)."""

    owns_time = True

    def __init__(self, config: LockstepConfig, io) -> None:
        super().__init__(config, io)
        self.resend_timer = None
        self.first_timer = None
        self.last_publish = time.monotonic()      # for the re-send timer
        self._reset_clock()

    def _reset_clock(self) -> None:
        self.clock_every = self.config.clock_every
        self.next_clock_step = 0
        self.last_publish_step = -1
        self.ready = False                      # wait_for_subscribers met (latched)

    def activate(self) -> None:
        self._reset()
        self._reset_clock()
        self.resend_timer = self.io.create_timer(self.config.resend, self._resend)
        with self.step_lock:
            self._publish()                     # sample 0 (or the one the last run ended at)
            if not self.io.subscribers_ready():
                # checked every 20 ms, and the sample sent again once they are matched:
                # the loop does not wait for the next re-send to close
                self.first_timer = self.io.create_timer(0.02, self._resend_when_ready)

    def deactivate(self) -> None:
        if self.resend_timer is not None:
            self.io.destroy_timer(self.resend_timer)
            self.resend_timer = None
        self._stop_first_timer()

    def _stop_first_timer(self) -> None:
        if self.first_timer is not None:
            self.io.destroy_timer(self.first_timer)
            self.first_timer = None

    def _resend_when_ready(self) -> None:
        with self.step_lock:                    # (cancelled here, destroyed at deactivate)
            if self.plant is None or self.done or self.first_step_wall is not None:
                self.first_timer.cancel()
            elif self.io.subscribers_ready():
                self.first_timer.cancel()
                self._publish()

    def reconfigure(self, config: LockstepConfig) -> None:
        super().reconfigure(config)
        self.clock_every = config.clock_every

    def _publish(self) -> None:
        # joint_states first (t0 = 0): the controller's data path starts on it while
        # /clock (which only the executors of use_sim_time nodes read) is still delivered
        steps, ns = self._publish_state()
        if steps == 0 or steps >= self.next_clock_step or self.last_publish_step == steps:
            # every clock_period (and a re-sent sample's time again)
            self.io.publish_clock(ns)
            self.next_clock_step = steps + self.clock_every
        self.last_publish_step = steps
        self.last_publish = time.monotonic()

    def command(self, stamp_ns: int, force: tuple) -> None:
        with self.step_lock:
            plant = self.plant
            if plant is None:
                return
            if stamp_ns != self.t0_ns + plant.steps * self.period_ns:
                return                          # an answer to another sample: not ours
            conflict = self.io.conflict()
            if conflict:                        # two tables on our topics: no step
                self.io.drops.drop('several_publishers', conflict)
                return
            if self.done:
                return
            if not self.ready:
                if not self.io.subscribers_ready():
                    return                      # the sample is re-sent until they are there
                self.ready = True
            if self.first_step_wall is None:
                self.first_step_wall = time.monotonic()
            (plant.step_scalar if plant.scalar_capable else plant.step)(force)
            self._publish()
            if self._finished():
                self._finish()

    def _resend(self) -> None:
        with self.step_lock:
            if self.plant is not None and not self.done and \
                    time.monotonic() - self.last_publish > self.config.resend:
                self._publish()
