"""The CiA 402 master against simulated drives, through real CANopen frames on python-can's
virtual bus: configuration, the SYNC cycle, fault detection latencies in cycles, and bad
input (EDS, node id, SDO abort, CST refused)."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from canopen.sdo import SdoAbortedError

from feeddrive_ros.core.cia402 import DriveScaling, State
from feeddrive_ros.core.errors import ConfigError
from feeddrive_ros.core.friction import FrictionMap
from feeddrive_ros.core.plant import PlantConfig
from feeddrive_ros.core.safety import SafetyLimits
from feeddrive_ros.drives.master import (BusConfig, Cia402Backend, Cia402Config, check_ip_transport,
                                         open_network)
from feeddrive_ros.drives.simulated import SimulatedDrives, default_eds
from feeddrive_ros.io.axis_yaml import config_dir, load_axis_file

T = 0.005
_CHANNELS = (f'test{k}' for k in itertools.count())
AXES = load_axis_file(config_dir() / 'axis_x.yaml') + load_axis_file(config_dir() / 'axis_y.yaml')
SCALINGS = [DriveScaling.from_axis(a) for a in AXES]


class Rig:
    """Simulated drives and the master on one virtual bus."""

    def __init__(self, scalings=SCALINGS, master_scalings=None, eds=None, supports_cst=True,
                 reference=None, limits=None, sim_clock=time.monotonic, **backend):
        channel = self.channel = next(_CHANNELS)
        self.drive_net = open_network(BusConfig('virtual', channel))
        cfg = PlantConfig(period=T, max_force=1e9)
        self.sim = SimulatedDrives(self.drive_net, scalings, [a.mass for a in AXES],
                                   FrictionMap.for_axes('gaussian', AXES), cfg,
                                   initial_position=[0.01, -0.02], supports_cst=supports_cst,
                                   clock=sim_clock)
        self.sim.boot()
        self.feedback = []
        self.faults = []
        self.limits = limits or SafetyLimits(
            period=T, pdo_timeout_cycles=3, heartbeat_timeout=0.1, command_timeout_periods=10,
            following_error_limit=[s.following_error_limit for s in SCALINGS])
        self.master = Cia402Backend(
            open_network(BusConfig('virtual', channel)), Cia402Config(
                master_scalings or scalings, eds or default_eds(), self.limits, [500.0, 500.0],
                heartbeat_period=0.02, boot_timeout=0.5, bus=BusConfig('virtual', channel),
                **{'sync_producer': 'thread', **backend}),
            on_feedback=self.feedback.append, on_fault=self.faults.append, reference=reference)

    def late(self) -> tuple[int, int]:
        """SYNCs so far sent over T/2 late by the master and handled over T/2 late by the
        drives: timing figures of the machine."""
        return self.master.late_syncs, self.sim.late_answers

    def wait(self, predicate, timeout=5.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(0.002)
        return False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self.master.links:
            self.master.cleanup()
        else:
            self.master.network.disconnect()
        self.drive_net.disconnect()


@pytest.fixture
def enabled_rig(first_undisturbed):
    """``enabled_rig(settle=0.0, **rig)``: a configured and enabled :class:`Rig` with no
    fault ``settle`` s later.

    A pause of this VM during enable or the settling time (a drive's SYNCs unanswered for
    3 cycles: pdo_timeout) gets a fresh rig (``first_undisturbed``: up to 3, else the test
    skips with what disturbed each). Disturbed means a timing figure of the run
    (:meth:`Rig.late`): a SYNC sent, or handled by the drives, over half a period late. A
    failure without one is not the machine's and fails at once."""
    def attempt(settle, rig):
        r = Rig(**rig)
        try:
            r.master.configure()
            r.master.enable()
            time.sleep(settle)
            failure = None if r.master.fault is None else f'fault {r.master.fault}'
        except ConfigError as exc:
            failure = f'{exc}'
        return r, failure

    def disturbance(run):
        r, failure = run
        if failure is None:
            return None
        (sent, handled), worst = r.late(), r.sim.worst_answer_late * 1e3
        r.close()
        if not (sent or handled):
            pytest.fail(f'{failure}, with no SYNC sent or handled late')
        return (f'{failure} ({sent} SYNCs sent and {handled} handled late, worst handled '
                f'{worst:.1f} ms late)')

    def make(settle: float = 0.0, **rig) -> Rig:
        return first_undisturbed(lambda: attempt(settle, rig), disturbance)[0]
    return make


@pytest.fixture
def rig(enabled_rig):
    r = enabled_rig()
    yield r
    r.close()


