"""CANopen closed loop against the direct simulation, and fault-detection latencies.

    .venv/bin/python benchmarks/canopen_loop.py [--cycles 4.5] [--variants fine,shipped,sync]
        [--repeats 8] [--only loop,latencies,match] [--match-runs 20]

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

Results go to ``benchmarks/results/canopen_loop_<time>.json``.
"""

from __future__ import annotations

import argparse
import itertools
import time

import _results  # noqa: F401 - puts the repository on sys.path
import numpy as np

from feeddrive_ros.core.cia402 import DriveScaling
from feeddrive_ros.core.friction import FrictionMap
from feeddrive_ros.core.plant import PlantConfig
from feeddrive_ros.core.safety import SafetyLimits
from feeddrive_ros.drives.master import BusConfig, Cia402Backend, open_network
from feeddrive_ros.drives.simulated import SimulatedDrives, default_eds
from feeddrive_ros.experiment import (CANOPEN_DISTURBED_MS, CANOPEN_FINE,
                                      NO_FORCE_NOISE, run_experiment)
from feeddrive_ros.io.axis_yaml import config_dir, load_axis_file

T = 0.005
FINE, QUIET, DISTURBED_MS = CANOPEN_FINE, NO_FORCE_NOISE, CANOPEN_DISTURBED_MS  # the test's
VARIANTS = {'fine': FINE, 'shipped': [], 'sync': FINE + ['-p', 'can.rpdo_transmission:=1']}
START_TIMES = (0.5, 1.0, 2.0, 8.0, 8.005)
STATUS = ('syncs', 'cycles_complete', 'first_complete_cycle', 'cycles_missed', 'late_syncs',
          'worst_late_ms', 'late_commands', 'fault', 'round_trip_p50_ms', 'round_trip_p99_ms',
          'round_trip_max_ms')


def loop(cycles: float, variants: list[str]) -> dict:
    out = {}
    runs = [('direct', {})] + [(v, {'backend': 'cia402', 'extra': {'plant': VARIANTS[v]}})
                               for v in variants]
    for name, kw in runs:
        print(f'{name}: running ({cycles} turns)', flush=True)
        r = run_experiment('F', 'paper_circle_high', 1, cycles=cycles, output_root=None,
                           quiet=True, **kw)
        out[name] = {'metrics_um': r.metrics.as_um(), 'samples': r.metrics.samples,
                     'wall_s': r.wall_time,
                     **{k: r.plant_status.get(k) for k in STATUS if r.plant_status}}
        print(f'  {out[name]}', flush=True)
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
    master = Cia402Backend(open_network(BusConfig('virtual', channel)), scalings, default_eds(),
                           limits, [500.0, 500.0], heartbeat_period=0.02,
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--cycles', type=float, default=4.5, help='turns (4.5 = 59.5 s of motion)')
    ap.add_argument('--variants', default='fine', help='comma-separated: fine, shipped, sync')
    ap.add_argument('--repeats', type=int, default=8)
    ap.add_argument('--only', default='latencies,loop',
                    help='comma-separated parts: latencies, loop, match')
    ap.add_argument('--match-runs', type=int, default=20, help='CANopen runs of the match part')
    a = ap.parse_args()
    variants = [v for v in a.variants.split(',') if v]
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        ap.error(f'--variants: unknown {unknown} (known: {", ".join(VARIANTS)})')
    parts = [p for p in a.only.split(',') if p]
    unknown = sorted(set(parts) - {'latencies', 'loop', 'match'})
    if unknown:
        ap.error(f'--only: unknown {unknown} (known: latencies, loop, match)')
    results = {'cycles': a.cycles}
    if 'latencies' in parts:
        results['latencies_cycles'] = latencies(a.repeats)
    if 'loop' in parts:
        results['loop'] = loop(a.cycles, variants)
    if 'match' in parts:
        results['match'] = match(a.match_runs)
    _results.save('canopen_loop', results)


if __name__ == '__main__':
    main()
