"""Run inside a private network namespace (``unshare -rn``, only ``lo``): the drives'
heartbeat consumer against a master process that dies.

``drive_sim`` (the simulated drives) runs as a process of its own; the master is the
``plant`` node (backend cia402) in another one; CAN frames go as python-can udp_multicast
on the loopback, and this process listens to them with their receive timestamps.

1. plant #1 configures and enables the drives, then is killed with SIGKILL;
2. the drives' consumers (0x1016, 0.3 s) must send EMCY 0x8130 and quick stop;
3. plant #2 (the restarted master) configures and activates, and must leave the drives
   off until its ``~/reset`` service is called; then they are enabled again;
4. plant #2 stopped with SIGINT (an orderly stop) must cause no consumer event.

Prints one JSON line with what it saw.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import canopen

from feeddrive_ros.core import cia402 as c4
from feeddrive_ros.drives.drive_sim import DriveSimProcess
from feeddrive_ros.drives.simulated import default_eds

CHANNEL = '239.74.163.2'
CONSUMER = 0.3                   # consumer heartbeat time written to 0x1016 [s]
HB = 0.05                        # the master's heartbeat period [s]
PLANT = [str(Path(sys.executable).with_name('plant')), '--ros-args',
         '-p', 'backend:=cia402', '-p', 'mode:=wallclock',
         '-p', 'can.interface:=udp_multicast', '-p', f'can.channel:={CHANNEL}',
         '-p', f'can.master_heartbeat_period:={HB}',
         '-p', f'can.master_heartbeat_timeout:={CONSUMER}',
         '-p', 'initial_position:=[0.01, -0.02]']

frames: list[tuple[int, bytes, float]] = []          # (COB-ID, data, receive time)
lock = threading.Lock()


class Collect(can.Listener):
    def on_message_received(self, msg):
        with lock:
            frames.append((msg.arbitration_id, bytes(msg.data), msg.timestamp))


def since(t0, cob=None):
    with lock:
        return [f for f in frames if f[2] >= t0 and (cob is None or f[0] == cob)]


def wait(predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def states_since(t0):
    """Per node id, the drive states its TPDO1 statuswords reported since t0."""
    out = {1: set(), 2: set()}
    for cob, data, _ in since(t0):
        if cob in (0x181, 0x182) and len(data) >= 2:
            try:
                out[cob - 0x180].add(c4.decode_status(data[0] | data[1] << 8))
            except ValueError:
                pass
    return out


def enabled_since(t0):
    return all(c4.State.OPERATION_ENABLED in s for s in states_since(t0).values())


def emcy_8130_since(t0):
    return {cob - 0x80: ts for cob, data, ts in since(t0)
            if cob in (0x81, 0x82) and data[:2] == b'\x30\x81'}



out: dict = {}
drive = DriveSimProcess('--interface', 'udp_multicast', '--channel', CHANNEL,
                        '--initial-position', '0.01,-0.02')
bus = can.Bus(interface='udp_multicast', channel=CHANNEL)
notifier = can.Notifier(bus, [Collect()])
plants = []
try:
    assert drive.wait_ready(20), drive.lines
    # 1. the first master, then SIGKILL
    t0 = time.time()
    # SYNC from a process of its own: it must die with the master
    p1 = subprocess.Popen(PLANT + ['-p', 'can.sync_producer:=process'],
                          stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    plants.append(p1)
    out['first_enabled'] = wait(lambda: enabled_since(t0), 30)
    t_on = time.time()
    # the consumers start with the first heartbeat after 0x1016 was written: let a few come
    wait(lambda: len(since(t_on, 0x77F)) >= 3, 5)
    t_kill = time.time()
    p1.send_signal(signal.SIGKILL)
    p1.wait(timeout=10)
    hb = since(t0, 0x77F)
    out['master_heartbeats'] = len(hb)
    # 2. the consumers: EMCY 0x8130 from both drives, quick stop active
    out['emcy'] = wait(lambda: len(emcy_8130_since(t_kill)) == 2, 5)
    out['syncs_before_kill'] = len([f for f in since(t0, 0x80) if f[2] < t_kill])
    out['syncs_from_0.2_s_after_kill'] = len(since(t_kill + 0.2, 0x80))
    last_hb = max(ts for _, _, ts in since(t0, 0x77F))
    out['emcy_after_last_heartbeat'] = {str(n): ts - last_hb
                                        for n, ts in emcy_8130_since(t_kill).items()}
    net = canopen.Network()
    net.connect(interface='udp_multicast', channel=CHANNEL)
    try:
        out['after_kill'] = {}
        for nid in (1, 2):
            node = canopen.RemoteNode(nid, canopen.import_od(str(default_eds()), nid))
            net.add_node(node)
            out['after_kill'][str(nid)] = {
                'state': c4.decode_status(node.sdo[c4.STATUSWORD].raw).name,
                'error_code': node.sdo[c4.ERROR_CODE].raw,
                'target_torque': node.sdo[c4.TARGET_TORQUE].raw}
    finally:
        net.disconnect()
    # 3. the restarted master leaves the drives off until ~/reset
    t1 = time.time()
    p2 = subprocess.Popen(PLANT, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    plants.append(p2)
    p2_lines: list[str] = []
    threading.Thread(target=lambda: p2_lines.extend(ln.rstrip() for ln in p2.stderr),
                     daemon=True).start()
    out['second_active'] = wait(lambda: any('active:' in ln for ln in p2_lines), 30)
    out['second_tpdos'] = wait(lambda: all(states_since(t1).values()), 10)
    t_watch = time.time()
    wait(lambda: time.time() - t_watch > 1.0 or enabled_since(t1), 5)   # 1 s watched
    out['states_before_reset'] = {str(n): sorted(s.name for s in v)
                                  for n, v in states_since(t1).items()}
    out['fault_logged'] = [ln for ln in p2_lines if 'found at configure' in ln][:1]
    import rclpy
    from rclpy.node import Node
    from std_srvs.srv import Trigger
    rclpy.init()
    peer = Node('netns_heartbeat_peer')
    client = peer.create_client(Trigger, '/plant/reset')
    out['service'] = client.wait_for_service(timeout_sec=10.0)
    t_reset = time.time()
    fut = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(peer, fut, timeout_sec=10.0)
    out['reset_answer'] = fut.result().message if fut.result() else None
    out['enabled_after_reset'] = wait(lambda: enabled_since(t_reset), 5)
    peer.destroy_node()
    rclpy.shutdown()
    # 4. an orderly stop: the consumers are switched off first, no event
    t_stop = time.time()
    p2.send_signal(signal.SIGINT)
    out['second_exit'] = p2.wait(timeout=20)
    wait(lambda: emcy_8130_since(t_stop), 3 * CONSUMER)
    out['emcy_after_orderly_stop'] = len(emcy_8130_since(t_stop))
finally:
    for p in plants:
        if p.poll() is None:
            p.kill()
            p.wait()
    notifier.stop()
    bus.shutdown()
    out['drive_sim_exit'] = drive.stop()           # its last lines read
    out['drive_sim'] = [ln for ln in drive.lines if 'heartbeat of node' in ln]
print(json.dumps(out))