def test_configuration_writes_the_pdo_mapping_and_cst(rig):
    for d in rig.sim.drives:
        assert d.get(0x6060) == 10 and d.get(0x6061) == 10
        assert d.get(0x1600, 0) == 2 and d.get(0x1600, 1) == 0x60400010
        assert d.get(0x1600, 2) == 0x60710010 and d.get(0x1400, 2) == 255
        assert [d.get(0x1A00, s) for s in range(4)] == [3, 0x60410010, 0x60640020, 0x60770010]
        assert d.get(0x1A01, 1) == 0x606C0020 and d.get(0x1801, 2) == 1
        assert d.get(0x1017) == 20
        # supervised by the drives: the master's node id 127 and 0.5 s, quick stop
        assert d.get(0x1016, 1) == (127 << 16) | 500 and d.get(0x6007) == 3
        assert d.get(0x6072) == math.ceil(500.0 / d.scaling.newtons_per_permille)
        assert d.node.nmt.state == 'OPERATIONAL'
    assert rig.master.states == [State.OPERATION_ENABLED] * 2 == rig.sim.states
    # the quantiser saturates where the drive does (max torque 0x6072)
    limits = [d.get(0x6072) for d in rig.sim.drives]
    assert list(rig.master.quantiser.hi) == limits == [-v for v in rig.master.quantiser.lo]


def test_every_sync_cycle_completes_and_feedback_is_in_si(rig):
    time.sleep(0.5)
    with rig.master.lock:
        syncs, complete = rig.master.syncs, rig.master.complete
        first, missed = rig.master.first_cycle, rig.master.missed_cycles
    assert missed == 0 and syncs >= 50
    assert syncs - first - 1 <= complete <= syncs - first     # the last one may be in flight
    cycles = [fb.cycle for fb in rig.feedback]
    assert cycles == list(range(cycles[0], cycles[0] + len(cycles)))  # none missing
    fb = rig.feedback[-1]
    assert fb.stamp_ns == rig.master.t0_ns + fb.cycle * int(T * 1e9)
    # the simulated table rests where it started (to the encoder count)
    np.testing.assert_allclose(fb.position, [0.01, -0.02], atol=1e-6)
    assert list(fb.effort) == [0.0, 0.0]


def test_force_command_becomes_target_torque_and_torque_actual(enabled_rig):
    # plain rounding (noise shaping off): every cycle the nearest per mille
    with enabled_rig(noise_shaping_order=0) as rig:
        f = 10.0
        for _ in range(40):
            fb = rig.feedback[-1]
            rig.master.command([f, -f], fb.stamp_ns)
            time.sleep(T)
        n = SCALINGS[0].newtons_per_permille
        expect = round(f / n) * n                          # one per mille of rated torque
        assert rig.wait(lambda: np.allclose(rig.feedback[-1].effort, [expect, -expect]))
        assert rig.sim.drives[0].get(0x6071) == round(f / n)
        assert rig.feedback[-1].velocity[0] > 0 > rig.feedback[-1].velocity[1]


# supervision limits wide enough that a pause of this VM latches nothing in a test that is
# about something else
WIDE = SafetyLimits(period=T, pdo_timeout_cycles=20, heartbeat_timeout=1.0,
                    command_timeout_periods=40,
                    following_error_limit=[s.following_error_limit for s in SCALINGS])


def test_noise_shaped_target_torque_averages_the_force(enabled_rig):
    with enabled_rig(limits=WIDE) as rig:
        _noise_shaped(rig)


def _noise_shaped(rig):
    # the default (first-order error feedback): the per mille alternates between the two
    # neighbours of f / n so that the torque actual the drives applied averages f
    f = 10.0
    n = SCALINGS[0].newtons_per_permille
    seen = {}
    for _ in range(120):
        fb = rig.feedback[-1]
        rig.master.command([f, -f], fb.stamp_ns)
        seen[fb.cycle] = rig.master.command_units[0]
        time.sleep(T)
    units = np.array(list(seen.values()), dtype=float)
    assert set(units) == {12.0, 13.0}                      # f / n = 12.53
    assert abs(units.mean() - f / n) <= 1.0 / len(units) + 1e-9
    effort = np.array([fb.effort[0] for fb in rig.feedback[-100:]])
    assert set(np.round(effort / n)) <= {12.0, 13.0} and len(set(effort)) == 2
    # saturation (beyond the max torque 0x6072) clips and resets the residual
    fb = rig.feedback[-1]
    rig.master.command([1000.0, -1000.0], fb.stamp_ns)
    limit = rig.sim.drives[0].get(0x6072)
    assert rig.master.command_units == [limit, -limit]
    assert np.all(rig.master.quantiser.error == 0.0)
    assert rig.wait(lambda: rig.feedback[-1].cycle > fb.cycle)
    rig.master.command([f, -f], rig.feedback[-1].stamp_ns)
    assert rig.master.command_units == [13, -13]           # f / n = 12.53, nothing carried
    # a fault is the safe state: zero torque and no residual carried into the restart
    rig.sim.inject(0, 'fault')
    assert rig.wait(lambda: rig.master.fault is not None)
    assert np.all(rig.master.quantiser.error == 0.0) and rig.master.command_units == [0, 0]
    rig.master.command([f, -f], rig.feedback[-1].stamp_ns)
    assert np.all(rig.master.quantiser.error == 0.0) and rig.master.command_units == [0, 0]


