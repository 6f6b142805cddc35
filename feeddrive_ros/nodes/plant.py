"""``plant`` node: the XY table, simulated (``backend:=sim``) or CiA 402 servo drives over
CANopen (``backend:=cia402``). A managed (lifecycle) node.

Lifecycle
---------
``configure`` builds the simulation, or opens the CAN bus and configures the drives
(NMT, SDO, PDO mapping, CST mode, SYNC); ``activate`` starts the loop (simulation) or
enables operation (drives); ``deactivate`` stops it / switches the drives off (torque
off); ``cleanup`` releases the bus. With ``autostart`` (default) the node configures and
activates itself at start-up and exits non-zero if that fails; with ``autostart:=false``
a lifecycle manager (``ros2 lifecycle set /plant configure``) drives it. The service
``~/reset`` (std_srvs/Trigger) acknowledges a latched drive fault and re-enables.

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
    A loop thread at ``rate`` Hz on absolute deadlines
    (:class:`~feeddrive_ros.core.rtloop.DeadlineLoop`, ``SCHED_FIFO`` at
    ``thread_priority`` where allowed) applies the newest command; a command older
    than ``command_timeout_periods`` periods is replaced by zero force (counted,
    diagnostics ERROR). Stamps are the start time + k T, and a late tick advances
    the physics by every period that passed (counted as ``overruns``), so the
    stamps never run ahead of the simulated motion. The loop's period error,
    compute time and missed deadlines are in ``/diagnostics`` and in one line at
    shutdown; a rate it cannot hold is reported once with the measured rate.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ..core.errors import ConfigError
from ..core.friction import MODELS, FrictionMap
from ..core.plant import PlantConfig, SimulatedPlant
from ..core.rtloop import (DeadlineLoop, LoopSpec, LoopThread, quiet_gc, set_process_threads_fifo,
                           set_thread_fifo)
from ..core.trajectory import ReferenceBuffer
from ..io.joint_state_cdr import JointStateCodec, encode_clock
from ._common import (DIAG_QOS, ERROR, OK, REFERENCE_SUB_QOS, STATE_QOS, WARN,
                      AxisParameters, DropCounter, FeeddriveLifecycleNode, LoopEvents, LoopStats,
                      axis_order, check_publishers, check_values, descriptor, run_node,
                      status, validating)
from ._datapath import DataPath
from ._msgs import raw_to_reference

MODES = ('lockstep', 'wallclock')
BACKENDS = ('sim', 'cia402')
#: can.* parameters of the cia402 backend: (default, description, lo, hi)
CAN_HELP = {
    'interface': ('virtual', 'python-can interface: socketcan, pcan, kvaser, virtual, '
                  'udp_multicast (only in a private network namespace)...', None, None),
    'channel': ('feeddrive', 'python-can channel (can0, PCAN_USBBUS1, a virtual bus name...)',
                None, None),
    'bitrate': (1000000, 'CAN bitrate [bit/s]', 10000, 1000000),
    'eds': ('', 'EDS of the drives; empty = the shipped config/feeddrive_cia402.eds', None,
            None),
    'rpdo_transmission': (255, 'RPDO transmission type: 255 asynchronous (torque applied on '
                          'reception), 1 synchronous (applied at the next SYNC)', 1, 255),
    'heartbeat_period': (0.1, 'drive heartbeat producer time 0x1017 [s]', 0.001, 65.0),
    'heartbeat_timeout': (0.5, 'no heartbeat for this long [s]: fault heartbeat_lost',
                          0.001, 60.0),
    'pdo_timeout_cycles': (10, 'SYNC cycles without a drive\'s TPDOs: fault pdo_timeout', 1,
                           1000),
    'stall_timeout': (0.5, 'a SYNC this late [s] (a stalled process): fault sync_lost',
                      0.001, 60.0),
    'max_force': (500.0, 'drive force limit [N], written as max torque 0x6072', 1e-3, 1e6),
    'sdo_timeout': (0.3, 'SDO answer timeout [s]', 0.01, 10.0),
    'boot_timeout': (2.0, 'wait this long for the boot-up messages [s]', 0.01, 60.0),
    'enable_timeout': (1.0, 'wait this long for operation enabled [s]', 0.01, 60.0),
    'sync_wait_for_command': (-1.0, 'a SYNC may wait this long [s] past its deadline for the '
                              'command answering the previous sample; 0 = strictly periodic '
                              '(real drives); < 0 = automatic: one period with simulated '
                              'drives, else 0', -1.0, 10.0),
    'noise_shaping_order': (1, 'target torque 0x6071 quantisation: 0 plain rounding, 1 '
                            'first-order error feedback (the residual carried to the next '
                            'cycle: the mean force exact), 2 second-order', 0, 2),
    'master_node_id': (127, "the master's own node id (its heartbeat: 0x700 + id)", 1, 127),
    'master_heartbeat_period': (0.1, "the master's heartbeat period [s]; 0 = none (only with "
                                'can.master_supervision false)', 0.0, 65.0),
    'master_heartbeat_timeout': (0.5, "consumer heartbeat time 0x1016 written to each drive "
                                 "for the master's node id [s]: no master heartbeat for this "
                                 'long and the drive reacts as 0x6007 says', 0.002, 65.0),
    'abort_connection_option': (3, 'abort connection option code 0x6007 written to each '
                                'drive: 0 no action, 1 fault, 2 disable voltage, 3 quick stop',
                                0, 3),
    'master_supervision': (True, 'write 0x1016 and 0x6007 so the drives stop when the '
                           "master's heartbeat stops; false accepts an EDS without them (the "
                           'drives then keep their last torque if this process dies)', None,
                           None),
    'sync_producer': ('auto', 'who sends SYNC: thread (this process\'s SYNC thread, which '
                      'can wait for the command), periodic (python-can send_periodic on a bus '
                      'of its own: the kernel on socketcan), process (a process of its own); '
                      'auto: thread with simulated drives waiting for commands, else periodic',
                      None, None),
    'sync_priority': (50, 'SCHED_FIFO priority of the SYNC process (can.sync_producer '
                      'process), best effort; 0: the default policy', 0, 99),
    'simulate_drives': (False, 'start simulated CiA 402 drives (physics: sim.*) on the same '
                        'bus in this process, for tests and the demo', None, None),
}
#: sim.* parameters that may change while running (the others are read-only).
LIVE_SIM = ('encoder_resolution', 'bristle_stiffness', 'bristle_damping', 'ripple_amplitude',
            'ripple_period', 'force_noise_std', 'mass_scale', 'force_offset', 'max_force',
            'friction_drift_rate')
SIM_HELP = {
    'substeps': ('integration sub-steps per period', 1, 10000),
    'encoder_resolution': ('encoder quantum [m] (0.025 um in the paper)', 0.0, 1.0),
    'bristle_stiffness': ('LuGre sigma0 [N/m]; 0 = Karnopp stick-slip', 0.0, 1e12),
    'bristle_damping': ('LuGre sigma1 [N s/m]', 0.0, 1e9),
    'ripple_amplitude': ('position-dependent force ripple [N]', 0.0, 1e6),
    'ripple_period': ('ripple spatial period (screw lead) [m]', 1e-9, 10.0),
    'force_noise_std': ('white force noise, std [N]', 0.0, 1e6),
    'mass_scale': ('true mass / nominal mass', 1e-3, 1e3),
    'force_offset': ('constant force on every axis [N] (amplifier offset, cable drag)',
                     -1e6, 1e6),
    'max_force': ('drive force limit [N]', 1e-6, 1e9),
    'seed': ('random seed of the force noise', 0, 2**31 - 1),
    'friction_drift_rate': ('ramped friction drift: the whole friction curve x (1 + rate t) '
                            '[1/s]; 0 = none', -10.0, 10.0),
}


class PlantNode(FeeddriveLifecycleNode):
    """Thin ROS wrapper around :class:`~feeddrive_ros.core.plant.SimulatedPlant` or
    :class:`~feeddrive_ros.drives.master.Cia402Backend`."""

    #: per-axis files given to it are its parameters (_common.unknown_parameters)
    reads_axis_files = True
    #: set by main(): the thread that builds the node spins its executor, and wallclock
    #: mode may raise its priority (never a caller's thread, e.g. a test's)
    own_process = False

    def __init__(self, params_files=(), **kwargs) -> None:
        super().__init__('plant', **kwargs)
        d = descriptor
        self.declare_parameter('axes', ['x', 'y'], d('axis names', read_only=True))
        self.axes = list(self.get_parameter('axes').value)
        self.declare_parameter('backend', 'sim', d('plant backend: sim | cia402',
                                                   read_only=True))
        self.declare_parameter('autostart', True, d(
            'configure and activate at start-up (false: wait for lifecycle transitions)',
            read_only=True))
        self.declare_parameter('mode', 'lockstep', d('lockstep | wallclock (cia402: wallclock)',
                                                     read_only=True))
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
            'wallclock: commands older than this many periods are replaced by zero (sim) or '
            'stop the drives until reset (cia402)', 1, 100000, integer=True))
        self.declare_parameter('clock_period', 0.02, d(
            'lockstep: simulated time between /clock messages [s], rounded to whole periods '
            '(at least one); 0 = every step. Each /clock wakes every use_sim_time node, which '
            'costs more than a step: every step runs the lockstep loop about half as fast. '
            "The controller's feedback age is this clock minus the last sample's stamp, so a "
            'sparse clock raises no false alarm but delays the detection of stale feedback '
            'by up to clock_period; a recorder under use_sim_time stamps messages with the '
            'last /clock (0 for one stamp per step)', 0.0, 3600.0))
        self.declare_parameter('lockstep_resend', 0.5, d(
            'lockstep: re-send the sample after this long without a command [s]', 0.01, 60.0))
        self.declare_parameter('wait_for_subscribers', 0, d(
            'do not start before joint_states has this many subscribers (e.g. controller + '
            'recorder), so that none misses the start', 0, 1000, integer=True,
            read_only=True))
        self.declare_parameter('diagnostics_period', 1.0, d('diagnostics period [s]', 0.01, 60.0))
        self.declare_parameter('thread_priority', 50, d(
            'wallclock (sim): SCHED_FIFO priority of the loop thread, best effort (0: normal)',
            0, 99, integer=True, read_only=True))
        self.declare_parameter('loop.spin', 2e-4, d(
            'wallclock (sim): busy-wait before each deadline [s]', 0.0, 0.01, read_only=True))
        self.declare_parameter('loop.max_miss_ratio', 0.01, d(
            'wallclock (sim): share of missed deadlines over the first 2 s above which the '
            'rate is reported as not held', 0.0, 1.0, read_only=True))
        defaults = PlantConfig()
        for name, (text, lo, hi) in SIM_HELP.items():
            value = getattr(defaults, name)
            self.declare_parameter(f'sim.{name}', value, d(
                text, lo, hi, integer=isinstance(value, int),
                read_only=name not in LIVE_SIM))
        for name, (value, text, lo, hi) in CAN_HELP.items():
            self.declare_parameter(f'can.{name}', value, d(
                text, lo, hi, integer=isinstance(value, int) and not isinstance(value, bool),
                read_only=True))
        self.axis_params = AxisParameters(self, self.axes, params_files)

        self.backend = self._p('backend')
        if self.backend not in BACKENDS:
            raise ConfigError('backend', 'must be sim or cia402', self.backend)
        self.mode = self._p('mode')
        if self.mode not in MODES:
            raise ConfigError('mode', 'must be lockstep or wallclock', self.mode)
        if self.backend == 'cia402' and self.mode != 'wallclock':
            raise ConfigError('mode', 'must be wallclock for the cia402 backend (the drives '
                              'run on real time; SYNC comes at the rate)', self.mode)
        x0 = list(self._p('initial_position'))
        if len(x0) != len(self.axes) or not np.all(np.isfinite(x0)):
            raise ConfigError('initial_position', f'must have {len(self.axes)} finite entries', x0)
        self.x0 = x0
        self.period_ns = int(round(1e9 / self._p('rate')))
        self.plant: SimulatedPlant | None = None
        self.drive = None                       # Cia402Backend
        self.drive_sim = None                   # SimulatedDrives (simulate_drives)
        self.networks: list = []                # CAN buses opened by configure
        self._build({})                         # a bad start-up configuration stops here
        self.add_on_set_parameters_callback(validating(self._build))
        self.add_post_set_parameters_callback(self._apply)

        self.drops = DropCounter(self)
        self.exit_code = 0
        self.config_error: Exception | None = None
        self.active = False
        self.loop_timers: list = []
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.ref_lock = threading.Lock()
        self.ref_buffer = ReferenceBuffer(len(self.axes))
        self.published = 0
        self.commands_received = 0
        self._reset_loop()

        self.pub_state = self.create_publisher(JointState, 'joint_states', STATE_QOS)
        self.pub_clock = (self.create_publisher(ClockMsg, '/clock', STATE_QOS)
                          if self.mode == 'lockstep' else None)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', DIAG_QOS)
        # sim: joint_commands is served by a thread of its own, not by the executor
        # (_datapath); cia402: by the executor (the bus master has threads of its own)
        # wallclock: the command's thread and the executor (GIL holders the loop waits for)
        # run just below the loop thread, so that CPU-bound processes do not preempt them
        prio = self._p('thread_priority') if self.mode == 'wallclock' and \
            self.backend == 'sim' else 0
        self.data_path = DataPath(self, 'plant_data', max(prio - 1, 0)) \
            if self.backend == 'sim' else None
        if prio and self.own_process:
            set_thread_fifo(max(prio - 2, 0))
            set_process_threads_fifo(max(prio - 1, 0))     # the middleware's receivers
        self.state_codec = JointStateCodec(self.axes)
        self.command_codec = JointStateCodec(self.axes, ('effort',))
        if self.data_path is not None:
            self.sub_command = self.data_path.subscribe(JointState, 'joint_commands',
                                                        self._on_command_raw, STATE_QOS, raw=True)
        else:
            self.sub_command = self.create_subscription(JointState, 'joint_commands',
                                                        self._on_command, STATE_QOS)
        self.step_lock = threading.Lock()       # lockstep: data path vs re-send timer
        if self.backend == 'cia402':
            self.create_subscription(JointTrajectory, 'reference', self._on_reference,
                                     REFERENCE_SUB_QOS, raw=True)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.feedback_queue: collections.deque = collections.deque()
        self.feedback_guard = self.create_guard_condition(self._publish_feedback)
        self.rt: LoopThread | None = None
        self.rt_loop: DeadlineLoop | None = None
        self.events = LoopEvents('plant')     # loop thread -> log
        self.create_timer(0.1, self._drain_events, clock=self.steady)
        if self.data_path is not None:
            self.data_path.start()
        self.conflict: str | None = None        # other publishers on our topics
        self.create_timer(0.25, self._check_publishers, clock=self.steady)
        self.create_timer(self._p('diagnostics_period'), self._diagnostics, clock=self.steady)
        self.get_logger().info(f'plant: backend={self.backend} mode={self.mode} '
                               f'rate={self._p("rate")} Hz')
        if self._p('autostart'):
            for step, want in ((self.trigger_configure, 'configure'),
                               (self.trigger_activate, 'activate')):
                if step() != TransitionCallbackReturn.SUCCESS:
                    err = self.config_error or ConfigError('backend', f'{want} failed',
                                                           self.backend)
                    self._release()
                    raise err

    def _reset_loop(self) -> None:
        self.done = False
        self.first_step_wall: float | None = None
        self.subscribers_ready = False
        self.command = (0.0,) * len(self.axes)
        self.command_rx: float | None = None
        self.timeouts = 0
        self.overruns = 0
        self.in_timeout = False
        self.loop = LoopStats()
        self.zero_force = (0.0,) * len(self.axes)
        self.command_timeout_periods = self._p('command_timeout_periods')
        self.clock_every = max(1, round(self._p('clock_period') * 1e9 / self.period_ns))
        self.next_clock_step = 0
        self.last_publish_step = -1
        self.dropped_periods = 0
        self.speed = float('nan')
        self.t0_ns = 0 if self.mode == 'lockstep' else self.get_clock().now().nanoseconds
        self.mono_t0 = time.monotonic()
        self.last_publish = time.monotonic()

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
        if self._p('backend') == 'cia402':
            from ..core.cia402 import DriveScaling
            scalings = [DriveScaling.from_axis(a) for a in axes]
            for key, value in changes.items():
                if self.drive is not None and '.drive.' in key:
                    raise ConfigError(key, 'cannot change while the drives are configured '
                                      '(deactivate and cleanup first)', value)
        else:
            scalings = None
        return [a.mass for a in axes], truth, cfg, scalings

    def _apply(self, params) -> None:
        mass, truth, cfg, _ = self._build({})
        if self.plant is not None:
            with self.step_lock:
                self.plant.reconfigure(mass, truth, cfg)
        self.command_timeout_periods = self._p('command_timeout_periods')
        self.clock_every = max(1, round(self._p('clock_period') * 1e9 / self.period_ns))
        if self.drive_sim is not None:
            with self.drive_sim.lock:
                self.drive_sim.plant.reconfigure(mass, truth, cfg)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in params))

    # --- lifecycle ------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            mass, truth, cfg, scalings = self._build({})
            if self.backend == 'sim':
                self.plant = SimulatedPlant(mass, truth, cfg, initial_position=self.x0)
            else:
                self._configure_drives(mass, truth, cfg, scalings)
        except Exception as exc:  # noqa: BLE001 - reported, the node stays unconfigured
            if not isinstance(exc, (ConfigError, ValueError)):
                exc = ConfigError('backend', f'configure failed: {type(exc).__name__}: {exc}',
                                  self.backend)
            self.config_error = exc
            self.get_logger().error(f'configure failed: {exc}')
            self._release()
            return TransitionCallbackReturn.FAILURE
        self.config_error = None
        self.get_logger().info(f'configured ({self.backend})')
        return TransitionCallbackReturn.SUCCESS

    def _configure_drives(self, mass, truth, cfg, scalings) -> None:
        from ..core.safety import SafetyLimits
        from ..drives.master import BusConfig, Cia402Backend, load_eds, open_network
        from ..drives.simulated import SimulatedDrives, default_eds
        bus = BusConfig(self._p('can.interface'), self._p('can.channel'), self._p('can.bitrate'))
        eds = self._p('can.eds') or str(default_eds())
        # a missing or malformed EDS stops here
        load_eds(eds, scalings[0].node_id, self._p('can.master_supervision'))
        rpdo = self._p('can.rpdo_transmission')
        if not (rpdo in (254, 255) or 1 <= rpdo <= 240):
            raise ConfigError('can.rpdo_transmission', 'must be 1-240 (synchronous) or '
                              '254/255 (asynchronous)', rpdo)
        ids = [s.node_id for s in scalings]
        if len(set(ids)) != len(ids):
            raise ConfigError(', '.join(f'{s.axis}.drive.node_id' for s in scalings),
                              'must differ between axes', ids)
        if self._p('can.simulate_drives'):
            if bus.interface not in ('virtual', 'udp_multicast'):
                raise ConfigError('can.simulate_drives', 'needs can.interface virtual or '
                                  'udp_multicast (never simulated drives on a real bus)',
                                  bus.interface)
            net = open_network(bus)
            self.networks.append(net)               # released by _release, whatever happens
            # the drives' own limit is the max torque 0x6072 the master writes
            sim_cfg = dataclasses.replace(cfg, max_force=1e9)
            self.drive_sim = SimulatedDrives(net, scalings, mass, truth, sim_cfg,
                                             initial_position=self.x0, eds=eds)
            self.drive_sim.boot()
            self.drive_sim.start_supervision()     # their heartbeat consumers (0x1016)
        limits = SafetyLimits(
            period=self.period_ns * 1e-9, pdo_timeout_cycles=self._p('can.pdo_timeout_cycles'),
            heartbeat_timeout=self._p('can.heartbeat_timeout'),
            command_timeout_periods=self._p('command_timeout_periods'),
            following_error_limit=[s.following_error_limit for s in scalings],
            stall_timeout=self._p('can.stall_timeout'))
        wait = self._p('can.sync_wait_for_command')
        if wait < 0:
            wait = self.period_ns * 1e-9 if self._p('can.simulate_drives') else 0.0
        net = open_network(bus)
        self.networks.append(net)
        self.drive = Cia402Backend(
            net, scalings, eds, limits, [self._p('can.max_force')] * len(self.axes),
            rpdo_transmission=self._p('can.rpdo_transmission'),
            heartbeat_period=self._p('can.heartbeat_period'),
            sdo_timeout=self._p('can.sdo_timeout'), boot_timeout=self._p('can.boot_timeout'),
            enable_timeout=self._p('can.enable_timeout'), on_feedback=self._on_feedback,
            reference=self._reference_at, on_fault=self._on_fault,
            sync_wait_for_command=wait, noise_shaping_order=self._p('can.noise_shaping_order'),
            **{k: self._p(f'can.{k}') for k in (
                'master_node_id', 'master_heartbeat_period', 'master_heartbeat_timeout',
                'abort_connection_option', 'master_supervision', 'sync_producer',
                'sync_priority')}, bus=bus)
        self.drive.configure()

    def on_activate(self, state) -> TransitionCallbackReturn:
        self._reset_loop()
        if self.backend == 'cia402':
            try:
                self.drive.enable()
            except ConfigError as exc:
                self.config_error = exc
                self.get_logger().error(f'activate failed: {exc}')
                self.drive.disable()
                return TransitionCallbackReturn.FAILURE
            self.t0_ns = self.drive.t0_ns
            self.enabled_cycle = self.drive.cycle
        elif self.mode == 'lockstep':
            self.loop_timers.append(self.create_timer(self._p('lockstep_resend'), self._resend,
                                                      clock=self.steady))
        else:
            period = self.period_ns * 1e-9
            self.rt_loop = DeadlineLoop(LoopSpec(
                period=period, spin=min(self._p('loop.spin'), 0.5 * period),
                stall=self._p('command_timeout_periods') * period + period,
                max_miss_ratio=self._p('loop.max_miss_ratio')))
            self.rt = LoopThread(self.rt_loop, self._tick, 'plant_loop',
                                 self._p('thread_priority'))
            self.k0 = 0
        self.active = True
        self.get_logger().info(f'active: seed={self._p("sim.seed")} '
                               f'truth={self._p("truth_model")}')
        if self.backend == 'sim' and self.mode == 'lockstep':
            with self.step_lock:
                self._publish()
                if not self._subscribers_ready():
                    # checked every 20 ms, and sample 0 sent again once they are matched:
                    # the loop does not wait for the next re-send to close
                    self._first_timer = self.create_timer(0.02, self._resend_first,
                                                          clock=self.steady)
                    self.loop_timers.append(self._first_timer)
        if self.rt is not None:
            quiet_gc()
            self.rt.start()
        return TransitionCallbackReturn.SUCCESS

    def _stop_loop(self) -> None:
        if self.rt is not None:
            if not self.rt.stop():
                self.get_logger().error('plant loop thread did not stop within 2 s')
            self.events.log_failure(self.get_logger(), self.rt)
            self.get_logger().info(f'plant loop: scheduler={self.rt.scheduler}, '
                                   f'{self.rt_loop.summary()}')
            self.rt = None

    def _drain_events(self) -> None:
        """The loop thread's events and its rate report, logged from the executor."""
        self.events.drain(self.get_logger(), self.rt_loop, self.rt)
        if self.data_path is not None:
            self.data_path.log_failure(self.get_logger(), 'no further command is applied')

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        self._stop_loop()
        for t in self.loop_timers:
            self.destroy_timer(t)
        self.loop_timers = []
        if self.drive is not None:
            self.drive.disable()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        if self.active:
            self.on_deactivate(state)
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _release(self) -> None:
        with self.step_lock:
            self.plant = None
        if self.drive is not None:
            self.drive.cleanup()
            self.drive = None
        if self.drive_sim is not None:
            self.drive_sim.stop_supervision()
        self.drive_sim = None
        for net in self.networks:                   # each bus opened by configure, once
            if net.bus is not None:
                net.disconnect()
        self.networks = []

    def destroy_node(self):
        if self.data_path is not None:
            self.data_path.stop()
        self._stop_loop()
        if self.active or self.drive is not None:
            self.active = False
            if self.drive is not None:
                self.drive.disable()
            self._release()
        return super().destroy_node()

    def _on_reset(self, request, response):
        if self.drive is None:
            response.success, response.message = True, 'no drive fault latched (backend ' \
                f'{self.backend})'
            return response
        response.message = 'reset: ' + self.drive.reset()
        response.success = True
        self.get_logger().warning(response.message)
        return response

    @property
    def should_exit(self) -> bool:
        """True once ``duration`` is reached and ``exit_when_done`` is set (the tail is
        delivered by ``destroy_node``, which waits for the subscribers' acknowledgements)."""
        return self.done and self._p('exit_when_done')

    # --- cia402 backend -------------------------------------------------------------
    def _on_reference(self, raw: bytes) -> None:
        try:
            ref = raw_to_reference(raw, self.axes)
            with self.ref_lock:
                self.ref_buffer.insert(ref)
        except ValueError as exc:
            self.drops.drop('bad_reference', str(exc))

    def _reference_at(self, stamp_ns: int):
        """Reference positions at a stamp for the following-error check (None outside the
        trajectory)."""
        with self.ref_lock:
            if self.ref_buffer.empty:
                return None
            s = self.ref_buffer.sample(stamp_ns * 1e-9)
        return s.p if s.active else None

    def _on_feedback(self, fb) -> None:
        """A complete cycle from the drives (bus thread): hand it to the executor thread,
        which publishes it (rclpy entities are used from that thread only)."""
        self.feedback_queue.append(fb)
        self.feedback_guard.trigger()

    def _publish_feedback(self) -> None:
        while self.feedback_queue:
            self._publish_cycle(self.feedback_queue.popleft())

    def _publish_cycle(self, fb) -> None:
        if not self.active or self.done:
            return
        self.pub_state.publish(self.state_codec.encode(fb.stamp_ns, fb.position, fb.velocity,
                                                       fb.effort))
        self.published += 1
        now = time.monotonic()
        self.loop.sample(now, 0.0)
        duration = self._p('duration')
        if duration > 0 and (fb.cycle - self.enabled_cycle) * self.period_ns * 1e-9 >= duration:
            self.done = True
            self.get_logger().info(f'duration reached after {fb.cycle - self.enabled_cycle} '
                                   'cycles')

    def _on_fault(self, fault) -> None:
        self.get_logger().error(f'drive fault: {fault}; quick stop, zero torque; call '
                                f'~/reset to re-enable')

    # --- sim backend loop -----------------------------------------------------------
    def _publish(self) -> None:
        m = self.plant.measure()
        # t_k = k T (lockstep) or start time + k T (wall clock): stamps and physics agree
        ns = self.t0_ns + self.plant.steps * self.period_ns
        # joint_states first: the controller's data path starts on it while /clock (which
        # only the executors of use_sim_time nodes read) is still being delivered
        self.pub_state.publish(self.state_codec.encode(
            ns, m.position.tolist(), m.velocity.tolist(), m.effort.tolist()))
        if self.pub_clock is not None:
            steps = self.plant.steps
            if steps == 0 or steps >= self.next_clock_step or self.last_publish_step == steps:
                # every clock_period (and a re-sent sample's time again), serialized
                self.pub_clock.publish(encode_clock(ns))
                self.next_clock_step = steps + self.clock_every
            self.last_publish_step = steps
        self.last_publish = time.monotonic()

    def _finished(self) -> bool:
        duration = self._p('duration')
        return duration > 0 and self.plant.steps * self.period_ns * 1e-9 >= duration - 1e-12

    def _on_command_raw(self, raw: bytes) -> None:
        """joint_commands as serialized (sim backend, data path): the controller's own
        layout is decoded in a few us (JointStateCodec); anything else, and any
        non-finite value, goes through the message class and :meth:`_on_command`, which
        names what is wrong."""
        got = self.command_codec.decode_finite(raw)
        if got is not None:
            self._command(got[0], got[1]['effort'])
            return
        self._on_command(deserialize_message(raw, JointState))

    def _on_command(self, msg: JointState) -> None:
        try:
            order = axis_order('joint_commands.name', msg.name, self.axes)
            effort = check_values('joint_commands', 'effort', msg.effort, len(msg.name))
        except ValueError as exc:
            self.drops.drop('invalid_joint_commands', str(exc))
            return
        self._command(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                      tuple(effort[i] for i in order))

    def _command(self, stamp_ns: int, force: tuple) -> None:
        """A valid command (axes in order) for the sample stamped ``stamp_ns``."""
        if not self.active:
            return
        if self.drive is not None:
            self.commands_received += 1
            self.drive.command(np.array(force), stamp_ns)
            return
        if self.mode == 'wallclock':
            self.command, self.command_rx = force, time.monotonic()
            return
        with self.step_lock:
            plant = self.plant
            if plant is None:
                return
            if stamp_ns != self.t0_ns + plant.steps * self.period_ns:
                return                          # an answer to another sample: not ours
            if self.conflict:                   # two tables on our topics: no step
                self.drops.drop('several_publishers', self.conflict)
                return
            if self.done:
                return
            if not self._subscribers_ready():
                return                          # the sample is re-sent until they are there
            if self.first_step_wall is None:
                self.first_step_wall = time.monotonic()
            (plant.step_scalar if plant.scalar_capable else plant.step)(force)
            self._publish()
            if self._finished():
                self._finish()

    def _finish(self) -> None:
        self.done = True
        wall = time.monotonic() - (self.first_step_wall or time.monotonic())
        self.speed = self.plant.t / wall if wall > 0 else float('nan')
        speed = f', {self.speed:.1f}x real time' if wall > 0 else ''
        text = (f'duration reached at t = {self.plant.t:.3f} s '
                f'({self.plant.steps} steps in {wall:.2f} s wall{speed})')
        if self.rt is not None:
            self.events.post(20, text)          # from the loop thread: logged later
        else:
            self.get_logger().info(text)

    def _check_publishers(self) -> None:
        """ERROR (and, in lockstep, no step) while another node publishes joint_states
        or joint_commands: two tables meeting on one network."""
        check_publishers(self, [(self.pub_state.topic_name, True),
                                (self.sub_command.topic_name, False)], self.mode == 'lockstep')

    def _subscribers_ready(self) -> bool:
        """``wait_for_subscribers`` is met (latched once it is)."""
        if not self.subscribers_ready:
            need = self._p('wait_for_subscribers')
            self.subscribers_ready = self.pub_state.get_subscription_count() >= need
        return self.subscribers_ready

    def _resend(self) -> None:
        with self.step_lock:
            if self.plant is not None and not self.done and \
                    time.monotonic() - self.last_publish > self._p("lockstep_resend"):
                self._publish()

    def _resend_first(self) -> None:
        with self.step_lock:
            if self.plant is None or self.done or self.first_step_wall is not None:
                self._first_timer.cancel()          # _resend's period from now on
            elif self._subscribers_ready():
                self._first_timer.cancel()
                self._publish()

    def _tick(self) -> None:
        """Wall clock, loop thread: advance the physics to deadline k (one period per tick;
        after missed deadlines, every period that passed, with the held command), then
        publish. No logging here: events go to the executor's log."""
        loop = self.rt_loop
        plant = self.plant
        if self.done or plant is None:
            loop.done()
            return
        if not self.subscribers_ready:
            if self._subscribers_ready():
                # time starts at this tick's deadline, continuing the steps of an earlier
                # activation. The stamp base is the ROS time of the deadline, not of this
                # line: a pause since the wake-up (the subscriber count above) would
                # otherwise stamp every later sample ahead of real time
                self.k0 = loop.index - plant.steps
                self.mono_t0 = loop.wake_ns * 1e-9
                ros_now = self.get_clock().now().nanoseconds
                since = time.monotonic_ns() - loop.deadline_ns
                self.t0_ns = ros_now - since - plant.steps * self.period_ns
                self._publish()
            loop.done()
            return
        n = loop.index - self.k0 - plant.steps
        if n <= 0:
            loop.done()
            return
        if n > 1000:                                # a long stall: 1000 periods at most,
            dropped = n - 1000                      # the time grid moves on by the rest
            self.k0 += dropped
            self.t0_ns += dropped * self.period_ns
            self.dropped_periods += dropped
            n = 1000
        self.overruns += n - 1
        now = loop.wake_ns * 1e-9
        timeout = self.command_timeout_periods * self.period_ns * 1e-9
        rx = self.command_rx
        fresh = rx is not None and now - rx <= timeout
        if not fresh and rx is not None:
            if not self.in_timeout:
                self.events.post(40, 'joint_commands stale: applying zero force')
            self.in_timeout = True
            self.timeouts += 1
        else:
            self.in_timeout = False
        force = self.command if fresh else self.zero_force
        step = plant.step_scalar if plant.scalar_capable else plant.step
        for _ in range(n):
            step(force)
        self._publish()
        loop.done()
        if self._finished():
            self._finish()

    def _diagnostics(self) -> None:
        state = self._state_machine.current_state[1]
        values = [('backend', self.backend), ('lifecycle', state), ('mode', self.mode),
                  ('joint_commands_publishers', self.sub_command.get_publisher_count())]
        if self.drive is not None:
            fault = self.drive.fault
            if fault is not None:
                level, text = ERROR, f'drive fault latched: {fault}; call ~/reset'
            elif self.conflict:                  # another plant or controller on our topics
                level, text = ERROR, self.conflict
            elif self.active and any(s.name != 'OPERATION_ENABLED' for s in self.drive.states):
                level, text = WARN, 'drives not all in operation enabled'
            elif self.drops.total:
                level, text = WARN, f'{self.drops.total} messages dropped'
            else:
                level, text = OK, 'operation enabled' if self.active else state
            values += [('published', self.published),
                       ('commands_received', self.commands_received)] + self.drive.values()
            values += self.loop.values() + self.drops.values()
            self.pub_diag.publish(status(self, 'cia402', level, text, values))
            return
        if self.config_error is not None:
            level, text = ERROR, f'configure failed: {self.config_error}'
        elif self.data_path is not None and self.data_path.error is not None:
            level, text = ERROR, self.data_path.failure_text()
        elif self.plant is None:
            level, text = OK, state
        elif self.conflict:
            level, text = ERROR, self.conflict + (': not stepping (lockstep)'
                                                  if self.mode == 'lockstep' else '')
        elif self.in_timeout:
            level, text = ERROR, 'joint_commands stale: zero force applied'
        elif self.drops.total:
            level, text = WARN, f'{self.drops.total} messages dropped'
        elif self.done:
            level, text = OK, 'duration reached'
        else:
            level, text = OK, 'running' if self.active else state
        if self.plant is not None:
            values += [('t', f'{self.plant.t:.6f}'), ('steps', self.plant.steps),
                       ('command_timeouts', self.timeouts), ('overruns', self.overruns),
                       ('dropped_periods', self.dropped_periods)]
        if self.rt is not None:
            level, text, loop_values = self.events.status(self.rt, self.rt_loop, level, text)
            values += loop_values
        else:
            values += self.loop.values()
        values += self.drops.values()
        self.pub_diag.publish(status(self, 'simulation', level, text, values))


def main(args=None) -> int:
    PlantNode.own_process = True            # the executor thread is this process's own
    return run_node(PlantNode, 'plant', args)


if __name__ == '__main__':
    raise SystemExit(main())
