"""Run inside a private network namespace (``unshare -rn``, only ``lo``): does a pause of
the master's interpreter delay SYNC?

``drive_sim`` runs as a process of its own; the master (this process) holds the GIL for a
few hundred milliseconds (one long C call, ``sum(range(n))``, which never lets another
thread run) once with each SYNC producer: ``thread`` (the master's own thread),
``periodic`` (python-can's send_periodic: on udp_multicast its thread-based task, in this
process) and ``process`` (a process of its own). A listener bus records every SYNC with its kernel
receive timestamp (taken while this process is paused, read afterwards).

Prints one JSON line: per producer the hold's length, the largest gap between SYNCs around
it, the SYNCs received during it, the master's fault and cycle counts.
"""

from __future__ import annotations

import json
import sys
import time

import can

from feeddrive_ros.core.cia402 import DriveScaling
from feeddrive_ros.core.safety import SafetyLimits
from feeddrive_ros.drives.drive_sim import DriveSimProcess
from feeddrive_ros.drives.master import (
    BusConfig,
    Cia402Backend,
    Cia402Config,
    enlarge_receive_buffer,
    open_network,
)
from feeddrive_ros.drives.simulated import default_eds
from feeddrive_ros.io.axis_yaml import config_dir, load_axis_file

T = 0.005
CHANNEL = '239.74.163.2'
HOLD_N = int(sys.argv[1]) if len(sys.argv) > 1 else 12_000_000
axes = load_axis_file(config_dir() / 'axis_x.yaml') + load_axis_file(config_dir() / 'axis_y.yaml')
scalings = [DriveScaling.from_axis(a) for a in axes]
syncs: list[float] = []


class Collect(can.Listener):
    def on_message_received(self, msg):
        if msg.arbitration_id == 0x80:
            syncs.append(msg.timestamp)


drive = DriveSimProcess('--interface', 'udp_multicast', '--channel', CHANNEL)
listener = can.Bus(interface='udp_multicast', channel=CHANNEL)
enlarge_receive_buffer(listener)
notifier = can.Notifier(listener, [Collect()])
out = {}
try:
    drive.wait_ready(20)
    for producer in ('thread', 'periodic', 'process'):
        bus = BusConfig('udp_multicast', CHANNEL)
        feedback = []
        limits = SafetyLimits(period=T, heartbeat_timeout=2.0, pdo_timeout_cycles=50,
                              command_timeout_periods=1000, stall_timeout=2.0,
                              following_error_limit=[1e-3, 1e-3])
        master = Cia402Backend(open_network(bus), Cia402Config(
            scalings, default_eds(), limits, [500.0, 500.0], attribution='order',
            sync_producer=producer, bus=bus, master_heartbeat_period=0.1,
            master_heartbeat_timeout=2.0), on_feedback=feedback.append)
        master.configure()
        master.enable()
        time.sleep(0.3)
        t0 = time.time()
        sum(range(HOLD_N))                  # the GIL held: no other thread of this process
        t1 = time.time()
        time.sleep(0.3)
        window = [t for t in syncs if t0 - 0.05 <= t <= t1 + 0.05]
        gaps = [b - a for a, b in zip(window, window[1:])]
        master.disable()
        cycles = [fb.cycle for fb in feedback]
        out[producer] = {
            'hold_s': t1 - t0, 'max_gap_s': max(gaps) if gaps else None,
            'syncs_during_hold': sum(1 for t in syncs if t0 < t < t1),
            'fault': str(master.fault) if master.fault else None,
            'missed': master.missed_cycles,
            'consecutive': cycles == list(range(cycles[0], cycles[0] + len(cycles))),
            'samples': len(cycles)}
        master.cleanup()
        time.sleep(0.1)
        n = len(syncs)
        time.sleep(0.2)
        out[producer]['syncs_after_cleanup'] = len(syncs) - n
finally:
    notifier.stop()
    listener.shutdown()
    drive.stop()
print(json.dumps(out))