class Streamer:
    """A controller stand-in: answers the newest sample with ``force`` every T/2."""

    def __init__(self, rig, force=(20.0, -20.0)):
        import threading
        self.rig, self.force, self.stop = rig, force, threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        time.sleep(0.1)

    def _run(self):
        while not self.stop.is_set():
            self.rig.master.command(list(self.force), self.rig.feedback[-1].stamp_ns)
            time.sleep(T / 2)

    def close(self):
        self.stop.set()
        self.thread.join()


OFF = (State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED, State.FAULT)


def _latency(rig, inject, kind, bound, since=None, lowest=0, stream=True):
    """Cycles from injection (or from ``since()``, read once the fault latched) to the
    latched fault, with force commands streaming (unless ``stream`` is False); then every
    drive that still answers must apply zero torque, be out of operation enabled, and stay
    so while the commands go on."""
    streamer = Streamer(rig) if stream else None
    try:
        if stream:
            assert all(d.applied != 0 for d in rig.sim.drives)     # torque was on
        k0 = rig.master.cycle
        inject()
        assert rig.wait(lambda: rig.master.fault is not None), f'{kind} not detected'
        fault = rig.master.fault
        assert fault.kind == kind, fault
        latency = fault.cycle - (k0 if since is None else since())
        assert lowest <= latency <= bound, \
            f'{kind} detected after {latency} cycles (bound {bound})'
        live = [d for d in rig.sim.drives if d.injected == 0]
        assert rig.wait(lambda: all(d.applied == 0 and d.state in OFF for d in live))
        time.sleep(0.2)
        assert all(d.applied == 0 and d.state in OFF for d in live)
        assert rig.master.fault is fault                              # still latched
    finally:
        if streamer:
            streamer.close()
    return latency


