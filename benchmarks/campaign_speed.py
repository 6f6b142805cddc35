"""Campaign speed: configurations A-F x 2 speeds x 10 trials (issue: the paper end to end).

    .venv/bin/python benchmarks/campaign_speed.py                  # ~2 minutes
    .venv/bin/python benchmarks/campaign_speed.py --baseline-trials 10   # the whole loop, ~9 min

* campaign: :func:`feeddrive_ros.applications.campaign.run_campaign`, the batch engine, one process
  per speed on the 2 cores (best of ``--repeat``);
* baseline: a straightforward loop, one trial at a time: for every cell and seed a
  one-trial plant and controller and :func:`~feeddrive_ros.core.simulation.run_closed_loop`,
  then the same metrics. It runs ``--baseline-trials`` seeds per cell (default 1) and is
  scaled to 10 per cell (every trial of a cell costs the same: same steps, same code);
  its metrics are checked equal to the campaign's trials with the same seeds.

The controller uses the shipped Table 1 files here (the identification step is timed by
``benchmarks/identifier_speed.py``). Results are printed and written to
``benchmarks/results/campaign_speed_<time>.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'benchmarks'))

from _results import save  # noqa: E402

from feeddrive_ros.applications.campaign import SPEEDS, run_campaign, shipped_axes  # noqa: E402
from feeddrive_ros.core.batch import START_TIME, TAIL, evaluate  # noqa: E402
from feeddrive_ros.core.contouring import (  # noqa: E402
    CONFIGURATIONS,
    ContouringController,
    ControllerConfig,
)
from feeddrive_ros.core.friction import FrictionMap  # noqa: E402
from feeddrive_ros.core.plant import PlantConfig, SimulatedPlant  # noqa: E402
from feeddrive_ros.core.simulation import run_closed_loop  # noqa: E402
from feeddrive_ros.core.trajectory import PRESETS, generate  # noqa: E402


def one_trial(preset, conf, seed, axes):
    ref = generate(PRESETS[preset], START_TIME)
    fc, obs = CONFIGURATIONS[conf]
    cfg = ControllerConfig(mass=tuple(a.mass for a in axes), friction_compensation=fc,
                           disturbance_observer=obs)
    ctl = ContouringController(cfg, FrictionMap.for_axes(fc, axes) if fc != 'none' else None)
    plant = SimulatedPlant([a.mass for a in axes], FrictionMap.for_axes('gaussian', axes),
                           PlantConfig(seed=seed), initial_position=ref.p[0])
    steps = int(round((START_TIME + PRESETS[preset].duration + TAIL) / 0.005)) + 1
    log = run_closed_loop(ref, ctl, plant, steps=steps)
    return evaluate(log.t, log.position, ref)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--trials', type=int, default=10)
    ap.add_argument('--baseline-trials', type=int, default=1)
    ap.add_argument('--repeat', type=int, default=2)
    a = ap.parse_args(argv)
    axes = shipped_axes()
    confs = list('ABCDEF')
    walls, results = [], None
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        results = run_campaign(axes, axes, confs, trials=a.trials, workers=2,
                               progress=lambda s: print('  ' + s, flush=True))
        walls.append(time.perf_counter() - t0)
    wall = min(walls)
    print(f'campaign {len(confs)} x {len(SPEEDS)} x {a.trials}: {wall:.2f} s (runs: '
          f'{", ".join(f"{w:.2f}" for w in walls)})', flush=True)
    t0 = time.perf_counter()
    n_base, same = 0, True
    for preset in SPEEDS:
        r = results[preset]
        for ci, conf in enumerate(confs):
            for seed in r.seeds[:a.baseline_trials]:
                m = one_trial(preset, conf, seed, axes)
                same &= m == r.metrics[ci][r.seeds.index(seed)]
                n_base += 1
        print(f'  baseline: {preset} done ({time.perf_counter() - t0:.1f} s, {n_base} trials)',
              flush=True)
    base_measured = time.perf_counter() - t0
    base = base_measured * (len(confs) * len(SPEEDS) * a.trials) / n_base
    res = {'campaign_s': wall, 'campaign_runs_s': walls, 'baseline_trials_run': n_base,
           'baseline_measured_s': base_measured, 'baseline_for_all_trials_s': base,
           'ratio': base / wall, 'baseline_metrics_equal': bool(same),
           'trials': a.trials, 'configurations': ''.join(confs)}
    print(f'\n| figure | time | ratio |\n|---|---|---|\n'
          f'| campaign A-F x 2 speeds x {a.trials} trials, batch engine, 2 processes | '
          f'{wall:.2f} s | 1 |\n'
          f'| one trial at a time ({n_base} trials run, {base_measured:.1f} s; scaled to '
          f'{len(confs) * len(SPEEDS) * a.trials}) | {base:.1f} s | {base / wall:.1f}x |')
    print(f'baseline metrics equal to the campaign\'s: {same}')
    save('campaign_speed', res)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
