"""Study speed and the tuning goal (issue 18): Monte-Carlo on Dask against one process.

    .venv/bin/python benchmarks/study_speed.py                      # both parts, ~15 min
    .venv/bin/python benchmarks/study_speed.py --part monte-carlo --draws 2000
    .venv/bin/python benchmarks/study_speed.py --part tuning --output reports/study

**Monte-Carlo** (``--part monte-carlo``): the paper's gains, configuration F, the 9.5 mm/s
circle (eq. 13), ``--draws`` plant draws (friction x U(0.9, 1.1), mass error U(-10, +10) %,
one noise seed each), ``--chunk`` draws per batch:

* baseline: :func:`feeddrive_ros.applications.study.run_monte_carlo` with ``client=None``: the batch
  engine in this process, one chunk after the other;
* Dask: the same chunks as tasks on an embedded ``LocalCluster`` of 1 and of 2 worker
  processes (1 thread each), in the same run; the cluster's start (and the workers'
  imports) is timed apart;
* the three results are checked equal draw for draw.

Figures: Dask (1 worker) / baseline (the engine's overhead; goal <= 1.2) and baseline /
Dask (2 workers) (the scaling on this 2-core machine), in wall-clock time and in CPU time
(this process + every worker process and its nanny, from psutil): on a machine other jobs
load, the CPU-time ratio is the steadier figure of the overhead.

**Tuning** (``--part tuning``): ``python -m feeddrive_ros.study`` from the paper's gains,
``--trials`` (300) trials for configuration F, worst-case max contour error over friction
drift 0.9-1.1 and mass error +/-10 % (3 x 3 grid), with ``--spot-check`` (both gain sets'
worst-case draws through the nodes over DDS); the figures are read back from its study.
Goal: the tuned worst case at least 30 % below the paper gains'. The grid's worst case is
checked on 200 random draws inside the box as well (other noise seeds), for both gain sets.

Results are printed and written to ``benchmarks/results/study_speed_<time>.json``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'benchmarks'))

import numpy as np  # noqa: E402
from _results import save  # noqa: E402


def _cpu_seconds() -> float:
    """CPU time [s] of this process and its parent (a Dask worker and its nanny)."""
    import psutil
    me = psutil.Process()
    total = 0.0
    for p in (me, me.parent()):
        if p is not None:
            t = p.cpu_times()
            total += t.user + t.system
    return total


def _warm_up() -> None:
    import feeddrive_ros.applications.campaign  # noqa: F401
    import feeddrive_ros.applications.study  # noqa: F401


def monte_carlo(draws: int, chunk: int) -> dict:
    from dask.distributed import Client

    from feeddrive_ros.applications import study
    from feeddrive_ros.core.tuning import PAPER_GAINS, PlantSample
    sample = PlantSample.random(draws, seed=1)
    out = {'draws': draws, 'chunk': chunk, 'circle': 'paper_circle_high',
           'configuration': 'F', 'load_before': os.getloadavg()}
    t0, c0 = time.perf_counter(), time.process_time()
    base = study.run_monte_carlo(PAPER_GAINS, sample, client=None, chunk=chunk, progress=True)
    out['baseline_s'] = time.perf_counter() - t0
    out['baseline_cpu_s'] = time.process_time() - c0
    print(f'baseline (one process): {out["baseline_s"]:.1f} s, CPU {out["baseline_cpu_s"]:.1f} s',
          flush=True)
    for n in (1, 2):
        t0 = time.perf_counter()
        cluster = study.local_cluster(n)
        client = Client(cluster)
        client.wait_for_workers(n)
        client.run(_warm_up)            # imports on the workers: part of the start, not the run
        out[f'cluster_start_{n}_s'] = time.perf_counter() - t0
        try:
            w0 = client.run(_cpu_seconds)
            t0, c0 = time.perf_counter(), time.process_time()
            res = study.run_monte_carlo(PAPER_GAINS, sample, client=client, chunk=chunk,
                                        progress=True)
            out[f'dask_{n}_s'] = time.perf_counter() - t0
            w1 = client.run(_cpu_seconds)
            # this process (driver and scheduler) + every worker and its nanny
            out[f'dask_{n}_cpu_s'] = (time.process_time() - c0 +
                                      sum(w1[k] - w0[k] for k in w1 if k in w0))
        finally:
            client.close()
            cluster.close()
        if not np.array_equal(res, base):
            raise SystemExit(f'dask with {n} worker(s) gave other results than the baseline')
        print(f'dask, {n} worker(s): {out[f"dask_{n}_s"]:.1f} s, CPU {out[f"dask_{n}_cpu_s"]:.1f} s '
              f'(cluster start {out[f"cluster_start_{n}_s"]:.1f} s)', flush=True)
    out['overhead_ratio'] = out['dask_1_s'] / out['baseline_s']
    out['overhead_ratio_cpu'] = out['dask_1_cpu_s'] / out['baseline_cpu_s']
    out['overhead_ratio_cpu_2'] = out['dask_2_cpu_s'] / out['baseline_cpu_s']
    out['speedup_2_vs_baseline'] = out['baseline_s'] / out['dask_2_s']
    out['speedup_2_vs_1'] = out['dask_1_s'] / out['dask_2_s']
    out['load_after'] = os.getloadavg()
    um = base[:, 0] * 1e6
    out['max_error_um'] = {'mean': float(um.mean()), 'p50': float(np.percentile(um, 50)),
                           'p99': float(np.percentile(um, 99)), 'max': float(um.max())}
    return out


def tuning(output: Path, trials: int, domain_id: int | None, resume: bool,
           box_draws: int = 200) -> dict:
    from feeddrive_ros.applications import study
    args = ['--output', str(output), '--trials', str(trials), '--configuration', 'F',
            '--circles', 'paper_circle_high', '--metric', 'max_error', '--aggregate', 'worst',
            '--friction-drift', '0.9:1.1', '--mass-error=-10:10', '--grid', '3',
            '--spot-check', '--overwrite']
    if resume:
        args.append('--resume')
    if domain_id is not None:
        args += ['--domain-id', str(domain_id)]
    t0 = time.perf_counter()
    code = study.main(args)
    wall = time.perf_counter() - t0
    optuna = study._optuna()
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    s = optuna.load_study(study_name=study.STUDY_NAME, storage=JournalStorage(
        JournalFileBackend(str(output / study.JOURNAL))))
    best = study.best_feasible(s)
    paper = s.trials[0]
    report = (output / 'report.md').read_text()
    spot = report.split('## Through the nodes over DDS', 1)[-1].strip() \
        if '## Through the nodes over DDS' in report else ''
    st = optuna.trial.TrialState
    # the grid's worst case checked on random draws inside the box (other noise seeds too)
    from feeddrive_ros.core.tuning import PAPER_GAINS, PlantSample, gains_of
    box = PlantSample.random(box_draws, seed=1001)
    worst_box = {name: float(study.run_monte_carlo(g, box, chunk=100)[:, 0].max() * 1e6)
                 for name, g in (('paper', PAPER_GAINS), ('tuned', gains_of(best.params)))}
    return {'exit_code': code, 'box_draws': box_draws, 'box_worst_um': worst_box,
            'box_reduction': 1 - worst_box['tuned'] / worst_box['paper'], 'wall_s': wall, 'trials': len(s.trials),
            'pruned': sum(t.state == st.PRUNED for t in s.trials),
            'infeasible': sum(t.state == st.COMPLETE and not t.user_attrs.get('feasible')
                              for t in s.trials),
            'paper_worst_um': paper.user_attrs['objective_um'],
            'best_trial': best.number, 'best_worst_um': best.value,
            'reduction': 1 - best.value / paper.user_attrs['objective_um'],
            'goal_met': best.value <= 0.7 * paper.user_attrs['objective_um'],
            'best_params': best.params, 'spot_check': spot}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--part', choices=('monte-carlo', 'tuning', 'all'), default='all')
    ap.add_argument('--draws', type=int, default=10000)
    ap.add_argument('--chunk', type=int, default=1000)
    ap.add_argument('--trials', type=int, default=300)
    ap.add_argument('--output', default=str(ROOT / 'reports' / 'study'))
    ap.add_argument('--resume', action='store_true', help='continue the tuning study')
    ap.add_argument('--domain-id', type=int, default=None)
    a = ap.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    results = {'date': time.strftime('%Y-%m-%d %H:%M:%S'), 'cpus': os.cpu_count()}
    if a.part in ('monte-carlo', 'all'):
        results['monte_carlo'] = mc = monte_carlo(a.draws, a.chunk)
        print(f'Monte-Carlo {a.draws} draws: baseline {mc["baseline_s"]:.1f} s, Dask 1 worker '
              f'{mc["dask_1_s"]:.1f} s ({mc["overhead_ratio"]:.3f}x, goal <= 1.2), 2 workers '
              f'{mc["dask_2_s"]:.1f} s (speed-up {mc["speedup_2_vs_baseline"]:.2f}x over the '
              f'baseline, {mc["speedup_2_vs_1"]:.2f}x over 1 worker); CPU time: baseline '
              f'{mc["baseline_cpu_s"]:.1f} s, Dask 1 worker {mc["dask_1_cpu_s"]:.1f} s '
              f'({mc["overhead_ratio_cpu"]:.3f}x), 2 workers {mc["dask_2_cpu_s"]:.1f} s '
              f'({mc["overhead_ratio_cpu_2"]:.3f}x)')
    if a.part in ('tuning', 'all'):
        results['tuning'] = tu = tuning(Path(a.output), a.trials, a.domain_id, a.resume)
        print(f'tuning: {tu["trials"]} trials ({tu["pruned"]} pruned) in {tu["wall_s"]:.0f} s; '
              f'worst case paper {tu["paper_worst_um"]:.4f} um, tuned {tu["best_worst_um"]:.4f} '
              f'um: {100 * tu["reduction"]:.1f} % below (goal >= 30 %: '
              f'{"met" if tu["goal_met"] else "not met"}); over {tu["box_draws"]} random draws '
              f'in the box: paper {tu["box_worst_um"]["paper"]:.4f} um, tuned '
              f'{tu["box_worst_um"]["tuned"]:.4f} um ({100 * tu["box_reduction"]:.1f} % below)'
              f'\n{tu["spot_check"]}')
    save('study_speed', results)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
