"""The wall-clock control loop as processes over DDS: stalls, rates it cannot hold, figures.

Timing itself is measured in ``benchmarks/control_loop.py``, never asserted here; these
tests check what the loop does and reports, with margins no machine should miss.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time

import pytest

from feeddrive_ros.core.rtloop import parse_summary
from feeddrive_ros.applications.experiment import node_command


def start(name, args, env):
    return subprocess.Popen(node_command(name) + ['--ros-args', *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finish(procs, timeout=20):
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.send_signal(signal.SIGINT)
    return [p.communicate(timeout=timeout)[0] for p in procs]


def figures(text, prefix):
    line = [ln for ln in text.splitlines() if prefix in ln][-1]
    return parse_summary(line.split(prefix, 1)[1])


def loop_processes(env, controller_args, rate=200.0):
    plant = start('plant', ['-p', 'mode:=wallclock', '-p', f'rate:={rate}',
                            '-p', 'initial_position:=[0.02, 0.0]'], env)
    ctrl = start('controller', ['-p', 'mode:=wallclock', '-p', 'configuration:=F',
                                *controller_args], env)
    traj = start('trajectory', ['-p', 'preset:=paper_circle_high', '-p', 'cycles:=0.6',
                                '-p', 'start_delay:=1.0'], env)
    return plant, ctrl, traj


def test_a_paused_controller_detects_the_stall_and_enters_the_safe_state(node_env):
    plant, ctrl, traj = loop_processes(node_env, ['-p', 'period:=0.005'])
    try:
        time.sleep(4.0)                          # running, the reference under way
        os.kill(ctrl.pid, signal.SIGSTOP)        # a paused process
        time.sleep(0.4)
        os.kill(ctrl.pid, signal.SIGCONT)
        time.sleep(1.5)
    finally:
        p_out, c_out, _ = finish([plant, ctrl, traj])
    stall = [ln for ln in c_out.splitlines() if 'loop stalled' in ln]
    assert stall, c_out
    # the loop woke ~400 ms after a deadline (at least the 50 ms stall limit) ...
    late_ms = float(re.search(r'woke ([0-9.]+) ms after its deadline', stall[0]).group(1))
    assert late_ms >= 50.0
    assert 'safe state, zero force' in stall[0]
    # ... and came back on feedback received after the stall
    after = c_out[c_out.index(stall[0]):]
    assert 'fresh feedback: leaving the safe state' in after, c_out
    # the plant saw the commands stop meanwhile (its own command timeout: 50 ms)
    assert 'joint_commands stale: applying zero force' in p_out, p_out
    f = figures(c_out, 'control loop: ')
    assert int(f['stalls']) >= 1
    assert int(f['missed_deadlines']) >= 50          # ~80 deadlines passed while paused
    assert int(f['ticks']) > 500
    assert f['rate_requested_hz'] == '200.000'
    assert int(f['latency_p50_us']) > 0              # feedback stamp -> command publication
    assert f['scheduler'].startswith('SCHED_')


def test_a_rate_the_loop_cannot_hold_is_reported_once_with_the_measured_rate(node_env):
    # 100 kHz: 10 us per tick, less than one publication costs in Python
    plant, ctrl, traj = loop_processes(node_env, ['-p', 'period:=0.00001'], rate=1000.0)
    try:
        time.sleep(6.0)
    finally:
        p_out, c_out, _ = finish([plant, ctrl, traj])
    reports = [ln for ln in c_out.splitlines() if 'is not held' in ln]
    assert len(reports) == 1, c_out
    m = re.search(r'requested rate ([0-9.]+) Hz is not held: measured ([0-9.]+) Hz', reports[0])
    assert m, reports[0]
    assert float(m.group(1)) == pytest.approx(1e5)
    assert 0 < float(m.group(2)) < 0.99e5
    assert '[WARN]' in reports[0]
    f = figures(c_out, 'control loop: ')
    assert float(f['missed_ratio']) > 0.01