def _command_stream(rig, seconds):
    """Commands answering the newest sample for ``seconds``; the cycle of the sample the
    last one answered."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        fb = rig.feedback[-1]
        rig.master.command([1.0, 1.0], fb.stamp_ns)
        time.sleep(T / 2)
    return fb.cycle


def test_drive_fault_detected_within_two_cycles_and_needs_reset(rig):
    # commands keep streaming: the faulted drive must not be reset by the master itself
    lat = _latency(rig, lambda: rig.sim.inject(1, 'fault'), 'drive_fault', 2)
    assert rig.sim.states[1] is State.FAULT            # no re-enable without reset
    assert rig.sim.states[0] in (State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED)
    assert 'drive_fault' in rig.master.reset()
    assert rig.wait(lambda: rig.master.states == [State.OPERATION_ENABLED] * 2)
    assert rig.master.monitor.counts['drive_fault'] == 1 and lat <= 2


def test_pdo_loss_detected_after_the_configured_cycles(rig):
    _latency(rig, lambda: rig.sim.inject(0, 'pdo_loss'), 'pdo_timeout', 3 + 1)


def test_heartbeat_loss_detected_within_its_bound(rig):
    # counted from the cycle the last heartbeat came in (a pause of this VM between the
    # injection and that heartbeat would otherwise count against the check)
    # (no command stream: its load puts the SYNC loop behind, and a backlog adds cycles
    # whose deadlines are past; the age itself is taken at the deadlines)
    _latency(rig, lambda: rig.sim.inject(1, 'heartbeat_loss'), 'heartbeat_lost',
               math.ceil(0.1 / T) + 1, since=lambda: rig.master.links[1].heartbeat_cycle,
               stream=False)


def test_stale_command_detected_after_the_configured_periods(rig):
    last = _command_stream(rig, 0.2)          # commands flow, then the controller stops
    # counted from the sample the last command answered (a pause of this VM between that
    # command and the test's next step would otherwise count against the check): stale
    # once it is more than 10 periods old
    lat = _latency(rig, lambda: None, 'command_stale', 10 + 2, since=lambda: last,
                   lowest=10, stream=False)
    assert lat >= 10


def test_following_error_detected_in_the_cycle_it_occurs(enabled_rig):
    offset = {'v': 0.0}
    with enabled_rig(0.1, reference=lambda stamp_ns: np.array([0.01 + offset['v'], -0.02])
                     ) as r:
        # the sample in flight when the reference jumps may already show it (-1)
        _latency(r, lambda: offset.update(v=2e-3), 'following_error', 2, lowest=-1,
                 stream=False)
        assert 'x (node 1)' in str(r.master.fault)


def test_a_stalled_master_is_a_fault(enabled_rig):
    with enabled_rig(limits=SafetyLimits(period=T, stall_timeout=0.05,
                                         heartbeat_timeout=1.0)) as r:
        with r.master.lock:                       # the SYNC thread cannot run: a stall
            time.sleep(0.3)
        assert r.wait(lambda: r.master.fault is not None)
        assert r.master.fault.kind == 'sync_lost'


def test_a_lost_frame_costs_one_cycle_not_a_fault(first_undisturbed):
    # attribution by receive time, as on a real bus (the virtual bus never loses frames
    # and defaults to attribution in order). Judged on a 0.3 s window the machine did not
    # disturb: a SYNC sent over T/2 late (a pause of this VM) can cost a cycle of its own on
    # a receive-time bus, and with the lost frame three (pdo_timeout, seen in CI), so a
    # disturbed window gets a fresh rig, up to 3
    def window():
        with Rig(attribution='time') as rig:
            try:
                rig.master.configure()
                rig.master.enable()
            except ConfigError as exc:                  # a pause during enable (as in rig())
                return {'disturbed': f'enable: {exc}'}
            time.sleep(0.2)
            missed, late = rig.master.missed_cycles, rig.late()
            rig.sim.drop_frames(0, 1)
            time.sleep(0.3)
            sent, handled = (a - b for a, b in zip(rig.late(), late))
            return {'disturbed': (sent or handled) and f'{sent} late SYNCs, {handled} '
                                 f'handled late, fault {rig.master.fault}',
                    'fault': rig.master.fault, 'missed': rig.master.missed_cycles - missed,
                    'cycles': [fb.cycle for fb in rig.feedback[-40:]]}

    w = first_undisturbed(window, lambda w: w['disturbed'])
    assert w['fault'] is None
    assert w['missed'] == 1
    cycles = w['cycles']
    assert cycles == list(range(cycles[0], cycles[0] + 40))           # in step again


def test_a_lagging_drive_keeps_its_cycles_in_order(enabled_rig, first_undisturbed):
    # on the virtual bus frames are matched in order: drives that answer two SYNCs late
    # (their thread blocked, the SYNCs queued) lose no cycle and keep their stamps. The
    # margin to the 3-cycle PDO timeout is 0.8 T (4 ms), which a pause of this VM can take
    # (pdo_timeout seen here), so a window the machine disturbed gets a fresh rig, up to 3:
    # the hold overslept by T/2, the master sent a SYNC over T/2 late during it (then the
    # SYNCs queued behind the hold are fewer and waited less), or the drives were still
    # over T/2 behind after it
    def window():
        with enabled_rig() as rig:
            assert rig.master.attribution == 'order'
            time.sleep(0.1)
            before, sent = rig.sim.late_answers, rig.master.late_syncs
            t0 = time.monotonic()
            with rig.sim.lock:
                time.sleep(2.2 * T)
                sent = rig.master.late_syncs - sent
            hold = time.monotonic() - t0
            time.sleep(0.2)
            behind = rig.sim.worst_answer_late - hold
            disturbed = (hold > 2.7 * T or sent or behind > 0.5 * T) and (
                f'hold {hold * 1e3:.1f} ms, {sent} late SYNCs in it, drives '
                f'{behind * 1e3:.1f} ms behind after it, fault {rig.master.fault}')
            return {'disturbed': disturbed, 'missed': rig.master.missed_cycles,
                    'fault': rig.master.fault, 'late_answers': rig.sim.late_answers - before,
                    'worst': rig.sim.worst_answer_late,
                    'cycles': [fb.cycle for fb in rig.feedback]}

    w = first_undisturbed(window, lambda w: w['disturbed'])
    assert w['missed'] == 0 and w['fault'] is None
    # the drives' own lateness figure saw it: the SYNC that came during the hold waited
    # at least 2.2 T - T for the lock
    assert w['late_answers'] > 0 and w['worst'] >= 1.2 * T
    cycles = w['cycles']
    assert cycles == list(range(cycles[0], cycles[0] + len(cycles)))


def test_reset_while_disabled_clears_a_drive_fault(rig):
    rig.sim.inject(0, 'fault')
    assert rig.wait(lambda: rig.master.fault is not None)
    rig.master.disable()                                  # deactivate: power off
    assert rig.wait(lambda: rig.sim.states == [State.FAULT, State.SWITCH_ON_DISABLED])
    assert 'drive_fault' in rig.master.reset()
    assert rig.wait(lambda: rig.sim.states[0] is State.SWITCH_ON_DISABLED)
    time.sleep(0.3)                                       # beyond the reset grace window
    assert rig.master.fault is None
    rig.master.enable()
    assert rig.master.states == [State.OPERATION_ENABLED] * 2


def test_supervision_goes_on_after_a_reset(rig):
    rig.sim.inject(0, 'pdo_loss')
    assert rig.wait(lambda: rig.master.fault is not None)
    assert rig.master.fault.kind == 'pdo_timeout'
    k = rig.master.cycle
    rig.master.reset()                                     # the drive is still silent
    assert rig.wait(lambda: rig.master.fault is not None)
    assert rig.master.fault.kind == 'pdo_timeout' and rig.master.fault.cycle - k <= 3 + 2


def test_a_drive_leaving_operational_is_a_fault(enabled_rig):
    # its TPDOs stop too: a PDO timeout longer than the heartbeat period lets the
    # heartbeat's NMT state be the one reported
    with enabled_rig(limits=SafetyLimits(period=T, pdo_timeout_cycles=50,
                                         heartbeat_timeout=0.5)) as r:
        r.sim.drives[1].node.nmt.send_command(128)          # drops to pre-operational
        assert r.wait(lambda: r.master.fault is not None)
        assert r.master.fault.kind == 'drive_fault'
        assert 'pre-operational' in r.master.fault.detail
        assert 'y (node 2)' in str(r.master.fault)


# --- bad input ---------------------------------------------------------------------
def test_missing_eds_names_the_file(tmp_path):
    with Rig(eds=tmp_path / 'nope.eds') as r:
        with pytest.raises(ConfigError, match="can.eds.*not a file.*nope.eds"):
            r.master.configure()


def test_malformed_eds_names_the_file_and_object(tmp_path):
    bad = tmp_path / 'bad.eds'
    bad.write_text('[1000\nParameterName=x\n')
    with Rig(eds=bad) as r:
        with pytest.raises(ConfigError, match='not a readable EDS.*bad.eds'):
            r.master.configure()
    lacking = tmp_path / 'lacking.eds'
    text = default_eds().read_text()
    lacking.write_text(text.replace('[6071]', '[5071]'))
    with Rig(eds=lacking) as r:
        with pytest.raises(ConfigError, match='no object 0x6071 \\(target torque\\)'):
            r.master.configure()


def test_unreachable_node_id_is_named():
    wrong = [SCALINGS[0], DriveScaling('y', 9, 4e7, 1.27, 0.79796, 1e-3)]
    with Rig(master_scalings=wrong) as r:
        with pytest.raises(ConfigError, match='y.drive.node_id.*drive y \\(node 9\\) sent no '
                           'boot-up message'):
            r.master.configure()


def test_sdo_abort_names_node_and_object():
    def refuse(index, subindex, od, data):
        if index == 0x6072:
            raise SdoAbortedError(0x06090031)     # value too high
    with Rig() as r:
        r.sim.drives[1].node.add_write_callback(refuse)
        with pytest.raises(ConfigError, match='drive y \\(node 2\\): SDO write of 0x6072 '
                           '\\(Max torque\\) aborted with 0x06090031'):
            r.master.configure()


def test_drive_without_cst_is_refused():
    with Rig(supports_cst=[True, False]) as r:
        with pytest.raises(ConfigError, match='drive y \\(node 2\\).*0x6502.*no cyclic '
                           'synchronous torque'):
            r.master.configure()


def test_drive_refusing_mode_10_is_refused():
    with Rig() as r:
        d = r.sim.drives[0]
        d._set(0x6502, 0x380)                       # claims CST, then aborts the write
        d.supports_cst = False
        with pytest.raises(ConfigError, match='drive x \\(node 1\\) refuses cyclic synchronous '
                           'torque mode.*0x6060.*aborted with 0x06090030'):
            r.master.configure()


def test_rated_torque_mismatch_names_the_yaml_key():
    other = [DriveScaling('x', 1, 4e7, 2.0, 0.79796, 1e-3), SCALINGS[1]]
    with Rig(master_scalings=other) as r:
        with pytest.raises(ConfigError, match='x.drive.rated_torque.*reports motor rated '
                           'torque 0x6076 = 1.27 N m'):
            r.master.configure()


def test_can_over_ip_is_refused_outside_a_private_namespace():
    with pytest.raises(ConfigError, match='can.interface.*eth0.*unshare'):
        check_ip_transport('udp_multicast', ['lo', 'eth0'])
    check_ip_transport('udp_multicast', ['lo'])                # only lo: allowed
    check_ip_transport('socketcan', ['lo', 'eth0'])
    import socket
    if any(name != 'lo' for _, name in socket.if_nameindex()):
        with pytest.raises(ConfigError, match='can.interface'):
            open_network(BusConfig('udp_multicast', '239.74.163.2'))


def test_drive_in_another_process_over_udp_multicast_in_a_private_namespace():
    """``drive_sim`` as a process of its own, the master here, CAN frames as UDP multicast
    on the loopback of a private network namespace (nothing reaches a real network)."""
    import json
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    if shutil.which('unshare') is None or subprocess.run(
            ['unshare', '-rn', 'true'], capture_output=True).returncode != 0:
        pytest.skip('no unprivileged network namespaces here (unshare -rn)')
    script = Path(__file__).with_name('netns_loop.py')
    r = subprocess.run(['unshare', '-rn', 'sh', '-c', 'ip link set lo up && ip route add '
                        f'224.0.0.0/4 dev lo && exec {sys.executable} {script}'],
                       capture_output=True, text=True, timeout=120,
                       cwd=Path(__file__).resolve().parents[2])
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out['enabled'] == ['OPERATION_ENABLED'] * 2
    n = SCALINGS[0].newtons_per_permille
    np.testing.assert_allclose(out['effort'], [round(5 / n) * n, -round(5 / n) * n])
    assert out['velocity'][0] > 0 > out['velocity'][1]
    assert out['fault'] == 'drive_fault' and 0 <= out['fault_latency'] <= 2
    # the other process received and answered every SYNC; the master completed the cycles
    # (an answer that a loaded process sends only after the next SYNC counts to that one:
    # frames belong to the newest SYNC sent before they arrive, as with real drives)
    # each sample answered is a SYNC cycle of its own, and the loop closed for about a
    # second. (The count was checked as > 200: with simulated drives the master waits for
    # each answer, so it is paced by this process's 200 commands and came to 205-207 here,
    # 200 in a CI run on a busy machine.)
    assert out['syncs'] >= out['samples_answered'] >= 100
    assert out['complete'] >= out['syncs'] - out['first'] - 10
    assert out['missed'] <= 10
    assert out['drive_sim'] == f'[drive_sim] answered {out["syncs"]} SYNCs'
    assert out['drive_sim_exit'] == 0


# --- supervision of the master by the drives -----------------------------------------
class FakeClock:
    """The drives' heartbeat-consumer clock, advanced by the test."""

    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


