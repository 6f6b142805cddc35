"""``plant`` node: the XY table, here as the built-in simulation backend.

Publishes ``joint_states`` (encoder position [m], numerical velocity [m/s],
effort = force applied over the period that ended at the stamp [N]) and takes
``joint_commands`` (effort = force [N], held for one period).

Modes
-----
``lockstep``
    The plant owns time: it publishes ``/clock`` and ``joint_states`` for t_k,
    waits for the command stamped t_k, applies it for one period and moves to
    t_{k+1}. Nothing depends on the wall clock, so the same seed gives
    bit-identical ``joint_states``. A command with another stamp is ignored; if
    no command arrives for ``lockstep_resend`` seconds the sample is re-sent.
    With ``wait_for_subscribers`` = N the first step waits until N subscribers
    of ``joint_states`` are matched (a recorder or monitor then sees t = 0); in
    wall-clock mode time starts when they are.
``wallclock``
    A timer at ``rate`` Hz applies the newest command; a command older than
    ``command_timeout_periods`` periods is replaced by zero force (counted,
    diagnostics ERROR). Stamps are the start time + k T, and a late tick advances
    the physics by every period that passed (counted as ``overruns``), so the
    stamps never run ahead of the simulated motion.
"""

from __future__ import annotations

import time

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from ..core.errors import ConfigError
from ..core.friction import MODELS, FrictionMap
from ..core.plant import PlantConfig, SimulatedPlant
from ._common import (DIAG_QOS, ERROR, OK, STATE_QOS, WARN, AxisParameters, DropCounter,
                      FeeddriveNode, LoopStats, axis_order, check_values, descriptor, run_node,
                      status, validating)
from ._msgs import joint_state

MODES = ('lockstep', 'wallclock')
#: sim.* parameters that may change while running (the others are read-only).
LIVE_SIM = ('encoder_resolution', 'bristle_stiffness', 'bristle_damping', 'ripple_amplitude',
            'ripple_period', 'force_noise_std', 'mass_scale', 'max_force')
SIM_HELP = {
    'substeps': ('integration sub-steps per period', 1, 10000),
    'encoder_resolution': ('encoder quantum [m] (0.025 um in the paper)', 0.0, 1.0),
    'bristle_stiffness': ('LuGre sigma0 [N/m]; 0 = Karnopp stick-slip', 0.0, 1e12),
    'bristle_damping': ('LuGre sigma1 [N s/m]', 0.0, 1e9),
    'ripple_amplitude': ('position-dependent force ripple [N]', 0.0, 1e6),
    'ripple_period': ('ripple spatial period (screw lead) [m]', 1e-9, 10.0),
    'force_noise_std': ('white force noise, std [N]', 0.0, 1e6),
    'mass_scale': ('true mass / nominal mass', 1e-3, 1e3),
    'max_force': ('drive force limit [N]', 1e-6, 1e9),
    'seed': ('random seed of the force noise', 0, 2**31 - 1),
}


