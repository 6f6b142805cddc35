"""Run inside a private network namespace (``unshare -rn``, only ``lo``): the simulated
drives in a ``drive_sim`` process of their own, this process the CANopen master, CAN
frames over python-can's udp_multicast on the loopback. Prints one JSON line."""

from __future__ import annotations

import json
import time

from feeddrive_ros.core.cia402 import DriveScaling
from feeddrive_ros.core.safety import SafetyLimits
from feeddrive_ros.drives.drive_sim import DriveSimProcess
from feeddrive_ros.drives.master import BusConfig, Cia402Backend, Cia402Config, open_network
from feeddrive_ros.drives.simulated import default_eds
from feeddrive_ros.io.axis_yaml import config_dir, load_axis_file

T = 0.005
axes = load_axis_file(config_dir() / 'axis_x.yaml') + load_axis_file(config_dir() / 'axis_y.yaml')
scalings = [DriveScaling.from_axis(a) for a in axes]
drive = DriveSimProcess('--interface', 'udp_multicast', '--initial-position', '0.01,-0.02')
out = {}
try:
    assert drive.wait_ready(30), drive.lines          # the drives boot
    feedback = []
    limits = SafetyLimits(period=T, heartbeat_timeout=0.5, pdo_timeout_cycles=10,
                          following_error_limit=[1e-3, 1e-3])
    master = Cia402Backend(open_network(BusConfig('udp_multicast', '239.74.163.2')), Cia402Config(
        scalings, default_eds(), limits, [500.0, 500.0], heartbeat_period=0.1,
        sync_wait_for_command=T, noise_shaping_order=0),   # plain rounding: the torque exact
        on_feedback=feedback.append)
    master.configure()
    master.enable()
    out['enabled'] = [s.name for s in master.states]
    answered = set()
    for _ in range(200):                               # 1 s of commands
        answered.add(feedback[-1].stamp_ns)
        master.command([5.0, -5.0], feedback[-1].stamp_ns)
        time.sleep(T)
    out['samples_answered'] = len(answered)            # distinct samples commanded
    out['effort'] = list(feedback[-1].effort)
    out['velocity'] = list(feedback[-1].velocity)
    # a drive fault injected over SDO into the other process (object 0x2000)
    k0 = master.cycle
    master.links[0].node.sdo[0x2000].raw = 1
    end = time.monotonic() + 2.0
    while master.fault is None and time.monotonic() < end:
        time.sleep(0.005)
    out['fault'] = master.fault.kind if master.fault else None
    out['fault_latency'] = master.fault.cycle - k0 if master.fault else None
    master.disable()
    master.stop()
    time.sleep(0.3)                                   # the last cycle's TPDOs come in
    out['syncs'], out['complete'] = master.syncs, master.complete
    out['first'], out['missed'] = master.first_cycle, master.missed_cycles
    master.cleanup()
finally:
    out['drive_sim_exit'] = drive.stop()
    out['drive_sim'] = drive.lines[-1] if drive.lines else ''
print(json.dumps(out))