def _heard(rig, drive=0):
    return rig.sim.drives[drive].consumer.last.get(127)


def test_drives_quick_stop_when_the_master_heartbeat_stops(enabled_rig):
    clock = FakeClock()
    with enabled_rig(sim_clock=clock, master_heartbeat_period=0.01, limits=WIDE) as rig:
        assert rig.wait(lambda: _heard(rig) == clock.t)      # monitoring started
        streamer = Streamer(rig)
        try:
            assert rig.wait(lambda: all(d.applied != 0 for d in rig.sim.drives))
            # the master alive: time moves on by less than the consumer time per heartbeat
            for _ in range(5):
                clock.t += 0.4
                assert rig.wait(lambda: _heard(rig) == clock.t and _heard(rig, 1) == clock.t)
                assert rig.sim.check_heartbeats(clock.t + 0.45) == []
            # the master's heartbeat stops (as when its process dies)
            rig.master._stop_heartbeat()
            last = _heard(rig)
            assert rig.sim.check_heartbeats(last + 0.499) == []
            events = rig.sim.check_heartbeats(last + 0.501)
        finally:
            streamer.close()
        assert [(e['axis'], e['node'], e['after']) for e in events] == \
            [('x', 127, 'QUICK_STOP_ACTIVE'), ('y', 127, 'QUICK_STOP_ACTIVE')]
        assert rig.sim.states == [State.QUICK_STOP_ACTIVE] * 2
        assert all(d.get(0x603F) == 0x8130 for d in rig.sim.drives)
        assert rig.sim.check_heartbeats(last + 5.0) == []     # reported once
        # the zero torque acts from the next SYNC; the master heard the EMCY 0x8130
        assert rig.wait(lambda: all(d.applied == 0 for d in rig.sim.drives))
        assert rig.wait(lambda: rig.master.fault is not None)
        assert rig.master.fault.kind == 'drive_fault' and '0x8130' in rig.master.fault.detail


