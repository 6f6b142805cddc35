"""Identifier speed: one hour of two-axis data at 200 Hz (issue: offline identifier).

    .venv/bin/python benchmarks/identifier_speed.py            # 1 h bag, ~3 minutes
    .venv/bin/python benchmarks/identifier_speed.py --hours 0.1

The bag: the Sec. 3.4 sine experiment (eq. 6, both axes) simulated on the plant with a
friction truth unlike Table 1 for 80 s, tiled in time to the requested length (the sine
returns to its start every period, so the tiles join smoothly), written as
``/joint_states`` at 200 Hz plus ``/reference`` streamed one point per message (as the
trajectory node's stream mode does): 720 000 + 720 000 messages per hour, MCAP + zstd.
It is cached in ``benchmarks/results/`` and rebuilt if missing.

Figures, same run, best of ``--repeat``:

* baseline: read every ``/joint_states`` and ``/reference`` message with ``rosbags``
  (``AnyReader``) and deserialize it with the rosbags typestore;
* identifier: :func:`feeddrive_ros.identify.run` on the bag, all of it (reading,
  decoding, eq. (7), fits of both models with cross-validation, YAML and PNG output);
* ratio identifier / baseline (target: at most 2).

Results are printed and written to ``benchmarks/results/identifier_speed_<time>.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'test'))

from feeddrive_ros import identify, simbag  # noqa: E402
from feeddrive_ros.io.bags import BagWriter, typestore  # noqa: E402

RESULTS = ROOT / 'benchmarks' / 'results'


def truth():
    from test_identify import TRUTH_TWO_ON_ONE
    return TRUTH_TWO_ON_ONE


def make_bag(path: Path, hours: float) -> dict:
    t0 = time.perf_counter()
    log = simbag.simulate('paper_sine', truth())
    period = float(log.t[1] - log.t[0])
    tile = log.t.size - 1                          # the last sample is the next tile's first
    tiles = int(np.ceil(hours * 3600.0 / (tile * period)))
    ts = typestore()
    T = ts.types
    Time, Header, Duration = (T['builtin_interfaces/msg/Time'], T['std_msgs/msg/Header'],
                              T['builtin_interfaces/msg/Duration'])
    JS, JT = T['sensor_msgs/msg/JointState'], T['trajectory_msgs/msg/JointTrajectory']
    Point = T['trajectory_msgs/msg/JointTrajectoryPoint']
    tmp = path.with_name(path.name + '.partial')
    if tmp.exists():
        shutil.rmtree(tmp)
    w = BagWriter(tmp)
    cj = w.add_topic('/joint_states', JS.__msgtype__)
    cr = w.add_topic('/reference', JT.__msgtype__)
    n = tiles * tile
    zero = Duration(sec=0, nanosec=0)
    for k in range(n):
        i = k % tile
        ns = int(round(k * period * 1e9))
        stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        hdr = Header(stamp=stamp, frame_id='')
        w.write(cj, ns, ts.serialize_cdr(JS(header=hdr, name=['x', 'y'],
                                            position=log.position[i], velocity=log.velocity[i],
                                            effort=log.effort[i]), JS.__msgtype__))
        pt = Point(positions=log.ref_p[i], velocities=log.ref_v[i], accelerations=log.ref_a[i],
                   effort=np.zeros(0), time_from_start=zero)
        w.write(cr, ns, ts.serialize_cdr(JT(header=hdr, joint_names=['x', 'y'], points=[pt]),
                                         JT.__msgtype__))
        if k % 100000 == 0:
            print(f'  writing bag: {k} of {n} samples', flush=True)
    w.close()
    tmp.rename(path)
    return {'samples': n, 'seconds': n * period, 'build_s': time.perf_counter() - t0}


def baseline(path: Path) -> tuple[float, int]:
    from rosbags.highlevel import AnyReader
    ts = typestore()
    t0 = time.perf_counter()
    count = 0
    with AnyReader([path], default_typestore=ts) as reader:
        conns = [c for c in reader.connections if c.topic in ('/joint_states', '/reference')]
        for conn, _, raw in reader.messages(connections=conns):
            ts.deserialize_cdr(raw, conn.msgtype)
            count += 1
    return time.perf_counter() - t0, count


def identifier(path: Path) -> tuple[float, list]:
    out = Path(tempfile.mkdtemp(prefix='ident_'))
    t0 = time.perf_counter()
    results = identify.run([str(path)], out, {'x': 57.65, 'y': 58.93},
                           progress=lambda s: print('  ' + s, flush=True))
    dt = time.perf_counter() - t0
    shutil.rmtree(out)
    return dt, results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--hours', type=float, default=1.0)
    ap.add_argument('--repeat', type=int, default=2)
    a = ap.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    bag = RESULTS / f'identifier_{a.hours:g}h'
    info = {}
    if not bag.exists():
        print(f'building {bag} ({a.hours:g} h)', flush=True)
        info = make_bag(bag, a.hours)
    base = min(baseline(bag)[0] for _ in range(a.repeat))
    _, count = baseline(bag)
    runs = [identifier(bag) for _ in range(a.repeat)]
    ident = min(r[0] for r in runs)
    fit = runs[0][1]
    from test_identify import relative_errors
    errors = relative_errors({r.params.name: r.params for r in fit}, truth())
    res = {'hours': a.hours, 'messages': count, 'baseline_s': base, 'identifier_s': ident,
           'ratio': ident / base, 'bag': info,
           'accuracy_percent': {f'{k[0]} {k[1]}': 100 * v for k, v in errors.items()}}
    print(f'\n| figure | time | ratio |\n|---|---|---|\n'
          f'| rosbags read + deserialize, {count} messages | {base:.2f} s | 1 |\n'
          f'| identifier (read, decode, fit, write) | {ident:.2f} s | {ident / base:.2f}x |')
    print('accuracy vs truth:', {k: f'{v:.3f} %' for k, v in res['accuracy_percent'].items()})
    out = RESULTS / f'identifier_speed_{time.strftime("%Y%m%d_%H%M%S")}.json'
    out.write_text(json.dumps(res, indent=2))
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
