"""CANopen closed loop against the direct simulation, fault-detection latencies, torque
quantisation and SYNC timing.

    .venv/bin/python benchmarks/canopen_loop.py [--cycles 4.5] [--variants fine,shipped,sync]
        [--repeats 8] [--only loop,latencies,match,quant,sync] [--match-runs 20]
        [--quant-cycles 1,4.5] [--load 2] [--sync-seconds 10]
    .venv/bin/python benchmarks/canopen_loop.py --only stepped [--quant-cycles 1,4.5]

1. The same experiment (configuration F, ``paper_circle_high`` at 9.5 mm/s, seed 1) twice:
   ``direct`` (lockstep simulation, no CANopen) is the baseline; each variant runs the plant's
   ``cia402`` backend with simulated drives over CANopen frames (virtual bus), 200 Hz in
   wall-clock time. Variants: ``fine`` (torque unit 0.01 N, so the set-point resolution does
   not limit the contour), ``shipped`` (the per-axis files' 0.798 N per per-mille),
   ``sync`` (fine, synchronous RPDO: the torque acts at the next SYNC).
2. Fault detection: each injected fault ``--repeats`` times against the master on a virtual
   bus, cycles from injection (heartbeat: from the last heartbeat's cycle deadline) to the
   latched fault, with limits 3 cycles of missing TPDOs, 0.1 s heartbeat, 10 periods of
   command age.

3. ``match`` (not run by default): the comparison of ``test/nodes/test_canopen_loop.py``
   repeated. The baseline is the direct simulation over 0.3 turns without force noise
   (deterministic); ``--match-runs`` CANopen runs (``fine``, no noise) give their maximum
   and RMS against it, with each run's SYNC lateness and late commands (the test judges
   runs whose SYNC master was held up less than 250 ms). With noise on, the direct
   simulation alone is run at several start times: the spread of its maximum with the
   noise realisation.

4. ``quant``: the torque set-point resolution. The loop of 1. with the shipped 0.798 N per
   per mille, plain rounding (``shipped``) and noise-shaped (``shaped``: first-order error
   feedback, the default; ``shaped2``: second order), against ``fine`` (0.01 N, plain
   rounding), for each of ``--quant-cycles`` turns. Figure: each variant's max contour error
   over ``fine``'s in the same run (goal: ``shaped`` within 1.5x).

5. ``sync``: SYNC lateness. Inside a private network namespace (``unshare -rn``, CAN over
   udp_multicast on lo) ``drive_sim`` runs as a process of its own and the master in the
   benchmark's child process, with a controller stand-in (a thread answering every sample)
   and a thread of pure-Python work standing in for the plant's executor (rclpy, message
   handling: the interpreter is never idle). Each producer (``thread``: the master's own
   SYNC thread; ``periodic``: python-can's send_periodic, on udp_multicast its thread-based
   task; ``process``: a process of its own) runs ``--sync-seconds``, without and with
   ``--load`` CPU-bound processes beside it. Lateness of SYNC k: its kernel receive
   timestamp at a listener socket minus (base + k T), base = min over k of (ts_k - k T);
   p50, p99, max. Figure: thread's p99 over process's with the load (goal: >= 5x).

6. ``stepped`` (not run by default): ``quant``'s variants on the stepped clock and bus
   (:mod:`feeddrive_ros.drives.steploop`: master and simulated drives in-process, real
   CANopen frames, no wall clock, no force noise): deterministic, one run per variant, for
   each of ``--quant-cycles`` turns. Figures: each variant's max contour error over
   ``fine``'s in the same run, the direct simulation's (no CANopen) beside them, and the
   time per stepped cycle over the direct simulation's per step.

Results go to ``benchmarks/results/canopen_loop_<time>.json``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import _results  # noqa: F401 - puts the repository on sys.path
import numpy as np

from feeddrive_ros.applications.experiment import (
    CANOPEN_DISTURBED_MS,
    CANOPEN_FINE,
    NO_FORCE_NOISE,
    run_experiment,
)
from feeddrive_ros.core.cia402 import DriveScaling
from feeddrive_ros.core.friction import FrictionMap
from feeddrive_ros.core.plant import PlantConfig
from feeddrive_ros.core.safety import SafetyLimits
from feeddrive_ros.drives.master import BusConfig, Cia402Backend, Cia402Config, open_network
from feeddrive_ros.drives.simulated import SimulatedDrives, default_eds
from feeddrive_ros.io.axis_yaml import config_dir, load_axis_file

T = 0.005
FINE, QUIET, DISTURBED_MS = CANOPEN_FINE, NO_FORCE_NOISE, CANOPEN_DISTURBED_MS  # the test's
PLAIN = ['-p', 'can.noise_shaping_order:=0']
VARIANTS = {'fine': FINE + PLAIN, 'shipped': PLAIN, 'shaped': [],
            'shaped2': ['-p', 'can.noise_shaping_order:=2'],
            'sync': FINE + PLAIN + ['-p', 'can.rpdo_transmission:=1']}
QUANT = ('fine', 'shipped', 'shaped', 'shaped2')
#: thread@fifo: the SYNC thread with SCHED_FIFO at --sync-priority too
PRODUCERS = ('thread', 'thread@fifo', 'periodic', 'process')
CHANNEL = '239.74.163.2'
START_TIMES = (0.5, 1.0, 2.0, 8.0, 8.005)
STATUS = ('syncs', 'cycles_complete', 'first_complete_cycle', 'cycles_missed', 'late_syncs',
          'worst_late_ms', 'late_commands', 'fault', 'round_trip_p50_ms', 'round_trip_p99_ms',
          'round_trip_max_ms')


def loop(cycles: float, variants: list[str], tries: int = 1, repeats: int = 1) -> dict:
    """Each variant ``repeats`` times (``tries`` > 1: each up to that many runs until one
    whose SYNC master was held up less than DISTURBED_MS, the test's judgement; every
    attempt is kept). A variant's row is its median run by max contour error, with every
    run's maximum in ``max_um_runs``."""
    out = {}
    runs = [('direct', {})] + [(v, {'backend': 'cia402', 'extra': {'plant': VARIANTS[v]}})
                               for v in variants]
    for name, kw in runs:
        accepted, disturbed = [], []
        for rep_i in range(repeats if name != 'direct' else 1):
            for attempt in range(tries if name != 'direct' else 1):
                print(f'{name}: running ({cycles} turns, run {rep_i + 1}, attempt '
                      f'{attempt + 1})', flush=True)
                try:
                    r = run_experiment('F', 'paper_circle_high', 1, cycles=cycles,
                                       output_root=None, quiet=True, **kw)
                except RuntimeError as exc:     # e.g. the experiment's check of lost samples
                    print(f'  failed: {exc}', flush=True)
                    disturbed.append({'error': str(exc)})
                    continue
                row = {'metrics_um': r.metrics.as_um(), 'samples': r.metrics.samples,
                       'wall_s': r.wall_time,
                       **{k: r.plant_status.get(k) for k in STATUS if r.plant_status}}
                print(f'  {row}', flush=True)
                worst = row.get('worst_late_ms')
                if worst is None or float(worst) < DISTURBED_MS or attempt == tries - 1:
                    accepted.append(row)
                    break
                disturbed.append(row)
        order = sorted(accepted, key=lambda x: x['metrics_um']['max_contour_error_um'])
        if not order:
            out[name] = {'runs': 0, 'disturbed_attempts': disturbed}
            continue
        out[name] = dict(order[(len(order) - 1) // 2], runs=len(accepted),
                         max_um_runs=[x['metrics_um']['max_contour_error_um'] for x in accepted],
                         worst_late_ms_runs=[x.get('worst_late_ms') for x in accepted],
                         disturbed_attempts=disturbed)
    base = out['direct']['metrics_um']
    for v in variants:
        out[v]['vs_direct'] = {k: out[v]['metrics_um'][k] / base[k] - 1.0 for k in base}
    return out


def match(runs: int) -> dict:
    def um(r):
        m = r.metrics.as_um()
        return {'max_um': m['max_contour_error_um'], 'rms_um': m['rms_um']}

    kw = dict(cycles=0.3, output_root=None, quiet=True)
    noisy = {}
    for t in START_TIMES:
        noisy[t] = um(run_experiment('F', 'paper_circle_high', 1, start_time=t, **kw))
        print(f'direct, noise on, start_time {t}: {noisy[t]}', flush=True)
    base = um(run_experiment('F', 'paper_circle_high', 1, extra={'plant': QUIET}, **kw))
    print(f'direct, noise off (baseline): {base}', flush=True)
    got = []
    for i in range(runs):
        r = run_experiment('F', 'paper_circle_high', 1, backend='cia402',
                           extra={'plant': FINE + QUIET}, **kw)
        st = r.plant_status
        row = {**um(r), 'samples': r.metrics.samples, 'worst_late_ms': float(st['worst_late_ms']),
               'late_commands': int(st['late_commands']), 'fault': st['fault']}
        row['vs_direct'] = {k: row[k] / base[k] - 1.0 for k in base}
        got.append(row)
        print(f'CANopen run {i + 1}/{runs}: {row}', flush=True)
    judged = [g for g in got if g['worst_late_ms'] < DISTURBED_MS]

    def span(rows, key):
        v = [g['vs_direct'][key] for g in rows]
        return [min(v), max(v)] if v else None

    out = {'noise_on_direct_max_um': {str(t): v['max_um'] for t, v in noisy.items()},
           'direct_noise_off': base, 'runs': got, 'judged_runs': len(judged),
           'judged_max_vs_direct': span(judged, 'max_um'),
           'judged_rms_vs_direct': span(judged, 'rms_um'),
           'all_max_vs_direct': span(got, 'max_um'), 'all_rms_vs_direct': span(got, 'rms_um'),
           'late_commands': [g['late_commands'] for g in got]}
    print({k: v for k, v in out.items() if k != 'runs'}, flush=True)
    return out


_CHANNELS = (f'bench{k}' for k in itertools.count())


def _rig(reference=None):
    axes = load_axis_file(config_dir() / 'axis_x.yaml') + \
        load_axis_file(config_dir() / 'axis_y.yaml')
    scalings = [DriveScaling.from_axis(a) for a in axes]
    channel = next(_CHANNELS)
    net = open_network(BusConfig('virtual', channel))
    sim = SimulatedDrives(net, scalings, [a.mass for a in axes],
                          FrictionMap.for_axes('gaussian', axes),
                          PlantConfig(period=T, max_force=1e9), initial_position=[0.01, -0.02])
    sim.boot()
    feedback = []
    limits = SafetyLimits(period=T, pdo_timeout_cycles=3, heartbeat_timeout=0.1,
                          command_timeout_periods=10,
                          following_error_limit=[s.following_error_limit for s in scalings])
    master = Cia402Backend(open_network(BusConfig('virtual', channel)), Cia402Config(
        scalings, default_eds(), limits, [500.0, 500.0], heartbeat_period=0.02),
        on_feedback=feedback.append, reference=reference)
    master.configure()
    master.enable()
    time.sleep(0.1)
    return net, sim, master, feedback


def latencies(repeats: int) -> dict:
    offset = {'v': 0.0}
    cases = {
        'drive_fault': (lambda sim, m, fb: sim.inject(1, 'fault'), None),
        'pdo_timeout': (lambda sim, m, fb: sim.inject(0, 'pdo_loss'), None),
        'heartbeat_lost': (lambda sim, m, fb: sim.inject(1, 'heartbeat_loss'), None),
        'command_stale': (None, None),
        'following_error': (lambda sim, m, fb: offset.update(v=2e-3),
                            lambda stamp_ns: np.array([0.01 + offset['v'], -0.02])),
    }
    out = {}
    for kind, (inject, reference) in cases.items():
        got = []
        for _ in range(repeats):
            offset['v'] = 0.0
            net, sim, m, fb = _rig(reference)
            try:
                if inject is None:                     # commands flow, then stop
                    end = time.monotonic() + 0.2
                    while time.monotonic() < end:
                        m.command([1.0, 1.0], fb[-1].stamp_ns)
                        time.sleep(T / 2)
                k0 = m.cycle
                if inject is not None:
                    inject(sim, m, fb)
                end = time.monotonic() + 3.0
                while m.fault is None and time.monotonic() < end:
                    time.sleep(0.002)
                f = m.fault
                since = m.links[1].heartbeat_cycle if kind == 'heartbeat_lost' else k0
                got.append(f.cycle - since if f is not None and f.kind == kind else None)
            finally:
                m.cleanup()
                net.disconnect()
        out[kind] = got
        print(f'{kind}: {got} cycles', flush=True)
    return out


def stepped(turns: list[float]) -> dict:
    """The torque quantisation on the stepped clock and bus (drives.steploop): the master and
    the simulated drives in-process, no wall clock, no force noise, so one run per variant
    is the figure (no retries, no disturbance). Baseline: the 0.01 N unit, plain rounding,
    in the same run; also the direct simulation (core.batch, no CANopen) and the time per
    closed-loop cycle against the direct simulation's per step."""
    import dataclasses

    from feeddrive_ros.core.batch import evaluate, run_batch
    from feeddrive_ros.core.trajectory import PRESETS, generate, spec_with
    from feeddrive_ros.drives.steploop import stepped_closed_loop
    axes = load_axis_file(config_dir() / 'axis_x.yaml') + \
        load_axis_file(config_dir() / 'axis_y.yaml')
    shipped = [DriveScaling.from_axis(a) for a in axes]
    fine = [dataclasses.replace(s, newtons_per_permille=0.01) for s in shipped]
    plant = PlantConfig(period=T, force_noise_std=0.0, max_force=1e9)
    variants = {'fine': (fine, 0), 'shipped': (shipped, 0), 'shaped': (shipped, 1),
                'shaped2': (shipped, 2)}
    out = {}
    for turn in turns:
        ref = generate(spec_with(PRESETS['paper_circle_high'], cycles=turn), 0.5)
        steps = int(round((ref.t[-1] + 0.2) / T)) + 1
        t = np.arange(steps) * T
        row = {}
        t0 = time.perf_counter()
        direct = run_batch('paper_circle_high', ['F'], [1], axes, axes,
                           plant=PlantConfig(period=T, force_noise_std=0.0), cycles=turn)
        direct_s = (time.perf_counter() - t0) / len(direct.t)
        row['direct'] = {'max_um': direct.metrics[0][0].as_um()['max_contour_error_um'],
                         'rms_um': direct.metrics[0][0].as_um()['rms_um']}
        for name, (scalings, order) in variants.items():
            t0 = time.perf_counter()
            run = stepped_closed_loop(axes, scalings, plant, ref, steps,
                                      noise_shaping_order=order)
            per_cycle = (time.perf_counter() - t0) / (steps + run.idle_steps)
            m = evaluate(t, run.position, ref).as_um()
            row[name] = {'max_um': m['max_contour_error_um'], 'rms_um': m['rms_um'],
                         'cycle_us': per_cycle * 1e6,
                         'missed': int(run.values['cycles_missed']),
                         'fault': run.values['fault']}
        base = row['fine']['max_um']
        for name, r in row.items():
            r['ratio_to_fine'] = r['max_um'] / base
        row['direct']['step_us'] = direct_s * 1e6
        row['fine']['cycle_over_direct_step'] = row['fine']['cycle_us'] / (direct_s * 1e6)
        out[str(turn)] = row
        for name, r in row.items():
            print(f'stepped {turn} turns {name}: max {r["max_um"]:.4f} um, rms '
                  f'{r["rms_um"]:.4f} um, {r["ratio_to_fine"]:.3f}x fine'
                  + (f', {r["cycle_us"]:.0f} us/cycle' if 'cycle_us' in r else ''),
                  flush=True)
    return out


def quant(turns: list[float], tries: int = 3, repeats: int = 1) -> dict:
    """``loop`` with the quantisation variants, for each number of turns."""
    out = {}
    for cycles in turns:
        r = loop(cycles, list(QUANT), tries, repeats)
        if 'metrics_um' in r['fine']:
            fine = r['fine']['metrics_um']['max_contour_error_um']
            for v in QUANT:
                if 'metrics_um' in r[v]:
                    r[v]['max_vs_fine'] = r[v]['metrics_um']['max_contour_error_um'] / fine
        out[str(cycles)] = r
        print({v: round(r[v].get('max_vs_fine', float('nan')), 3) for v in QUANT}, flush=True)
    return out


# --- SYNC lateness (runs in a private network namespace) ------------------------------
def _hog() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', 'while True: pass'])


def _lateness(stamps: list[float]) -> dict:
    ts = np.asarray(stamps)
    k = np.arange(ts.size)
    late = (ts - k * T) - (ts - k * T).min()
    p50, p99 = np.percentile(late, [50, 99]) * 1e3
    return {'syncs': int(ts.size), 'p50_ms': float(p50), 'p99_ms': float(p99),
            'max_ms': float(late.max() * 1e3), 'over_half_T': int((late > 0.5 * T).sum())}


def sync_child(producers: list[str], seconds: float, priority: int = 0) -> dict:
    """Each producer for ``seconds`` against drive_sim over udp_multicast (call inside
    ``unshare -rn`` with lo up and a multicast route)."""
    import can

    from feeddrive_ros.drives.drive_sim import DriveSimProcess
    from feeddrive_ros.drives.master import enlarge_receive_buffer
    stamps: list[float] = []
    recording = threading.Event()

    class Collect(can.Listener):
        def on_message_received(self, msg):
            if msg.arbitration_id == 0x80 and recording.is_set():
                stamps.append(msg.timestamp)

    drive = DriveSimProcess('--interface', 'udp_multicast', '--channel', CHANNEL)
    listener = can.Bus(interface='udp_multicast', channel=CHANNEL)
    enlarge_receive_buffer(listener)
    notifier = can.Notifier(listener, [Collect()])
    axes = load_axis_file(config_dir() / 'axis_x.yaml') + \
        load_axis_file(config_dir() / 'axis_y.yaml')
    scalings = [DriveScaling.from_axis(a) for a in axes]
    out = {}
    try:
        drive.wait_ready(30)
        for producer in producers:
            bus = BusConfig('udp_multicast', CHANNEL)
            feedback = []
            limits = SafetyLimits(period=T, heartbeat_timeout=2.0, pdo_timeout_cycles=100,
                                  command_timeout_periods=400, stall_timeout=5.0,
                                  following_error_limit=[1.0, 1.0])
            m = Cia402Backend(open_network(bus), Cia402Config(
                scalings, default_eds(), limits, [500.0, 500.0], attribution='order',
                sync_producer=producer.split('@')[0], bus=bus, master_heartbeat_timeout=5.0,
                sync_priority=priority,
                sync_thread_priority=priority if '@fifo' in producer else 0),
                on_feedback=feedback.append)
            m.configure()
            m.enable()
            stop = threading.Event()

            def controller():                  # answers the newest sample, as the node does
                while not stop.is_set():
                    m.command([0.5, -0.5], feedback[-1].stamp_ns)
                    time.sleep(T / 2)

            def executor():                    # the plant's interpreter is never idle
                x = 0
                while not stop.is_set():
                    for i in range(2000):
                        x += i * i
                    time.sleep(0)

            threads = [threading.Thread(target=f, daemon=True) for f in (controller, executor)]
            for t in threads:
                t.start()
            time.sleep(0.5)
            stamps.clear()
            recording.set()
            time.sleep(seconds)
            recording.clear()
            stop.set()
            for t in threads:
                t.join()
            v = dict(m.values())
            m.disable()
            m.cleanup()
            out[producer] = {**_lateness(list(stamps)), 'fault': v['fault'],
                             'scheduler': v['sync_producer'],
                             'cycles_missed': int(v['cycles_missed']),
                             'late_commands': int(v['late_commands'])}
            print(f'  {producer}: {out[producer]}', file=sys.stderr, flush=True)
    finally:
        notifier.stop()
        listener.shutdown()
        drive.stop()
    return out


def sync(load: int, seconds: float, priority: int = 0) -> dict:
    out = {}
    script = Path(__file__).resolve()
    # a private network namespace; as root without a user namespace, so that SCHED_FIFO
    # (--sync-priority) can be granted
    unshare = ['unshare', '-n'] if os.geteuid() == 0 else ['unshare', '-rn']
    for n in sorted({0, load}):
        hogs = [_hog() for _ in range(n)]
        try:
            print(f'sync: {n} CPU-bound processes beside it', flush=True)
            r = subprocess.run(
                unshare + ['sh', '-c', 'ip link set lo up && ip route add 224.0.0.0/4 '
                           f'dev lo && exec {sys.executable} {script} --sync-child '
                           f'--sync-seconds {seconds} --sync-priority {priority}'],
                stdout=subprocess.PIPE, text=True, timeout=600)
        finally:
            for h in hogs:
                h.kill()
                h.wait()
        if r.returncode != 0:
            raise SystemExit(f'sync child failed (exit {r.returncode})')
        out[f'load_{n}'] = json.loads(r.stdout.strip().splitlines()[-1])
    for key, rows in out.items():
        if 'thread' in rows and 'process' in rows:
            rows['thread_p99_over_process'] = rows['thread']['p99_ms'] / rows['process']['p99_ms']
            print(f'{key}: thread p99 / process p99 = {rows["thread_p99_over_process"]:.2f}',
                  flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--cycles', type=float, default=4.5, help='turns (4.5 = 59.5 s of motion)')
    ap.add_argument('--variants', default='fine', help='comma-separated: fine, shipped, sync')
    ap.add_argument('--repeats', type=int, default=8)
    ap.add_argument('--only', default='latencies,loop',
                    help='comma-separated parts: latencies, loop, match, quant, sync')
    ap.add_argument('--match-runs', type=int, default=20, help='CANopen runs of the match part')
    ap.add_argument('--quant-cycles', default='1,4.5', help='turns of the quant part')
    ap.add_argument('--quant-repeats', type=int, default=1,
                    help='runs per variant of the quant part (the median run is reported)')
    ap.add_argument('--quant-tries', type=int, default=3,
                    help='runs per variant until one the machine did not disturb (SYNC '
                    f'master held up < {CANOPEN_DISTURBED_MS:g} ms)')
    ap.add_argument('--load', type=int, default=2,
                    help='CPU-bound processes started beside the loaded sync runs')
    ap.add_argument('--sync-seconds', type=float, default=10.0)
    ap.add_argument('--sync-priority', type=int, default=50,
                    help='SCHED_FIFO priority of the process producer (as shipped: 50) and of '
                    'the thread@fifo row\'s SYNC thread; 0: the default policy')
    ap.add_argument('--sync-child', action='store_true', help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.sync_child:
        print(json.dumps(sync_child(list(PRODUCERS), a.sync_seconds, a.sync_priority)))
        return
    variants = [v for v in a.variants.split(',') if v]
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        ap.error(f'--variants: unknown {unknown} (known: {", ".join(VARIANTS)})')
    parts = [p for p in a.only.split(',') if p]
    known = ('latencies', 'loop', 'match', 'quant', 'sync', 'stepped')
    unknown = sorted(set(parts) - set(known))
    if unknown:
        ap.error(f'--only: unknown {unknown} (known: {", ".join(known)})')
    if a.load < 0:
        ap.error(f'--load: must be >= 0 (got {a.load})')
    results = {'cycles': a.cycles}
    if 'latencies' in parts:
        results['latencies_cycles'] = latencies(a.repeats)
    if 'loop' in parts:
        results['loop'] = loop(a.cycles, variants)
    if 'match' in parts:
        results['match'] = match(a.match_runs)
    if 'quant' in parts:
        results['quant'] = quant([float(c) for c in a.quant_cycles.split(',') if c],
                                 a.quant_tries, a.quant_repeats)
    if 'stepped' in parts:
        results['stepped'] = stepped([float(c) for c in a.quant_cycles.split(',') if c])
    if 'sync' in parts:
        results['load'] = a.load
        results['sync_priority'] = a.sync_priority
        results['sync'] = sync(a.load, a.sync_seconds, a.sync_priority)
    _results.save('canopen_loop', results)


if __name__ == '__main__':
    main()