def test_abort_connection_option_selects_the_reaction(enabled_rig):
    clock = FakeClock()
    with enabled_rig(sim_clock=clock, master_heartbeat_period=0.01,
                     abort_connection_option=1, limits=WIDE) as rig:
        assert all(d.get(0x6007) == 1 for d in rig.sim.drives)
        assert rig.wait(lambda: _heard(rig) == clock.t)
        rig.master._stop_heartbeat()
        rig.sim.check_heartbeats(_heard(rig) + 0.6)
        assert rig.wait(lambda: rig.sim.states == [State.FAULT] * 2)


def test_a_new_master_recovers_a_stopped_drive_only_through_reset(enabled_rig):
    clock = FakeClock()
    with enabled_rig(sim_clock=clock, master_heartbeat_period=0.01, limits=WIDE) as rig:
        assert rig.wait(lambda: _heard(rig) == clock.t)
        rig.master._stop_heartbeat()
        rig.master.stop()                                     # the old master is gone
        rig.sim.check_heartbeats(_heard(rig) + 0.6)
        assert rig.sim.states == [State.QUICK_STOP_ACTIVE] * 2
        rig.master.network.disconnect()
        rig.master.links = []
        # the restarted master: configured and enabled, the drives stay off
        faults = []
        new = Cia402Backend(open_network(BusConfig('virtual', rig.channel)), Cia402Config(
            SCALINGS, default_eds(), rig.limits, [500.0, 500.0], heartbeat_period=0.02,
            boot_timeout=0.5), on_fault=faults.append)
        rig.master = new
        new.configure()
        assert new.fault is not None and new.fault.kind == 'drive_fault'
        assert '0x8130' in new.fault.detail and 'quick stop active' in new.fault.detail
        assert [f.kind for f in faults] == ['drive_fault']
        new.enable()                                          # returns: the fault is latched
        time.sleep(0.2)
        assert all(st is not State.OPERATION_ENABLED for st in rig.sim.states)
        assert all(d.applied == 0 for d in rig.sim.drives)
        # the consumers watch the new master again (configured anew after reset comm.)
        assert all(d.get(0x1016, 1) == (127 << 16) | 500 for d in rig.sim.drives)
        assert 'drive_fault' in new.reset()
        assert rig.wait(lambda: rig.sim.states == [State.OPERATION_ENABLED] * 2)
        assert new.fault is None and all(d.get(0x603F) == 0 for d in rig.sim.drives)