class PlantNode(FeeddriveNode):
    """Thin ROS wrapper around :class:`~feeddrive_ros.core.plant.SimulatedPlant`."""

    def __init__(self, params_files=(), **kwargs) -> None:
        super().__init__('plant', **kwargs)
        d = descriptor
        self.declare_parameter('axes', ['x', 'y'], d('axis names', read_only=True))
        self.axes = list(self.get_parameter('axes').value)
        self.declare_parameter('backend', 'sim', d('plant backend: sim', read_only=True))
        self.declare_parameter('mode', 'lockstep', d('lockstep | wallclock', read_only=True))
        self.declare_parameter('rate', 200.0, d('sample rate [Hz] (period = 1/rate)', 1.0, 1e5,
                                                read_only=True))
        self.declare_parameter('initial_position', [0.0] * len(self.axes),
                               d('start position per axis [m]', read_only=True))
        self.declare_parameter('duration', 0.0, d('stop after this simulated time [s]; 0 = never',
                                                  0.0, 1e9))
        self.declare_parameter('exit_when_done', False, d('exit 0 once duration is reached'))
        self.declare_parameter('truth_model', 'gaussian', d(
            'base friction curve of the simulated axes: none | conventional | gaussian'))
        self.declare_parameter('command_timeout_periods', 10, d(
            'wallclock: commands older than this many periods are replaced by zero', 1, 100000,
            integer=True))
        self.declare_parameter('lockstep_resend', 0.5, d(
            'lockstep: re-send the sample after this long without a command [s]', 0.01, 60.0))
        self.declare_parameter('wait_for_subscribers', 0, d(
            'do not start before joint_states has this many subscribers (e.g. controller + '
            'recorder), so that none misses the start', 0, 1000, integer=True,
            read_only=True))
        self.declare_parameter('diagnostics_period', 1.0, d('diagnostics period [s]', 0.01, 60.0))
        defaults = PlantConfig()
        for name, (text, lo, hi) in SIM_HELP.items():
            value = getattr(defaults, name)
            self.declare_parameter(f'sim.{name}', value, d(
                text, lo, hi, integer=isinstance(value, int),
                read_only=name not in LIVE_SIM))
        self.axis_params = AxisParameters(self, self.axes, params_files)

        if self._p('backend') != 'sim':
            raise ConfigError('backend', 'must be sim (the only backend so far)',
                              self._p('backend'))
        self.mode = self._p('mode')
        if self.mode not in MODES:
            raise ConfigError('mode', 'must be lockstep or wallclock', self.mode)
        x0 = list(self._p('initial_position'))
        if len(x0) != len(self.axes) or not np.all(np.isfinite(x0)):
            raise ConfigError('initial_position', f'must have {len(self.axes)} finite entries', x0)
        self.period_ns = int(round(1e9 / self._p('rate')))
        mass, truth, cfg = self._build({})
        self.plant = SimulatedPlant(mass, truth, cfg, initial_position=x0)
        self.add_on_set_parameters_callback(validating(self._build))
        self.add_post_set_parameters_callback(self._apply)

        self.drops = DropCounter(self)
        self.exit_code = 0
        self.done = False
        self.first_step_wall: float | None = None
        self.subscribers_ready = False
        self.command = np.zeros(len(self.axes))
        self.command_rx: float | None = None
        self.timeouts = 0
        self.overruns = 0
        self.in_timeout = False
        self.loop = LoopStats()
        # lockstep time starts at 0; wall-clock stamps start at the node's start time
        self.t0_ns = 0 if self.mode == 'lockstep' else self.get_clock().now().nanoseconds
        self.mono_t0 = time.monotonic()
        self.last_publish = time.monotonic()

        self.pub_state = self.create_publisher(JointState, 'joint_states', STATE_QOS)
        self.pub_clock = (self.create_publisher(ClockMsg, '/clock', STATE_QOS)
                          if self.mode == 'lockstep' else None)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', DIAG_QOS)
        self.create_subscription(JointState, 'joint_commands', self._on_command, STATE_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.mode == 'lockstep':
            self.create_timer(self._p('lockstep_resend'), self._resend, clock=steady)
        else:
            self.create_timer(self.period_ns * 1e-9, self._tick, clock=steady)
        self.create_timer(self._p('diagnostics_period'), self._diagnostics, clock=steady)
        self.get_logger().info(f'plant ready: mode={self.mode} rate={self._p("rate")} Hz '
                               f'seed={cfg.seed} truth={self._p("truth_model")}')
        if self.mode == 'lockstep':
            self._publish()

    # --- parameters -> core ---------------------------------------------------------
    def _build(self, changes: dict):
        model = self._p('truth_model', changes)
        if model not in MODELS:
            raise ConfigError('truth_model', f'must be one of {", ".join(MODELS)}', model)
        axes = self.axis_params.build({k: v for k, v in changes.items()
                                       if k.split('.')[0] in self.axes})
        truth = FrictionMap.for_axes(model, axes)
        cfg = PlantConfig(period=self.period_ns * 1e-9,
                          **{k: self._p(f'sim.{k}', changes) for k in SIM_HELP})
        cfg.validate()
        return [a.mass for a in axes], truth, cfg

    def _apply(self, params) -> None:
        mass, truth, cfg = self._build({})
        self.plant.reconfigure(mass, truth, cfg)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in params))

    @property
    def should_exit(self) -> bool:
        """True once ``duration`` is reached and ``exit_when_done`` is set (the tail is
        delivered by ``destroy_node``, which waits for the subscribers' acknowledgements)."""
        return self.done and self._p('exit_when_done')

    # --- loop -----------------------------------------------------------------------
    def _stamp(self) -> Time:
        """t_k = k T (lockstep) or start time + k T (wall clock): stamps and physics agree."""
        ns = self.t0_ns + self.plant.steps * self.period_ns
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def _publish(self) -> None:
        m = self.plant.measure()
        stamp = self._stamp()
        if self.pub_clock is not None:
            self.pub_clock.publish(ClockMsg(clock=stamp))
        msg = joint_state(0.0, self.axes, m.position, m.velocity, m.effort)
        msg.header.stamp = stamp
        self.pub_state.publish(msg)
        self.last_publish = time.monotonic()

    def _finished(self) -> bool:
        duration = self._p('duration')
        return duration > 0 and self.plant.steps * self.period_ns * 1e-9 >= duration - 1e-12

    def _on_command(self, msg: JointState) -> None:
        try:
            order = axis_order('joint_commands.name', msg.name, self.axes)
            effort = check_values('joint_commands', 'effort', msg.effort, len(msg.name))
        except ValueError as exc:
            self.drops.drop('invalid_joint_commands', str(exc))
            return
        force = np.array([effort[i] for i in order])
        if self.mode == 'wallclock':
            self.command, self.command_rx = force, time.monotonic()
            return
        expected = self._stamp()
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) != (expected.sec, expected.nanosec):
            return                              # an answer to another sample: not ours
        if self.done:
            return
        if not self._subscribers_ready():
            return                              # the sample is re-sent until they are there
        if self.first_step_wall is None:
            self.first_step_wall = time.monotonic()
        self.plant.step(force)
        self._publish()
        if self._finished():
            self._finish()

    def _finish(self) -> None:
        self.done = True
        wall = time.monotonic() - (self.first_step_wall or time.monotonic())
        speed = f', {self.plant.t / wall:.1f}x real time' if wall > 0 else ''
        self.get_logger().info(f'duration reached at t = {self.plant.t:.3f} s '
                               f'({self.plant.steps} steps in {wall:.2f} s wall{speed})')

    def _subscribers_ready(self) -> bool:
        """``wait_for_subscribers`` is met (latched once it is)."""
        if not self.subscribers_ready:
            need = self._p('wait_for_subscribers')
            self.subscribers_ready = self.pub_state.get_subscription_count() >= need
        return self.subscribers_ready

    def _resend(self) -> None:
        if not self.done and time.monotonic() - self.last_publish > self._p('lockstep_resend'):
            self._publish()

    def _tick(self) -> None:
        """Wall clock: advance the physics to the current time (one period per tick; after
        a late tick, every period that passed, with the held command), then publish."""
        if self.done:
            return
        now = time.monotonic()
        if not self.subscribers_ready:
            if not self._subscribers_ready():
                return
            self.mono_t0 = now                      # time starts now
            self.t0_ns = self.get_clock().now().nanoseconds
            self._publish()
            return
        due = int((now - self.mono_t0) / (self.period_ns * 1e-9))
        n = due - self.plant.steps
        if n <= 0:
            return
        self.overruns += n - 1
        timeout = self._p('command_timeout_periods') * self.period_ns * 1e-9
        fresh = self.command_rx is not None and now - self.command_rx <= timeout
        if not fresh and self.command_rx is not None:
            if not self.in_timeout:
                self.get_logger().error('joint_commands stale: applying zero force')
            self.in_timeout = True
            self.timeouts += 1
        else:
            self.in_timeout = False
        force = self.command if fresh else np.zeros(len(self.axes))
        for _ in range(min(n, 1000)):
            self.plant.step(force)
        self.loop.sample(now, time.monotonic() - now)
        self._publish()
        if self._finished():
            self._finish()

    def _diagnostics(self) -> None:
        if self.in_timeout:
            level, text = ERROR, 'joint_commands stale: zero force applied'
        elif self.drops.total:
            level, text = WARN, f'{self.drops.total} messages dropped'
        elif self.done:
            level, text = OK, 'duration reached'
        else:
            level, text = OK, 'running'
        values = [('mode', self.mode), ('t', f'{self.plant.t:.6f}'), ('steps', self.plant.steps),
                  ('command_timeouts', self.timeouts), ('overruns', self.overruns)]
        values += self.loop.values() + self.drops.values()
        self.pub_diag.publish(status(self, 'simulation', level, text, values))


def main(args=None) -> int:
    return run_node(PlantNode, 'plant', args)


if __name__ == '__main__':
    raise SystemExit(main())
