"""How long the trajectory node takes to end after SIGTERM/SIGINT (issue 13: within 1 s at
any stage), for a reference near the point bound and, as the baseline in the same run, for
the default preset (5,292 points).

    .venv/bin/python benchmarks/trajectory_signals.py [--repeat N]

Each run starts the node, sends the signal after a delay (which picks the stage: start-up,
building the reference, publishing it, spinning) and measures from the signal to the exit.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from feeddrive_ros.applications.experiment import node_command  # noqa: E402
from feeddrive_ros.core.trajectory import PRESETS, point_count, spec_with  # noqa: E402

BIG = ['-p', 'preset:=paper_sweep', '-p', 'sample_period:=0.0016']
SMALL = ['-p', 'preset:=paper_circle_high']
DELAYS = (0.4, 0.8, 1.2, 1.6, 2.0, 3.0)


def one(args, sig, delay, env) -> tuple[float, bool]:
    p = subprocess.Popen(node_command('trajectory') + ['--ros-args', *args], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(delay)
    tic = time.monotonic()
    p.send_signal(sig)
    out = p.communicate(timeout=60)[0]
    return time.monotonic() - tic, 'reference:' in out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--repeat', type=int, default=1)
    opts = ap.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', str(1 + os.getpid() % 100)))
    n_big = point_count(spec_with(PRESETS['paper_sweep'], sample_period=0.0016))
    rows = {}
    for name, args in (('big', BIG), ('small', SMALL)):
        for sig in (signal.SIGTERM, signal.SIGINT):
            for delay in DELAYS:
                for _ in range(opts.repeat):
                    took, built = one(args, sig, delay, env)
                    rows.setdefault(name, []).append(took)
                    print(f'{name:5s} {sig.name:7s} after {delay:.1f} s '
                          f'({"published" if built else "starting"}): exit {took:.3f} s',
                          flush=True)
    big, small = max(rows['big']), max(rows['small'])
    print(f'worst exit after a signal: {n_big} points {big:.3f} s, default preset '
          f'{small:.3f} s, ratio {big / small:.2f}')


if __name__ == '__main__':
    main()