def test_an_orderly_stop_is_no_consumer_event(rig):
    assert rig.wait(lambda: _heard(rig) is not None)
    rig.master.disable()
    rig.master.cleanup()
    assert all(d.get(0x1016, 1) == 0 for d in rig.sim.drives)   # switched off first
    assert rig.sim.check_heartbeats(time.monotonic() + 10.0) == []


def _without(tmp_path, section):
    path = tmp_path / f'no{section}.eds'
    path.write_text(default_eds().read_text().replace(f'[{section}', '[2F00'))
    return path


@pytest.mark.parametrize('index, name', [('1016', 'consumer heartbeat time'),
                                         ('6007', 'abort connection option code')])
def test_eds_without_master_supervision_objects_is_refused(tmp_path, index, name):
    eds = _without(tmp_path, index)
    with Rig(eds=eds) as r:
        with pytest.raises(ConfigError, match=f"'can.eds' has no object 0x{index} \\({name}\\)"
                           ".*can.master_supervision:=false.*" + eds.name):
            r.master.configure()
    # opting out explicitly: accepted, and the drives' consumers are left alone
    with Rig(eds=eds, master_supervision=False) as r:
        r.master.configure()
        assert all(d.get(0x1016, 1) == 0 and d.get(0x6007) == 1 for d in r.sim.drives)


@pytest.mark.parametrize('kw, match', [
    ({'master_node_id': 2}, "'can.master_node_id' must be an integer 1-127 that no drive"),
    ({'master_heartbeat_timeout': 0.05, 'master_heartbeat_period': 0.1},
     "'can.master_heartbeat_timeout' must be longer than can.master_heartbeat_period"),
    ({'abort_connection_option': 5}, "'can.abort_connection_option' must be one of"),
    ({'master_heartbeat_period': 0.0}, "'can.master_heartbeat_period' must be"),
])
def test_bad_master_supervision_values_are_named(kw, match):
    with pytest.raises(ConfigError, match=match):
        Rig(**kw).close()


