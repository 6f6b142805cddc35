"""Simulated identification bags: the nodes' one-trial kernels against the vectorised steps.

    .venv/bin/python benchmarks/bags_from_batch_speed.py [--repeat 2]      # ~1 minute

:func:`feeddrive_ros.applications.bags_from_batch.simulate` runs the identification closed loop (PD + observer,
Sec. 3.4) on the simulated plant, by default on the ``step_scalar`` kernels the nodes run
(``kernels='scalar'``). The baseline, in the same run, is the same loop on the vectorised
``step`` methods (``kernels='array'``), what ``bags_from_batch`` used before. For the 80 s sine
(``paper_sine``) and the sweep (``paper_sweep``), plant truth the shipped Table 1 files:
best wall time of ``--repeat`` for each, their ratio, and how far the two logs are apart
(positions in 25 nm encoder counts, commands in N). Results are printed and written to
``benchmarks/results/bags_from_batch_speed_<time>.json``.
"""

from __future__ import annotations

import argparse
import sys
import time

import _results  # noqa: F401 - puts the repository on sys.path
import numpy as np

from feeddrive_ros.applications import bags_from_batch
from feeddrive_ros.applications.campaign import shipped_axes

COUNT = 25e-9          # the plant's encoder resolution [m]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeat', type=int, default=2)
    a = ap.parse_args(argv)
    truth = shipped_axes()
    out = {}
    for preset in ('paper_sine', 'paper_sweep'):
        walls, logs = {}, {}
        for kernels in ('array', 'scalar'):
            best = float('inf')
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                logs[kernels] = bags_from_batch.simulate(preset, truth, kernels=kernels)
                best = min(best, time.perf_counter() - t0)
            walls[kernels] = best
            print(f'{preset}, {kernels}: {best:.2f} s ({logs[kernels].t.size} samples)',
                  flush=True)
        arr, sc = logs['array'], logs['scalar']
        dq = np.abs(sc.position - arr.position)
        row = {'samples': int(arr.t.size), 'array_s': walls['array'],
               'scalar_s': walls['scalar'], 'speedup': walls['array'] / walls['scalar'],
               'max_position_diff_counts': float(dq.max() / COUNT),
               'samples_identical': float(np.mean(np.all(dq == 0, axis=1))),
               'max_command_diff_n': float(np.abs(sc.command - arr.command).max())}
        print(f'{preset}: {row}', flush=True)
        out[preset] = row
    _results.save('bags_from_batch_speed', out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
