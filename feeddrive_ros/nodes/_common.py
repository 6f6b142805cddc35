"""What every node shares: QoS, per-axis parameters, message checks, diagnostics.

Nothing here computes physics; it turns ROS parameters and messages into the
plain values the core takes, and counts what it had to refuse.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..core.axis import AxisParams
from ..core.errors import ConfigError
from ..io.axis_yaml import config_dir  # noqa: F401 (the nodes' import of it)

PACKAGE = 'feeddrive_ros'

#: joint_states / joint_commands / contour_error: reliable, with 5 s of history at 200 Hz so
#: that a subscriber that stalls briefly (a recorder, a monitor) loses nothing.
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
#: reference: latched, so a controller started later still receives the trajectory.
REFERENCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: ... and what its subscribers use: the same latching (a late joiner gets the publisher's
#: last message), but a history of 100 on the reader's side, so that a subscriber held up
#: for a while (a paused process) loses no chunk of a ``stream``-mode reference.
REFERENCE_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAG_QOS = QoSProfile(depth=10)

#: The exceptions a bad start-up configuration raises.
STARTUP_ERRORS = (ConfigError, ParameterException, InvalidParameterTypeException,
                  InvalidParameterValueException, ValueError)


def params_files_from_args(args: Sequence[str] | None) -> list[str]:
    """The ``--params-file`` paths among the ROS arguments (``sys.argv`` when None)."""
    args = list(sys.argv if args is None else args)
    files, in_ros = [], False
    for i, a in enumerate(args):
        if a == '--ros-args':
            in_ros = True
        elif a == '--':
            in_ros = False
        elif in_ros and a == '--params-file' and i + 1 < len(args):
            files.append(args[i + 1])
    return files


#: ``unknown_parameters``: what a node does with an override it did not declare.
UNKNOWN_PARAMETER_POLICIES = ('error', 'warn', 'ignore')


class UnknownParameterError(ValueError):
    """Overrides a node did not declare (a start-up error: exit 2)."""


def axis_file_keys(files: Sequence[str]) -> set[str]:
    """Dotted keys of every axis section (a mapping with ``mass`` or ``friction``, the
    rule of :func:`~feeddrive_ros.io.axis_yaml.load_axis_file`, which has validated them)
    in the node sections of ``files``: what a per-axis file gives a node under ``/**``."""
    import yaml
    keys: set[str] = set()
    for path in files:
        try:
            doc = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError):
            continue                    # load_axis_file has already named the problem
        for body in (doc.values() if isinstance(doc, dict) else ()):
            params = body.get('ros__parameters') if isinstance(body, dict) else None
            for name, section in (params.items() if isinstance(params, dict) else ()):
                if isinstance(section, dict) and ('mass' in section or 'friction' in section):
                    keys.update(flatten(section, str(name)))
    return keys


def unknown_parameters(node: Node, files: Sequence[str] = ()) -> list[str]:
    """The overrides (``-p``, ``--params-file`` sections ``/**`` and the node's name) that
    ``node`` did not declare, sorted. A node that reads axes (``reads_axis_files``) also
    knows every key of the per-axis files among ``files``: the whole axis schema, for
    any axis, since one file serves every node (``fit.*``, another table's axis)."""
    known = set(node._parameters)
    if getattr(node, 'reads_axis_files', False):
        known |= axis_file_keys(files)
    return sorted(set(node._parameter_overrides) - known)


def unknown_parameters_text(node: Node, unknown: Sequence[str]) -> str:
    """'unknown parameter 'confguration' (did you mean 'configuration'?), ...'."""
    import difflib
    known = sorted(node._parameters)
    parts = []
    for name in unknown:
        close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
        parts.append(f"'{name}'" + (f" (did you mean '{close[0]}'?)" if close else ''))
    what = 'parameter' if len(parts) == 1 else 'parameters'
    return (f"unknown {what} {', '.join(parts)}: not declared by {node.get_fully_qualified_name()}"
            " (from -p or a --params-file section /** or of this node); set "
            "unknown_parameters:=warn to accept parameters meant for other nodes")


def check_unknown_parameters(node: Node, files: Sequence[str] = ()) -> None:
    """Apply the ``unknown_parameters`` policy (declared by every node): ``error`` raises
    ConfigError naming every unknown override and the closest known name; ``warn`` logs
    the same text; ``ignore`` says nothing (the leniency of rclpy itself)."""
    policy = node.get_parameter('unknown_parameters').value
    if policy not in UNKNOWN_PARAMETER_POLICIES:
        raise ConfigError('unknown_parameters',
                          f'must be one of {", ".join(UNKNOWN_PARAMETER_POLICIES)}', policy)
    unknown = unknown_parameters(node, files)
    if not unknown or policy == 'ignore':
        return
    text = unknown_parameters_text(node, unknown)
    if policy == 'error':
        raise UnknownParameterError(text)
    node.get_logger().warning(text)


def flatten(mapping: dict[str, Any], prefix: str) -> dict[str, Any]:
    out = {}
    for k, v in mapping.items():
        key = f'{prefix}.{k}'
        if isinstance(v, dict):
            out.update(flatten(v, key))
        else:
            out[key] = v
    return out


def nest(flat: dict[str, Any], prefix: str) -> dict[str, Any]:
    """Inverse of :func:`flatten` for the keys under ``prefix.``."""
    root: dict[str, Any] = {}
    for key, v in flat.items():
        if not key.startswith(prefix + '.'):
            continue
        parts = key[len(prefix) + 1:].split('.')
        d = root
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return root


def descriptor(text: str, lo: float | None = None, hi: float | None = None, integer: bool = False,
               dynamic: bool = False, read_only: bool = False) -> ParameterDescriptor:
    d = ParameterDescriptor(description=text, dynamic_typing=dynamic, read_only=read_only)
    if lo is not None and hi is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
    return d


class AxisParameters:
    """Declares ``<axis>.mass``, ``<axis>.force_offset`` and ``<axis>.friction.*`` for each
    axis and validates them.

    Each ``--params-file`` is read with :func:`~feeddrive_ros.io.axis_yaml.load_axis_file`
    first, so an axis section with a missing key, a typo or a bad value stops the node
    with a message naming the file and the key. The declared defaults of an axis come
    from the last file that defines it, else from the shipped ``config/axis_<axis>.yaml``
    (the paper's Table 1). Values are dynamically typed (a YAML ``2`` and ``2.0`` are both
    accepted); the core checks types and ranges of every update.
    """

    def __init__(self, node: Node, axes: Sequence[str], params_files: Sequence[str] = ()) -> None:
        from ..io.axis_yaml import load_axis_file
        self.node = node
        self.axes = list(axes)
        self.names: list[str] = []
        found: dict[str, tuple[AxisParams, str]] = {}
        for path in params_files:
            for axis in load_axis_file(path, require=False):
                found[axis.name] = (axis, str(path))
        self.sources: dict[str, str] = {}
        for axis in self.axes:
            if axis in found:
                params, self.sources[axis] = found[axis]
            else:
                shipped = config_dir() / f'axis_{axis}.yaml'
                if not shipped.is_file():
                    raise ConfigError(f'{axis}.mass', f'is not set: no --params-file defines '
                                      f"axis '{axis}' and no {shipped} is shipped")
                params = next(a for a in load_axis_file(shipped) if a.name == axis)
                self.sources[axis] = str(shipped)
            mapping = params.to_mapping()
            mapping.setdefault('force_offset', params.offset)     # optional key, default 0
            for key, value in flatten(mapping, axis).items():
                if key.startswith((f'{axis}.mass', f'{axis}.force_offset', f'{axis}.friction.',
                                   f'{axis}.lugre.', f'{axis}.drive.')):
                    node.declare_parameter(key, value, descriptor(
                        f'per-axis parameter (from {self.sources[axis]})', dynamic=True))
                    self.names.append(key)

    def current(self) -> dict[str, Any]:
        return {n: self.node.get_parameter(n).value for n in self.names}

    def build(self, overrides: dict[str, Any] | None = None) -> list[AxisParams]:
        """Validate current values (with ``overrides`` applied) into AxisParams."""
        flat = self.current()
        if overrides:
            flat.update(overrides)
        out = []
        for axis in self.axes:
            m = nest(flat, axis)
            if 'friction' in m and isinstance(m['friction'], dict):
                g = m['friction'].get('gaussian', {})
                for side in ('positive', 'negative'):
                    for k in ('height', 'center', 'width'):
                        if k in g.get(side, {}) and g[side][k] is not None:
                            g[side][k] = list(g[side][k])
            out.append(AxisParams.from_mapping(axis, m))
        return out


class LoopStats:
    """Running statistics of a loop (sample period and compute time) per diagnostics window."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.n = 0
        self.dt_sum = self.dt_sq = self.dt_max = 0.0
        self.c_sum = self.c_max = 0.0
        self.last_t: float | None = None

    def sample(self, t: float, compute: float) -> None:
        """``t`` [s] of the sample just handled, ``compute`` [s] it took."""
        if self.last_t is not None:
            dt = t - self.last_t
            self.n += 1
            self.dt_sum += dt
            self.dt_sq += dt * dt
            self.dt_max = max(self.dt_max, dt)
            self.c_sum += compute
            self.c_max = max(self.c_max, compute)
        self.last_t = t

    @property
    def period_mean(self) -> float:
        return self.dt_sum / self.n if self.n else float('nan')

    def values(self) -> list[tuple[str, str]]:
        """Diagnostics key/values for the window, then start a new window."""
        if self.n == 0:
            return [('loop_samples', '0')]
        mean = self.period_mean
        std = math.sqrt(max(0.0, self.dt_sq / self.n - mean * mean))
        out = [('loop_samples', str(self.n)), ('period_mean_ms', f'{mean * 1e3:.4f}'),
               ('period_std_ms', f'{std * 1e3:.4f}'), ('period_max_ms', f'{self.dt_max * 1e3:.4f}'),
               ('compute_mean_us', f'{self.c_sum / self.n * 1e6:.1f}'),
               ('compute_max_us', f'{self.c_max * 1e6:.1f}')]
        last = self.last_t
        self.reset()
        self.last_t = last
        return out


class DropCounter:
    """Counts refused messages by reason; logs the first of each kind."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.counts: Counter[str] = Counter()
        self.details: dict[str, str] = {}          # the last detail of each reason

    def drop(self, reason: str, detail: str) -> None:
        self.details[reason] = detail
        if self.counts[reason] == 0:
            self.node.get_logger().warning(f'dropped message ({reason}): {detail}; '
                                           'further drops of this kind are only counted')
        self.counts[reason] += 1

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def values(self) -> list[tuple[str, Any]]:
        """Diagnostics key/values: total, count per reason, last detail per reason."""
        out: list[tuple[str, Any]] = [('dropped_total', self.total)]
        for k in sorted(self.counts):
            out += [(f'dropped_{k}', self.counts[k]), (f'last_{k}', self.details[k])]
        return out


def check_values(topic: str, field: str, values: Sequence[float], n: int) -> list[float]:
    """Return ``values`` as floats, or raise ValueError naming topic and field."""
    if len(values) != n:
        raise ValueError(f'{topic}.{field} has {len(values)} entries, expected {n}')
    out = [float(v) for v in values]
    for i, v in enumerate(out):
        if not math.isfinite(v):
            raise ValueError(f'{topic}.{field}[{i}] is {v}')
    return out


def axis_order(field: str, names: Sequence[str], axes: Sequence[str]) -> list[int]:
    """Indices of ``axes`` in a message's ``names``; ValueError naming ``field``
    (``topic.field``) and the names if they are not exactly the axes."""
    names = list(names)
    if sorted(names) != sorted(axes) or len(set(names)) != len(names):
        raise ValueError(f'{field} is {names}, expected the axes {list(axes)}')
    return [names.index(a) for a in axes]


def stamp_to_sec(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float, msg_type):
    """A builtin_interfaces Time for ``t`` seconds, exact for integer nanoseconds."""
    ns = int(round(t * 1e9))
    return msg_type(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def status(node: Node, name: str, level: int, message: str,
           values: Iterable[tuple[str, Any]]) -> DiagnosticArray:
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    # the fully qualified name and the namespace tell tables apart (/table1/plant ...)
    arr.status = [DiagnosticStatus(level=bytes([level]),
                                   name=f'{node.get_fully_qualified_name()}: {name}',
                                   message=message,
                                   hardware_id=f'{PACKAGE}:{node.get_namespace()}',
                                   values=[KeyValue(key=k, value=str(v)) for k, v in values])]
    return arr


#: DiagnosticStatus levels as integers (the message field takes one byte).
OK, WARN, ERROR = 0, 1, 2


class _CountingPublisher:
    """Delegates to an rclpy Publisher and counts what it publishes."""

    __slots__ = ('_pub', '_counts', '_topic')

    def __init__(self, pub, counts) -> None:
        self._pub, self._counts, self._topic = pub, counts, pub.topic_name

    def publish(self, msg) -> None:
        self._pub.publish(msg)
        self._counts[self._topic] += 1

    def __getattr__(self, name):
        return getattr(self._pub, name)


class _Feeddrive:
    """What :class:`FeeddriveNode` and :class:`FeeddriveLifecycleNode` add to rclpy's nodes.

    Refused parameter updates always name the parameter and value.

    rclpy's own type and range checks answer e.g. "Wrong parameter type, expected
    'Type.DOUBLE' got 'Type.STRING'" without saying which parameter; this class
    prefixes such reasons with the parameter and the refused value.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # declared first, before the node's own parameter callbacks exist (declaring later
        # would run them: a controller rebuilt, a reference published again)
        self.declare_parameter('unknown_parameters', 'error', descriptor(
            'what to do with a parameter this node did not declare: error (exit 2) | warn | '
            'ignore (for params files shared by several nodes)', read_only=True))

    @staticmethod
    def _named(params, result) -> SetParametersResult:
        if result.successful or any(p.name in result.reason for p in params):
            return result
        what = ', '.join(f"'{p.name}' = {p.value!r}" for p in params)
        return SetParametersResult(successful=False, reason=f'{what} refused: {result.reason}')

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        """A publisher whose ``publish`` calls are counted per topic (``publish_counts``)."""
        pub = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        if not hasattr(self, 'publish_counts'):
            self.publish_counts: Counter[str] = Counter()
        return _CountingPublisher(pub, self.publish_counts)

    def destroy_node(self):
        # let reliable subscribers (a recorder) acknowledge the last messages first
        from rclpy.duration import Duration
        until = time.monotonic() + 0.5          # in all: a signal is honoured within 1 s
        for pub in list(self.publishers):
            left = until - time.monotonic()
            if left <= 0:
                break
            try:
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # noqa: BLE001 - the context may already be shut down
                break
        counts = getattr(self, 'publish_counts', None)
        if counts:
            print(f'[{self.get_name()}] published: ' + ', '.join(
                f'{t} {n}' for t, n in sorted(counts.items())), file=sys.stderr, flush=True)
        return super().destroy_node()

    def _p(self, name: str, changes: dict | None = None):
        """Parameter ``name``: its proposed new value in ``changes``, else the current one."""
        if changes and name in changes:
            return changes[name]
        return self.get_parameter(name).value

    def set_parameters(self, parameter_list):
        results = super().set_parameters(parameter_list)
        return [self._named([p], r) for p, r in zip(parameter_list, results)]

    def set_parameters_atomically(self, parameter_list):
        return self._named(parameter_list, super().set_parameters_atomically(parameter_list))


class FeeddriveNode(_Feeddrive, Node):
    """A plain node with the :class:`_Feeddrive` behaviour."""


class FeeddriveLifecycleNode(_Feeddrive, LifecycleNode):
    """A managed (lifecycle) node with the :class:`_Feeddrive` behaviour."""


def validating(check: Callable[[dict[str, Any]], None]):
    """Wrap ``check(changes)`` into an on-set-parameters callback.

    ``check`` raises ConfigError/ValueError to refuse; the reason names the
    parameter and value and the old values stay.
    """
    def callback(params) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        try:
            check(changes)
        except (ConfigError, ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)
    return callback


_INTERRUPTIBLE = [0]


class interruptible:
    """``with interruptible():`` SIGINT/SIGTERM raise KeyboardInterrupt in the block (main
    thread) instead of only asking the spin loop of :func:`run_node` to stop: for work
    that can run longer than the 1 s a node has to honour a signal (node construction,
    building a large reference)."""

    def __enter__(self):
        _INTERRUPTIBLE[0] += 1
        return self

    def __exit__(self, *exc) -> None:
        _INTERRUPTIBLE[0] -= 1


def run_node(factory: Callable[..., Node], name: str, args=None) -> int:
    """The ``main()`` body of every node (demo_nodes_py pattern).

    Returns the process exit code: 0 after a clean shutdown, 2 when the start-up
    configuration is invalid (the message names the parameter and value).
    """
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    try:
        files = params_files_from_args(args)
        from ..io.axis_yaml import load_axis_file
        for path in files:                  # before rcl parses them: errors name file and key
            load_axis_file(path, require=False)
        # SIGINT/SIGTERM end the loop below instead of shutting the context down at once,
        # so destroy_node still can flush a bag and wait for the last acknowledgements
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        stop = []

        def on_signal(*_):
            stop.append(True)
            if _INTERRUPTIBLE[0]:
                raise KeyboardInterrupt
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, on_signal)
        # a node whose construction may take long (a large reference) is ended by a
        # signal at once; the others finish it first (a recorder closes its bag)
        with interruptible() if getattr(factory, 'interruptible_start', False) else \
                contextlib.nullcontext():
            node = factory(params_files=files)
        try:
            check_unknown_parameters(node, files)
        except BaseException:
            node.destroy_node()
            raise
    except STARTUP_ERRORS as exc:
        print(f'[{name}] invalid configuration: {exc}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        rclpy.try_shutdown()
        return 0
    except Exception as exc:  # noqa: BLE001 - e.g. malformed --ros-args: one clear line
        print(f'[{name}] cannot start: {type(exc).__name__}: {exc}', file=sys.stderr,
              flush=True)
        rclpy.try_shutdown()
        return 2
    code = 0
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not stop and not getattr(node, 'should_exit', False):
            executor.spin_once(timeout_sec=0.1)
        if stop and rclpy.ok():
            # messages DDS already took in are still handed to their callbacks (a
            # recorder stopped by a signal keeps everything received before the stop)
            drain_until = time.monotonic() + getattr(node, 'drain_on_stop', 0.3)
            while time.monotonic() < drain_until:
                executor.spin_once(timeout_sec=0.02)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        code = getattr(node, 'exit_code', 0)
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def domain_env(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment that keeps DDS discovery on this machine, in ``domain_id``."""
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    return env


class LoopEvents:
    """What a wall-clock loop thread has to say, logged from the executor (the thread never
    logs): the events it queued, its loop's once-only rate report, its failure (once), and
    the loop's part of the node's diagnostics (:meth:`status`).

    Parameters
    ----------
    who : str
        The loop's name in messages (``control``, ``plant``).
    maxlen : int
        Queued events kept; older ones are dropped when the executor falls behind.
    """

    def __init__(self, who: str, maxlen: int = 100) -> None:
        self.who = who
        self.queue: deque = deque(maxlen=maxlen)
        self.failure_logged = False

    def post(self, level: int, text: str) -> None:
        """From the loop thread: ``level`` 20 (info) or 40 (error)."""
        self.queue.append((level, text))

    def drain(self, logger, loop=None, thread=None) -> None:
        """Log the queued events, ``loop``'s rate report and ``thread``'s failure."""
        while self.queue:
            level, text = self.queue.popleft()
            if level >= 40:                  # one call site per severity (rclpy's rule)
                logger.error(text)
            else:
                logger.info(text)
        if loop is not None:
            report = loop.take_report()
            if report:
                logger.warning(report)
        self.log_failure(logger, thread)

    def failure_text(self, thread) -> str:
        return f'{self.who} loop thread failed: {thread.error!r}'

    def log_failure(self, logger, thread) -> None:
        """Log ``thread``'s exception, once."""
        if thread is not None and thread.error is not None and not self.failure_logged:
            self.failure_logged = True
            logger.error(self.failure_text(thread))

    def status(self, thread, loop, level: int, text: str) -> tuple[int, str, list]:
        """Diagnostics of the loop: ``loop``'s window figures with ``thread``'s scheduler;
        ERROR if the thread failed, WARN if the rate is not held, else ``level, text``."""
        values = [('scheduler', thread.scheduler)] + loop.window()
        if thread.error is not None:
            level, text = ERROR, self.failure_text(thread)
        elif level == OK and loop.rate_held is False:
            level, text = WARN, (f'rate not held: {loop.measured_rate:.1f} Hz measured for '
                                 f'{1e9 / loop.period_ns:.1f} Hz requested')
        return level, text, values


def publisher_conflict(node: Node, topic: str, own: bool) -> str | None:
    """A text naming the nodes that publish ``topic`` (fully qualified, after remapping)
    beside the one expected: ``own`` true if ``node`` itself is that publisher, else
    one publisher (a plant, a controller) is expected. None when there is no other.

    Two tables on one network without namespaces meet on the same topics; nothing else
    tells the controller that its samples come from two plants."""
    n = node.count_publishers(topic)
    if n <= 1:
        return None
    names = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                   for i in node.get_publishers_info_by_topic(topic))
    if own and node.get_fully_qualified_name() in names:
        names.remove(node.get_fully_qualified_name())
        who = 'besides this node'
    else:
        who = 'where one is expected'
    if not names:
        return None
    return (f'{topic} has {n} publishers; {who}: {", ".join(names)} (two tables on one '
            'network? run each in its own namespace, with /clock remapped)')


def check_publishers(node: Node, checks, lockstep: bool) -> None:
    """Set ``node.conflict`` from :func:`publisher_conflict` over ``checks`` ((topic, own)
    pairs): the ERROR text, or None; each change is logged once."""
    texts = [t for t in (publisher_conflict(node, topic, own) for topic, own in checks) if t]
    conflict = '; '.join(texts) or None
    if conflict != node.conflict:
        if conflict:
            node.get_logger().error(conflict + (': not stepping (lockstep)' if lockstep else ''))
        else:
            node.get_logger().info('one publisher per topic again')
        node.conflict = conflict