def test_a_drive_refusing_the_consumer_entry_is_named():
    def refuse(index, subindex, od, data):
        if index == 0x1016:
            raise SdoAbortedError(0x06090030)
    with Rig() as r:
        r.sim.drives[0].node.add_write_callback(refuse)
        with pytest.raises(ConfigError, match='drive x \\(node 1\\): SDO write of 0x1016:01 '
                           '.*aborted with 0x06090030'):
            r.master.configure()


def test_drives_stop_when_the_master_process_is_killed_and_wait_for_reset(node_env):
    """``drive_sim`` in a process of its own, the ``plant`` node as master in another, CAN
    frames as UDP multicast on the loopback of a private network namespace
    (``netns_heartbeat.py``): SIGKILL of the master -> EMCY 0x8130 and quick stop within
    the consumer time (0.3 s); a restarted master leaves the drives off until ``~/reset``;
    an orderly stop is no consumer event."""
    import json
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).with_name('netns_heartbeat.py')
    r = subprocess.run(['unshare', '-rn', 'sh', '-c', 'ip link set lo up && ip route add '
                        f'224.0.0.0/4 dev lo && exec {sys.executable} {script}'],
                       capture_output=True, text=True, timeout=150, env=node_env,
                       cwd=Path(__file__).resolve().parents[2])
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out['first_enabled'] and out['master_heartbeats'] >= 3
    # plant #1 had SYNC from a process of its own: it stopped with the master
    assert out['syncs_before_kill'] > 20 and out['syncs_from_0.2_s_after_kill'] == 0
    # both drives: EMCY 0x8130 no earlier than the consumer time after the master's last
    # heartbeat on the bus, and not much later (the drives check every 2 ms)
    assert out['emcy'], out
    for node, dt in out['emcy_after_last_heartbeat'].items():
        assert 0.3 <= dt <= 0.3 + 0.25, (node, dt)
    assert len(out['drive_sim']) == 2 and all(
        'EMCY 0x8130, 0x6007 = 3: OPERATION_ENABLED -> QUICK_STOP_ACTIVE' in ln
        for ln in out['drive_sim']), out['drive_sim']
    for node in ('1', '2'):
        assert out['after_kill'][node] == {'state': 'QUICK_STOP_ACTIVE', 'error_code': 0x8130,
                                           'target_torque': 0}
    # the restarted master: active, the drives answering SYNC but never enabled before
    # ~/reset; enabled after it
    assert out['second_active'] and out['second_tpdos']
    assert all('OPERATION_ENABLED' not in s for s in out['states_before_reset'].values()), out
    assert 'found at configure in quick stop active' in out['fault_logged'][0]
    assert out['service'] and 'drive_fault' in out['reset_answer']
    assert out['enabled_after_reset']
    assert out['second_exit'] == 0 and out['emcy_after_orderly_stop'] == 0
    assert out['drive_sim_exit'] == 0


def test_sync_from_a_process_of_its_own_is_not_held_up_by_the_master_interpreter():
    """``netns_sync.py``: the master holds its GIL for a few hundred ms (one long C call);
    SYNC from the master's thread, or from python-can's thread-based periodic task (the
    one udp_multicast gets), waits for it; SYNC from a process of its own does not. Every
    cycle is matched to its SYNC all the same."""
    import json
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).with_name('netns_sync.py')
    r = subprocess.run(['unshare', '-rn', 'sh', '-c', 'ip link set lo up && ip route add '
                        f'224.0.0.0/4 dev lo && exec {sys.executable} {script}'],
                       capture_output=True, text=True, timeout=120,
                       cwd=Path(__file__).resolve().parents[2])
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    for producer, run in out.items():
        assert run['hold_s'] >= 0.08, (producer, run)              # a real pause
        assert run['fault'] is None and run['syncs_after_cleanup'] == 0, run
        assert run['samples'] >= 60, run
    for producer in ('thread', 'process'):
        # (python-can's thread-based task catches up with a burst of back-to-back SYNCs
        # after the pause, more than the drives can answer in between: cycles are lost)
        run = out[producer]
        assert run['missed'] == 0 and run['consecutive'], (producer, run)
    for producer in ('thread', 'periodic'):                        # in the interpreter
        run = out[producer]
        assert run['max_gap_s'] >= 0.8 * run['hold_s'], (producer, run)
    run = out['process']
    # judged against the hold of the same run (an interpreter's SYNC waits >= 0.8 of it)
    assert run['max_gap_s'] < 0.5 * run['hold_s'], run
    assert run['syncs_during_hold'] >= 0.5 * run['hold_s'] / T, run
