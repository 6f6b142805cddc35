"""Tuning and robustness studies of the controller: Optuna on the batch engine, run on Dask.

    python -m feeddrive_ros.study --output reports/study --trials 300          # tune F
    python -m feeddrive_ros.study --output runs/s1 --scheduler tcp://HOST:8786  # on a cluster
    python -m feeddrive_ros.study --output runs/s1 --resume                     # after Ctrl-C
    python -m feeddrive_ros.study --output runs/mc --monte-carlo 10000          # fixed gains

**Tuning.** Each trial is a set of controller parameters (``--space NAME=LOW:HIGH[:log]``,
the ``controller`` node's parameter names: the gains ``k_v.tangential``, ``k_v.normal``,
``k_p.tangential``, ``k_p.normal``, ``observer.k_ev``, ``observer.k_ed``, run per batch row,
and ``max_force``, ``v_min``, ``observer.bandwidth``, ``observer.damping``, one
ControllerConfig per distinct set of their values), judged on the
chosen circles (``--circles``) over a sample of plant variations (``--friction-drift``,
``--mass-error``, ``--grid``, ``--seeds``): the max contour error, the quadrant glitch or
the RMS (``--metric``), worst case or mean over the sample (``--aggregate``). The first
trial is the paper's gains. Optuna's TPE searches by default, CMA-ES with ``--sampler
cmaes``. Constraints (``Trial.set_constraint``, which TPE honours; CMA-ES gets a penalty): the
command never saturates, the observer's poles are stable, and the stability margin of
:func:`feeddrive_ros.core.tuning.stability_margin` holds (``--margin-db``). A trial whose
first revolution is already hopeless is pruned there (:class:`HopelessPruner`).

**Dask.** Trials run as Dask tasks, ``--chunk`` trials per task in one vectorised batch
(the batch engine's cost is per step, not per row), on an embedded ``LocalCluster``
(``--workers`` processes of one thread, on 127.0.0.1) or on the cluster of
``--scheduler``. The Optuna storage is an ``optuna_integration.DaskStorage`` on the
scheduler, so every worker reports intermediate values and asks the pruner through it;
under it, a journal file (``study.journal`` in ``--output``, or ``--storage URL``) keeps
every finished trial. The driver asks one generation of trials at a time and tells them in
trial order once the generation is back, so the same seed on the same cluster gives the
same study. Ctrl-C keeps the finished trials; ``--resume`` continues to ``--trials``.
A worker lost mid-study loses only the trials of its running task (marked FAIL, asked
again).

**Results** in ``--output``: ``tuned.yaml`` (a parameter file every node loads:
``controller --ros-args --params-file tuned.yaml``), ``report.md`` with the best gains
beside the paper's, ``history.png``, ``importance.png``, ``robustness.png`` (worst-case
contour error over the sample for both gain sets), ``trials.csv``, and with
``--spot-check`` the worst-case draw of both gain sets through the nodes over DDS.

**Monte-Carlo** (``--monte-carlo N``): the gains of ``--gains FILE`` (a ``tuned.yaml``;
default the paper's) over N uniform plant draws in the box, as Dask tasks;
``monte_carlo.md``, ``monte_carlo.csv``, ``monte_carlo.png``.
"""

from __future__ import annotations

import argparse
import csv
import io
import logging
import math
import os
import signal
import sys
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..core.contouring import ControllerConfig
from ..core.errors import ConfigError
from ..core.tuning import (
    AGGREGATES,
    CONFIG_PARAMETERS,
    DEFAULTS,
    METRICS,
    MONOTONE,
    PAPER_GAINS,
    SEARCHABLE,
    TUNABLE,
    Dimension,
    PlantSample,
    TrialOutcome,
    default_space,
    effective_observer_gains,
    gains_of,
    objective_of,
    parse_space,
    simulate,
    stability_margin,
    with_parameters,
)
from ..io.figures import save_figure

# DaskStorage unpickles on every worker with an ExperimentalWarning; once is enough
warnings.filterwarnings('ignore', message='DaskStorage is experimental')

STUDY_NAME = 'feeddrive'
JOURNAL = 'study.journal'
CIRCLES = ('paper_circle_low', 'paper_circle_high')
#: objective given to a trial that is not simulated (unstable loop) [um]: the circle's
#: radius scale, far above any contour error a stable loop shows
UNSTABLE_UM = 1.0e4
#: CMA-ES has no constraints: each violated constraint adds this to the objective [um]
PENALTY_UM = 100.0
#: non-monotone metrics (RMS): prune when the first revolution is this much worse than
#: the best finished trial (a heuristic; max and glitch use the exact bound, factor 1)
RMS_PRUNE_FACTOR = 1.5


# --- evaluators (run on the Dask workers) --------------------------------------------

class Evaluator:
    """What a study minimises: ``evaluate`` runs one chunk of trials in one process.

    ``hook(partials)`` (or None) takes ``{trial number: first-revolution objective}``
    and returns the numbers pruned there.
    """

    metric = 'max_error'

    def evaluate(self, items: Sequence[tuple[int, dict]], hook) -> list[TrialOutcome]:
        raise NotImplementedError


@dataclass
class ContourObjective(Evaluator):
    """Contour error of the controller on circles over a plant sample (the batch engine)."""

    sample: PlantSample
    circles: tuple[str, ...] = ('paper_circle_high',)
    configuration: str = 'F'
    metric: str = 'max_error'
    aggregate: str = 'worst'
    margin_db: float = 6.0
    cycles: float | None = None

    def __post_init__(self) -> None:
        check_objective(self.circles, self.configuration, self.metric, self.aggregate,
                        self.margin_db, self.cycles)

    def axes(self):
        from .campaign import shipped_axes
        return shipped_axes()

    def evaluate(self, items, hook) -> list[TrialOutcome]:
        axes = self.axes()
        out = {n: TrialOutcome(n, dict(p), None) for n, p in items}
        live = []
        for n, p in items:
            m = stability_margin(p, masses=tuple(a.mass for a in axes),
                                 gain_db=self.margin_db, configuration=self.configuration)
            out[n].constraints = {'stability': m.radius - 1.0,
                                  'observer_poles': m.observer_radius - 1.0,
                                  'saturation': 0.0}
            if m.stable:
                live.append(n)
            else:
                out[n].value = UNSTABLE_UM          # not simulated: the loop is unstable
        params = dict(items)
        rows: dict[int, list] = {n: [] for n in live}
        s = len(self.sample)
        for ci, preset in enumerate(self.circles):
            if not live:
                break
            sample = self.sample.take(np.tile(np.arange(s), len(live)))
            gains = [params[n] for n in live for _ in range(s)]
            order = list(live)
            checkpoint = None
            if hook is not None and ci == 0:
                def checkpoint(cp, order=order):
                    partials = {n: objective_of(cp.partial[i * s:(i + 1) * s], self.metric,
                                                self.aggregate)
                                for i, n in enumerate(order)}
                    for n, v in partials.items():
                        out[n].partial = v
                    pruned = set(hook(partials))
                    for n in pruned:
                        out[n].pruned = True
                    return any(n not in pruned for n in order)
            res = simulate(preset, gains, sample, axes, axes, self.configuration,
                           cycles=self.cycles, checkpoint=checkpoint)
            if res is None:
                break
            for i, n in enumerate(order):
                for j in range(s):
                    r = res[i * s + j]
                    rows[n].append((preset, j, r))
            live = [n for n in live if not out[n].pruned]
        for n, rs in rows.items():
            o = out[n]
            if o.pruned or not rs:
                continue
            o.value = objective_of([r.metrics for _, _, r in rs], self.metric, self.aggregate)
            o.constraints['saturation'] = max(r.peak_force_ratio - 1.0 + r.saturated_samples
                                              for _, _, r in rs)
            o.rows = [{'circle': p, 'drift': float(self.sample.drift[j]),
                       'mass_scale': float(self.sample.mass_scale[j]),
                       'seed': int(self.sample.seed[j]),
                       **{f'{k}_um': getattr(r.metrics, k) * 1e6 for k in METRICS},
                       'saturated_samples': r.saturated_samples} for p, j, r in rs]
        return [out[n] for n, _ in items]


@dataclass
class SyntheticObjective(Evaluator):
    """A function with a known optimum, for tests and for checking a cluster set-up.

    ``f = 100 sum_i ((log x_i - log x*_i) / log(high_i / low_i))^2`` [um] with the
    optimum ``x*`` at the geometric centre of each dimension (or ``optimum``); the first
    revolution's value is ``f / 2``. ``kill_at``: the worker running that trial number
    kills its own process once (a lost worker), remembered in the file ``kill_marker``.
    ``block_from``: a task with a trial numbered that or higher runs until the file
    ``block_marker`` exists (a long trial, for interrupting a study in tests).
    """

    dims: tuple[Dimension, ...]
    optimum: dict | None = None
    kill_at: int | None = None
    kill_marker: str | None = None
    block_from: int | None = None
    block_marker: str | None = None
    metric = 'max_error'

    def best_point(self) -> dict[str, float]:
        return dict(self.optimum or {d.name: math.sqrt(d.low * d.high) for d in self.dims})

    def value(self, p: Mapping[str, float]) -> float:
        opt = self.best_point()
        return 100.0 * sum(((math.log(p[d.name]) - math.log(opt[d.name]))
                            / math.log(d.high / d.low)) ** 2 for d in self.dims)

    def evaluate(self, items, hook) -> list[TrialOutcome]:
        if self.kill_at is not None and any(n == self.kill_at for n, _ in items):
            marker = Path(self.kill_marker)
            if not marker.exists():
                marker.write_text(str(os.getpid()))
                os.kill(os.getpid(), signal.SIGKILL)
        if self.block_from is not None and any(n >= self.block_from for n, _ in items):
            t0 = time.monotonic()       # a long trial: runs until block_marker exists (<= 30 s)
            while not Path(self.block_marker).exists() and time.monotonic() - t0 < 30:
                time.sleep(0.01)
        out = [TrialOutcome(n, dict(p), None, constraints={'stability': -1.0})
               for n, p in items]
        pruned = set(hook({o.number: 0.5 * self.value(o.params) for o in out})) if hook else ()
        for o in out:
            o.partial = 0.5 * self.value(o.params)
            o.pruned = o.number in pruned
            o.value = None if o.pruned else self.value(o.params)
        return out


def check_objective(circles, configuration, metric, aggregate, margin_db, cycles) -> None:
    """Refuse a bad objective before any work, naming the option."""
    from ..core.contouring import ALL_CONFIGURATIONS
    if not circles:
        raise ConfigError('circles', 'is empty', '')
    for c in circles:
        if c not in CIRCLES:
            raise ConfigError('circles', f'must be among {", ".join(CIRCLES)}', c)
    if configuration not in ALL_CONFIGURATIONS:
        raise ConfigError('configuration', f'must be one of {", ".join(ALL_CONFIGURATIONS)}',
                          configuration)
    if metric not in METRICS:
        raise ConfigError('metric', f'must be one of {", ".join(METRICS)}', metric)
    if aggregate not in AGGREGATES:
        raise ConfigError('aggregate', f'must be one of {", ".join(AGGREGATES)}', aggregate)
    if not (math.isfinite(margin_db) and margin_db >= 0):
        raise ConfigError('margin-db', 'must be >= 0 dB', margin_db)
    if cycles is not None and not (math.isfinite(cycles) and cycles > 0):
        raise ConfigError('cycles', 'must be > 0 (turns of the circle)', cycles)


# --- Optuna pieces -------------------------------------------------------------------

def _optuna():
    import optuna
    warnings.filterwarnings('ignore', category=optuna.exceptions.ExperimentalWarning)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _pruner_class():
    optuna = _optuna()

    class HopelessPruner(optuna.pruners.BasePruner):
        """Prune a trial whose first-revolution objective is worse than ``factor`` x the
        best feasible finished trial. For a maximum (contour error, glitch) the first
        revolution's value can only grow over the run, so with factor 1 a pruned trial
        could never have been the best."""

        def __init__(self, factor: float = 1.0) -> None:
            self.factor = factor

        def prune(self, study, trial) -> bool:
            step = trial.last_step
            if step is None:
                return False
            best = [t.value for t in study.get_trials(
                deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
                if t.user_attrs.get('feasible') and t.value is not None]
            if not best:
                return False
            return trial.intermediate_values[step] > self.factor * min(best)
    return HopelessPruner


def hopeless_pruner(metric: str):
    return _pruner_class()(1.0 if metric in MONOTONE else RMS_PRUNE_FACTOR)


def make_sampler(kind: str, dims: Sequence[Dimension], seed: int, start: dict | None):
    optuna = _optuna()
    if kind == 'tpe':
        # constraints: each trial's Trial.set_constraint values, which TPE reads
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True,
                                          n_startup_trials=min(10, max(2, len(dims) + 2)))
    if kind == 'cmaes':
        # starts at the centre of the (log) space; x0 is deprecated since Optuna 4.9 and
        # the start point is the study's first (enqueued) trial anyway
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    raise ConfigError('sampler', 'must be tpe or cmaes', kind)


def distributions(dims: Sequence[Dimension]) -> dict:
    optuna = _optuna()
    return {d.name: optuna.distributions.FloatDistribution(d.low, d.high, log=d.log)
            for d in dims}


def _chunk_task(evaluator: Evaluator, items, storage, study_name: str, prune: bool):
    """One Dask task: ``items`` = [(number, trial_id, params)] evaluated in one batch;
    the first revolution is reported to the shared storage and judged by the pruner."""
    hook = None
    if prune and storage is not None:
        optuna = _optuna()
        study = optuna.load_study(study_name=study_name, storage=storage,
                                  pruner=hopeless_pruner(evaluator.metric))
        trials = {n: optuna.trial.Trial(study, tid) for n, tid, _ in items}

        def hook(partials):
            pruned = []
            for n, v in partials.items():
                trials[n].report(float(v), 1)
                if trials[n].should_prune():
                    pruned.append(n)
            return pruned
    return evaluator.evaluate([(n, p) for n, _, p in items], hook)


def local_cluster(workers: int):
    """The embedded cluster: ``workers`` processes of one thread each, on 127.0.0.1 only,
    no dashboard. A task whose worker dies is not retried (allowed-failures 0): its
    trials are marked FAIL and asked again, the rest of the study goes on."""
    import dask
    from dask.distributed import LocalCluster
    if not (isinstance(workers, int) and workers >= 1):
        raise ConfigError('workers', 'must be an integer >= 1', workers)
    dask.config.set({'distributed.scheduler.allowed-failures': 0,
                     # the statistical profiler samples each worker's stack every 10 ms and
                     # the system monitor every 0.5 s: CPU the batches need more
                     'distributed.worker.profile.enabled': False,
                     'distributed.admin.system-monitor.interval': '2s'})
    # the worker processes inherit an ignored SIGINT: Ctrl-C in a terminal reaches the whole
    # process group, and it is the driver's to handle (it stops and keeps what finished)
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            host='127.0.0.1', dashboard_address='127.0.0.1:0',
                            silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)


@dataclass
class StudyRun:
    """What :func:`run_study` leaves: the Optuna study (journal-backed) and its figures."""

    study: object
    best: object | None                      # FrozenTrial: best feasible COMPLETE trial
    finished: int                            # COMPLETE + PRUNED trials
    failed: int
    interrupted: bool = False
    wall: float = 0.0
    generation: int = 0
    outcomes: dict = field(default_factory=dict)


def finished_count(study) -> int:
    optuna = _optuna()
    st = optuna.trial.TrialState
    return sum(t.state in (st.COMPLETE, st.PRUNED) for t in study.get_trials(deepcopy=False))


def best_feasible(study):
    optuna = _optuna()
    ok = [t for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
          if t.user_attrs.get('feasible') and t.value is not None]
    return min(ok, key=lambda t: (t.value, t.number)) if ok else None


def open_storage(out: Path, storage_url: str | None, resume: bool):
    """The inner storage: ``storage_url`` or the journal file in ``out``."""
    optuna = _optuna()
    if storage_url:
        return optuna.storages.get_storage(storage_url)
    path = out / JOURNAL
    if path.exists() and not resume:
        raise FileExistsError(f'{path}: holds an earlier study; pass --resume to continue it '
                              'or choose another --output')
    if resume and not path.exists():
        raise FileNotFoundError(f'{path}: no study to resume')
    out.mkdir(parents=True, exist_ok=True)
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    return JournalStorage(JournalFileBackend(str(path)))


def run_study(evaluator: Evaluator, dims: Sequence[Dimension], n_trials: int, out: Path,
              client, *, seed: int = 1, sampler: str = 'tpe', chunk: int = 8,
              generation: int | None = None, resume: bool = False, prune: bool = True,
              start: dict | None = None, settings: dict | None = None,
              storage_url: str | None = None, progress: bool = True,
              stop: threading.Event | None = None, on_result=None) -> StudyRun:
    """Minimise ``evaluator`` over ``dims`` until ``n_trials`` trials have finished.

    ``start`` (e.g. the paper's gains) is the first trial of a new study. ``settings``
    are kept with the study; ``resume`` refuses a study made with other settings.
    ``stop`` set (Ctrl-C sets it: SIGINT is handled while this runs in the main thread)
    ends the study: the trials already back are told, the running ones marked FAIL.
    ``on_result(outcomes)`` is called as each task comes back.
    """
    optuna = _optuna()
    from dask.distributed import wait as dask_wait
    from optuna_integration import DaskStorage
    stop = stop or threading.Event()
    main = threading.current_thread() is threading.main_thread()
    old_handler = None
    if main:
        def on_sigint(signum, frame):
            stop.set()                          # a second Ctrl-C raises KeyboardInterrupt
            signal.signal(signal.SIGINT, old_handler or signal.default_int_handler)
        old_handler = signal.signal(signal.SIGINT, on_sigint)
    try:
        return _run_study(optuna, DaskStorage, dask_wait, evaluator, dims, n_trials, out,
                          client, seed, sampler, chunk, generation, resume, prune, start,
                          settings, storage_url, progress, stop, on_result)
    finally:
        if main:
            signal.signal(signal.SIGINT, old_handler or signal.default_int_handler)


def _run_study(optuna, DaskStorage, dask_wait, evaluator, dims, n_trials, out, client, seed,
               sampler, chunk, generation, resume, prune, start, settings, storage_url,
               progress, stop, on_result) -> StudyRun:
    if not (isinstance(n_trials, int) and n_trials >= 1):
        raise ConfigError('trials', 'must be an integer >= 1', n_trials)
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ConfigError('chunk', 'must be an integer >= 1', chunk)
    settings = dict(settings or {}, space=[str(d) for d in dims], sampler=sampler)
    inner = open_storage(Path(out), storage_url, resume)
    storage = DaskStorage(storage=inner, client=client)
    if resume:
        study = optuna.load_study(study_name=STUDY_NAME, storage=storage)
        old = study.user_attrs.get('settings', {})
        for k in sorted(set(old) | set(settings)):
            if k not in ('generation',) and old.get(k) != settings.get(k):
                raise ConfigError(k, f'differs from the study being resumed ({old.get(k)!r})',
                                  settings.get(k))
        generation = generation or old.get('generation')
        for t in study.get_trials(deepcopy=False,
                                  states=(optuna.trial.TrialState.RUNNING,
                                          optuna.trial.TrialState.WAITING)):
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)   # an interrupted run's
    else:
        study = optuna.create_study(study_name=STUDY_NAME, storage=storage,
                                    direction='minimize')
    workers = max(1, len(client.scheduler_info().get('workers', {})))
    generation = int(generation or chunk * workers)
    if not resume:
        study.set_user_attr('settings', dict(settings, generation=generation))
        if start and all(d.name in start and d.low <= start[d.name] <= d.high for d in dims):
            study.enqueue_trial({d.name: start[d.name] for d in dims})
    done0 = finished_count(study)
    study.sampler = make_sampler(sampler, dims, seed + done0, start)
    dist = distributions(dims)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_trials, initial=min(done0, n_trials), desc='study', unit='trial',
                   file=sys.stderr, dynamic_ncols=True)
    best = best_feasible(study)
    best_v = best.value if best else math.inf
    t0 = time.monotonic()
    interrupted = False
    outcomes: dict[int, TrialOutcome] = {}
    try:
        while finished_count(study) < n_trials:
            want = min(generation, n_trials - finished_count(study))
            asked = [study.ask(dist) for _ in range(want)]
            items = [(t.number, t._trial_id, dict(t.params)) for t in asked]
            futures = {}
            for i in range(0, len(items), chunk):
                part = items[i:i + chunk]
                f = client.submit(_chunk_task, evaluator, part, storage, STUDY_NAME, prune,
                                  pure=False, key=f'study-trials-{part[0][0]}-{part[-1][0]}')
                futures[f] = part
            got: dict[int, TrialOutcome] = {}
            failed: dict[int, str] = {}
            pending = set(futures)
            try:
                while pending and not stop.is_set():
                    try:                               # short waits: Ctrl-C is seen at once
                        done, pending = dask_wait(pending, timeout=0.25,
                                                  return_when='FIRST_COMPLETED')
                    except TimeoutError:
                        continue
                    for f in done:
                        try:
                            res = f.result()
                        except Exception as exc:       # a lost worker (KilledWorker), an error
                            for n, _, _ in futures[f]:
                                failed[n] = f'{type(exc).__name__}: {exc}'
                            continue
                        for o in res:
                            got[o.number] = o
                            if o.value is not None and o.feasible and o.value < best_v:
                                best_v = o.value
                        if on_result is not None:
                            on_result(res)
                        if bar is not None:
                            bar.update(len(res))
                            bar.set_postfix_str(f'best {best_v:.4f} um'
                                                if math.isfinite(best_v) else 'best -')
            except KeyboardInterrupt:
                stop.set()
            if stop.is_set():
                interrupted = True
                for f in pending:
                    f.cancel()
            for t in asked:                            # in trial order: reproducible
                o = got.get(t.number)
                if o is None:
                    t.set_user_attr('error', failed.get(t.number, 'interrupted'))
                    study.tell(t, state=optuna.trial.TrialState.FAIL)
                    continue
                outcomes[o.number] = o
                t.set_user_attr('constraints', {k: float(v) for k, v in o.constraints.items()})
                if sampler == 'tpe':                   # <= 0: satisfied (TPE reads them)
                    for k, v in o.constraints.items():
                        t.set_constraint(k, float(v))
                t.set_user_attr('feasible', bool(o.feasible))
                if o.partial is not None:
                    t.set_user_attr('first_revolution_um', float(o.partial))
                if o.rows:
                    t.set_user_attr('rows', o.rows)
                if o.pruned:                           # its first revolution was reported
                    study.tell(t, state=optuna.trial.TrialState.PRUNED)
                else:
                    v = float(o.value)
                    if sampler == 'cmaes' and not o.feasible:
                        v = min(v + PENALTY_UM * sum(c > 0 for c in o.constraints.values()),
                                UNSTABLE_UM)
                    t.set_user_attr('objective_um', float(o.value))
                    study.tell(t, v)
            if interrupted:
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    st = optuna.trial.TrialState
    trials = study.get_trials(deepcopy=False)
    return StudyRun(study, best_feasible(study), finished_count(study),
                    sum(t.state == st.FAIL for t in trials), interrupted,
                    time.monotonic() - t0, generation, outcomes)


# --- Monte-Carlo ---------------------------------------------------------------------

def _mc_task(gains: dict, sample: PlantSample, circle: str, configuration: str,
             cycles: float | None):
    from .campaign import shipped_axes
    axes = shipped_axes()
    res = simulate(circle, [gains] * len(sample), sample, axes, axes, configuration,
                   cycles=cycles)
    return np.array([[r.metrics.max_error, r.metrics.max_glitch, r.metrics.rms,
                      r.saturated_samples] for r in res])


def run_monte_carlo(gains: dict, sample: PlantSample, circle: str = 'paper_circle_high',
                    configuration: str = 'F', client=None, chunk: int = 500,
                    cycles: float | None = None, progress: bool = False) -> np.ndarray:
    """Fixed ``gains`` over every draw of ``sample``, ``chunk`` draws per batch: as Dask
    tasks on ``client``, or one batch after the other in this process (``client=None``).

    Returns an array (draws, 4): max contour error [m], max glitch [m], RMS [m],
    saturated samples.
    """
    if not (isinstance(chunk, int) and chunk >= 1):
        raise ConfigError('chunk', 'must be an integer >= 1', chunk)
    parts = [np.arange(i, min(i + chunk, len(sample))) for i in range(0, len(sample), chunk)]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(sample), desc='monte-carlo', unit='draw', file=sys.stderr)
    out = [None] * len(parts)
    if client is None:
        for i, idx in enumerate(parts):
            out[i] = _mc_task(gains, sample.take(idx), circle, configuration, cycles)
            if bar is not None:
                bar.update(len(idx))
    else:
        from dask.distributed import as_completed
        futs = {client.submit(_mc_task, gains, sample.take(idx), circle, configuration, cycles,
                              pure=False): i for i, idx in enumerate(parts)}
        for f in as_completed(list(futs)):
            out[futs[f]] = f.result()
            if bar is not None:
                bar.update(len(parts[futs[f]]))
    if bar is not None:
        bar.close()
    return np.concatenate(out)


# --- results -------------------------------------------------------------------------

def params_document(gains: Mapping[str, float], configuration: str, header: str = '') -> str:
    """The ROS 2 parameter file of a gain set, for the ``controller`` node in any
    namespace (``/**/controller``): ``k_v``, ``k_p``, ``observer.k_ev``, ``observer.k_ed``,
    and those of ``max_force``, ``v_min``, ``observer.bandwidth``, ``observer.damping``
    that ``gains`` names (a study that searched them), by the node's names. Keyed to the
    controller so that other nodes given the same file (they refuse parameters they do
    not declare) see none of it."""
    import yaml
    g = gains_of(gains)
    params = {'configuration': configuration,
              'k_v': [g['k_v.tangential'], g['k_v.normal']],
              'k_p': [g['k_p.tangential'], g['k_p.normal']]}
    obs = {'k_ev': g['observer.k_ev'], 'k_ed': g['observer.k_ed']}
    for k in CONFIG_PARAMETERS:
        if k in g:
            if k.startswith('observer.'):
                obs[k.split('.', 1)[1]] = g[k]
            else:
                params[k] = g[k]
    params['observer'] = obs
    doc = {'/**/controller': {'ros__parameters': params}}
    prefix = ''.join(f'# {line}\n' for line in header.splitlines()) if header else ''
    return prefix + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def load_gains(path: str | os.PathLike) -> dict[str, float]:
    """The gains of a parameter file written by :func:`params_document` (or by hand)."""
    import yaml
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
        p = next(iter(doc.values()))['ros__parameters']
    except (OSError, yaml.YAMLError, AttributeError, KeyError, StopIteration, TypeError) as exc:
        raise ConfigError('gains', f'is not a ROS 2 parameter file ({exc})', str(path)) from None
    out = {}
    obs = p.get('observer', {})
    for k, (field_, i) in TUNABLE.items():
        v = (p.get(field_) if i is not None else obs.get(field_, p.get(k)))
        if v is None:
            continue
        v = v[i] if i is not None else v
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError(k, 'must be a number > 0', v, source=str(path))
        out[k] = float(v)
    for k in CONFIG_PARAMETERS:             # the node's names, nested or dotted
        head, _, tail = k.partition('.')
        v = (p.get(head, {}).get(tail, p.get(k)) if tail and isinstance(p.get(head), dict)
             else p.get(k))
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(k, 'must be a number', v, source=str(path))
        try:
            with_parameters(ControllerConfig(), {k: float(v)}).validate()
        except ConfigError as exc:
            raise ConfigError(k, exc.reason, v, source=str(path)) from None
        out[k] = float(v)
    return gains_of(out)


def trials_csv(study) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    names = list(TUNABLE) + [k for k in CONFIG_PARAMETERS
                             if any(k in t.params for t in study.get_trials(deepcopy=False))]
    w.writerow(['number', 'state', 'value_um', 'first_revolution_um', 'feasible'] + names)
    for t in study.get_trials(deepcopy=False):
        g = gains_of(t.params)
        v = t.user_attrs.get('objective_um', t.value) if t.state.name == 'COMPLETE' else None
        w.writerow([t.number, t.state.name, '' if v is None else f'{v:.5f}',
                    f'{t.user_attrs.get("first_revolution_um", float("nan")):.5f}',
                    t.user_attrs.get('feasible', '')] + [f'{g.get(n, DEFAULTS[n]):.6g}'
                                                         for n in names])
    return buf.getvalue()


def importances(study) -> dict[str, float]:
    """Parameter importances (PED-ANOVA, no extra dependency) of the finished trials."""
    optuna = _optuna()
    done = [t for t in study.get_trials(deepcopy=False,
                                         states=(optuna.trial.TrialState.COMPLETE,))]
    if len(done) < 4:
        return {}
    try:
        ev = optuna.importance.PedAnovaImportanceEvaluator()
        return dict(optuna.importance.get_param_importances(study, evaluator=ev))
    except (RuntimeError, ValueError, ZeroDivisionError):
        return {}


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_history(study, path: Path, baseline: float | None) -> Path:
    optuna = _optuna()
    plt = _plt()
    st = optuna.trial.TrialState
    fig, ax = plt.subplots(figsize=(8, 4.2), dpi=110)
    ts = study.get_trials(deepcopy=False)
    ok = [t for t in ts if t.state == st.COMPLETE and t.user_attrs.get('feasible')]
    bad = [t for t in ts if t.state == st.COMPLETE and not t.user_attrs.get('feasible')]
    pr = [t for t in ts if t.state == st.PRUNED]
    ax.semilogy([t.number for t in ok], [t.value for t in ok], 'o', ms=3, label='feasible')
    if bad:
        ax.semilogy([t.number for t in bad], [min(t.user_attrs.get('objective_um', t.value),
                                                  UNSTABLE_UM) for t in bad], 'x', ms=3,
                    color='C3', label='infeasible (constraint violated)')
    if pr:
        ax.semilogy([t.number for t in pr],
                    [t.user_attrs.get('first_revolution_um', np.nan) for t in pr], 'v', ms=3,
                    color='0.6', label='pruned (first revolution)')
    best, xs, ys = math.inf, [], []
    for t in sorted(ok, key=lambda t: t.number):
        best = min(best, t.value)
        xs.append(t.number)
        ys.append(best)
    ax.step(xs, ys, where='post', color='k', lw=1.2, label='best so far')
    if baseline is not None:
        ax.axhline(baseline, color='C1', ls='--', lw=1, label=f"paper's gains {baseline:.3f} um")
    ax.set_xlabel('trial')
    ax.set_ylabel('objective [um]')
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    return path


def plot_importance(imp: Mapping[str, float], path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.2), dpi=110)
    names = list(imp)[::-1]
    ax.barh(names, [imp[n] for n in names], color='C0')
    ax.set_xlabel('importance (PED-ANOVA)')
    ax.set_title('parameter importances')
    fig.tight_layout()
    save_figure(fig, path)
    return path


def plot_robustness(paper_rows, best_rows, path: Path, metric: str = 'max_error') -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4), dpi=110)
    labels = [f"{r['circle'].replace('paper_circle_', '')}\nk={r['drift']:.2f}\n"
              f"m{100 * (r['mass_scale'] - 1):+.0f}%" for r in paper_rows]
    x = np.arange(len(paper_rows))
    key = f'{metric}_um'
    ax.bar(x - 0.2, [r[key] for r in paper_rows], 0.4, label="paper's gains", color='C1')
    ax.bar(x + 0.2, [r[key] for r in best_rows], 0.4, label='tuned gains', color='C0')
    for rows, c in ((paper_rows, 'C1'), (best_rows, 'C0')):
        ax.axhline(max(r[key] for r in rows), color=c, ls='--', lw=1)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=7)
    ax.set_ylabel(f'{metric.replace("_", " ")} [um]')
    ax.set_title('robustness sample: each plant draw (dashed: worst case)')
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis='y')
    fig.tight_layout()
    save_figure(fig, path)
    return path


def report_markdown(info: dict) -> str:
    g_best, g_paper = info['best_gains'], PAPER_GAINS
    lines = ['# Tuning study', '',
             f'Generated by `python -m feeddrive_ros.study` on {info["date"]}: configuration '
             f'{info["configuration"]}, {info["metric"]} ({info["aggregate"]} over the '
             f'sample) on {", ".join(info["circles"])}; sample: {info["sample"]}. Sampler '
             f'{info["sampler"]} (seed {info["seed"]}), {info["finished"]} finished trials '
             f'({info["pruned"]} pruned, {info["failed"]} failed), {info["generation"]} trials '
             f'per generation in tasks of {info["chunk"]}, on {info["cluster"]}; '
             f'{info["wall"]:.0f} s.', '']
    if info.get('interrupted'):
        lines += ['**INTERRUPTED:** the study stopped before its trial count; '
                  '`--resume` continues it.', '']
    lines += ['## Best gains beside the paper\'s', '',
              '| parameter | paper / default | tuned |', '|---|---|---|']
    for k in TUNABLE:
        lines.append(f'| `{k}` | {g_paper[k]:g} | {g_best[k]:.5g} |')
    for k in CONFIG_PARAMETERS:             # the searched non-gain parameters
        if k in g_best:
            lines.append(f'| `{k}` | {DEFAULTS[k]:g} | {g_best[k]:.5g} |')
    if g_best.get('observer.bandwidth', 0.0) > 0:
        k_ev, k_ed = effective_observer_gains(g_best)
        lines += ['', f'The tuned observer runs by bandwidth (as the node does): k_ev = '
                  f'{k_ev:.5g} 1/s, k_ed = {k_ed:.5g} 1/s^2 in place of `observer.k_ev`, '
                  '`observer.k_ed`.']
    lines += ['', '| | paper | tuned | change |', '|---|---|---|---|']
    pw, bw = info['paper_value'], info['best_value']
    lines.append(f'| objective [um] | {pw:.4f} | {bw:.4f} | {100 * (bw / pw - 1):+.1f} % |')
    if info.get('paper_margin') and info.get('best_margin'):
        pm, bm = info['paper_margin'], info['best_margin']
        lines.append(f'| spectral radius, +/-{pm.gain_db:g} dB | {pm.radius:.5f} | '
                     f'{bm.radius:.5f} | |')
    goal = info.get('goal')
    if goal is not None:
        lines += ['', f'Goal: worst case at least 30 % below the paper\'s: '
                  f'**{"met" if goal else "not met"}** ({100 * (1 - bw / pw):.1f} % below).']
    lines += ['', 'Parameter file: `tuned.yaml` (`controller --ros-args --params-file '
              'tuned.yaml`).', '',
              '## Constraints', '',
              '- saturation: the command never reaches `max_force` (the trial\'s; default '
              f'{DEFAULTS["max_force"]:g} N) on any draw;',
              '- observer poles: the discrete poles of eq. (11) inside the unit circle;',
              f'- stability margin: the linearised sampled loop (plant hold, backward-'
              f'difference velocity, eq. (10) per direction, the observer) keeps every pole '
              f'inside the unit circle for a loop gain anywhere in +/-{info["margin_db"]:g} dB '
              '(true mass 1/2 to 2 x nominal at 6 dB), both axes\' masses.', '',
              '## Robustness sample', '',
              '| circle | friction x | mass | seed | paper [um] | tuned [um] |',
              '|---|---|---|---|---|---|']
    key = f'{info["metric"]}_um'
    for rp, rb in zip(info['paper_rows'], info['best_rows']):
        lines.append(f'| {rp["circle"]} | {rp["drift"]:.3f} | {100 * (rp["mass_scale"] - 1):+.1f}'
                     f' % | {rp["seed"]} | {rp[key]:.4f} | {rb[key]:.4f} |')
    lines += ['', '## Plots', '', '- `history.png`: objective of every trial, best so far',
              '- `importance.png`: parameter importances (PED-ANOVA)',
              '- `robustness.png`: each draw of the sample, both gain sets', '']
    if info.get('importances'):
        lines += ['## Importances', '', '| parameter | importance |', '|---|---|']
        lines += [f'| `{k}` | {v:.3f} |' for k, v in info['importances'].items()]
        lines.append('')
    if info.get('spot'):
        lines += ['## Through the nodes over DDS', '', info['spot'], '']
    return '\n'.join(lines)


def spot_check(gains_files: Mapping[str, Path], draws: Mapping[str, dict], configuration: str,
               out: Path, cycles: float | None = None, domain_id: int | None = None,
               metric: str = 'max_error') -> str:
    """Each gain set's worst-case draw through the real nodes over DDS, beside the batch.

    The plant gets the draw (``sim.mass_scale``, ``sim.seed`` and per-axis truth files with
    the friction x drift); the controller the shipped files and the gain set's parameter
    file (``--params-file``), as a user would run it.
    """
    from ..io.axis_yaml import save_axis_file
    from .campaign import scaled_friction, shipped_axes
    from .experiment import run_experiment
    rows = [f'| gains | draw | batch {metric} [um] | nodes over DDS [um] | difference [um] |',
            '|---|---|---|---|---|']
    for name, pfile in gains_files.items():
        d = draws[name]
        truth_dir = out / 'spot' / f'truth_{d["drift"]:.4f}'
        files = []
        for a in scaled_friction(shipped_axes(), d['drift']):
            p = truth_dir / f'axis_{a.name}.yaml'
            if not p.exists():
                save_axis_file(p, a, header=f'truth for the spot check: shipped x {d["drift"]}')
            files += ['--params-file', str(p)]
        res = run_experiment(configuration, d['circle'], seed=int(d['seed']), output_root=None,
                             quiet=True, cycles=cycles, domain_id=domain_id,
                             extra={'plant': ['-p', f'sim.mass_scale:={float(d["mass_scale"])!r}',
                                              *files],
                                    'controller': ['--params-file', str(pfile)]})
        node = getattr(res.metrics, metric) * 1e6
        rows.append(f'| {name} | {d["circle"]}, friction x{d["drift"]:.3f}, mass '
                    f'{100 * (d["mass_scale"] - 1):+.1f} %, seed {d["seed"]} | '
                    f'{d[f"{metric}_um"]:.4f} | {node:.4f} | {abs(node - d[f"{metric}_um"]):.2e} |')
    return '\n'.join(rows)


# --- command line --------------------------------------------------------------------

def _range(text: str, key: str, percent: bool = False) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(':'))
    except ValueError:
        raise ConfigError(key, 'must be LOW:HIGH', text) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ConfigError(key, 'must be LOW:HIGH with LOW <= HIGH', text)
    if percent:
        lo, hi = lo / 100, hi / 100
        if lo <= -1:
            raise ConfigError(key, 'must stay above -100 %', text)
    elif lo <= 0:
        raise ConfigError(key, 'factors must be > 0', text)
    return lo, hi


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='python -m feeddrive_ros.study',
                                 description=__doc__.split('\n\n')[0])
    ap.add_argument('--output', default='reports/study', help='study folder')
    ap.add_argument('--space', nargs='+', default=None, metavar='NAME=LOW:HIGH[:log]',
                    help=f'searched parameters, of {", ".join(SEARCHABLE)} (default: the six '
                         "gains, log scale, around the paper's)")
    ap.add_argument('--trials', type=int, default=300)
    ap.add_argument('--sampler', default='tpe', choices=('tpe', 'cmaes'))
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--objective', default='contour', choices=('contour', 'synthetic'),
                    help='synthetic: a known-optimum function (checks a cluster in seconds)')
    ap.add_argument('--configuration', default='F')
    ap.add_argument('--circles', default='paper_circle_high',
                    help=f'comma-separated, of {", ".join(CIRCLES)}')
    ap.add_argument('--metric', default='max_error', choices=METRICS)
    ap.add_argument('--aggregate', default='worst', choices=AGGREGATES)
    ap.add_argument('--friction-drift', default='0.9:1.1', metavar='LOW:HIGH',
                    help="the truth's friction x k, k in [LOW, HIGH]")
    ap.add_argument('--mass-error', default='-10:10', metavar='LOW:HIGH',
                    help='true mass error [%%] against the nominal')
    ap.add_argument('--grid', type=int, default=3, help='points per sample axis (tuning)')
    ap.add_argument('--seeds', type=int, default=1, help='noise seeds per draw (tuning)')
    ap.add_argument('--margin-db', type=float, default=6.0)
    ap.add_argument('--no-prune', action='store_true')
    ap.add_argument('--cycles', type=float, default=None, help='shorter circles (tests)')
    ap.add_argument('--chunk', type=int, default=None,
                    help='trials per Dask task (default 8; Monte-Carlo: 500 draws)')
    ap.add_argument('--generation', type=int, default=None,
                    help='trials asked at once (default chunk x workers)')
    ap.add_argument('--workers', type=int, default=2, help='embedded LocalCluster processes')
    ap.add_argument('--scheduler', default=None, metavar='tcp://HOST:8786',
                    help='an existing Dask cluster instead of the embedded one')
    ap.add_argument('--storage', default=None, metavar='URL',
                    help=f'Optuna storage under the DaskStorage (default: {JOURNAL} in --output)')
    ap.add_argument('--resume', action='store_true', help='continue the study in --output')
    ap.add_argument('--overwrite', action='store_true', help='replace an earlier report')
    ap.add_argument('--monte-carlo', type=int, default=None, metavar='N')
    ap.add_argument('--gains', default=None, metavar='FILE',
                    help="Monte-Carlo gains (a tuned.yaml; default the paper's)")
    ap.add_argument('--spot-check', action='store_true',
                    help='run both gain sets\' worst-case draws through the nodes over DDS')
    ap.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID of the spot check')
    ap.add_argument('--no-progress', action='store_true')
    return ap


def _client(a):
    from dask.distributed import Client
    if a.scheduler:
        return Client(a.scheduler, timeout=30), None, a.scheduler
    cluster = local_cluster(a.workers)
    return Client(cluster), cluster, f'an embedded LocalCluster ({a.workers} x 1 thread)'


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    out = Path(a.output)
    try:
        dims = parse_space(a.space) if a.space is not None else default_space()
        circles = tuple(c.strip() for c in a.circles.split(',') if c.strip())
        drift = _range(a.friction_drift, 'friction-drift')
        merr = _range(a.mass_error, 'mass-error', percent=True)
        if a.grid < 1 or a.seeds < 1:
            raise ConfigError('grid' if a.grid < 1 else 'seeds', 'must be >= 1',
                              a.grid if a.grid < 1 else a.seeds)
        if a.monte_carlo is not None:
            sample = PlantSample.random(a.monte_carlo, drift, merr, a.seed)
            gains = load_gains(a.gains) if a.gains else dict(PAPER_GAINS)
            check_objective(circles, a.configuration, a.metric, a.aggregate, a.margin_db,
                            a.cycles)
            if len(circles) != 1:
                raise ConfigError('circles', 'Monte-Carlo runs one circle', a.circles)
            if (out / 'monte_carlo.md').exists() and not a.overwrite:
                raise FileExistsError(f'{out / "monte_carlo.md"}: exists; pass --overwrite')
        else:
            sample = PlantSample.grid(drift, merr, a.grid, tuple(range(1, a.seeds + 1)))
            if a.objective == 'synthetic':
                evaluator = SyntheticObjective(tuple(dims))
            else:
                evaluator = ContourObjective(sample, circles, a.configuration, a.metric,
                                             a.aggregate, a.margin_db, a.cycles)
            if not a.resume and (out / 'report.md').exists() and not a.overwrite:
                raise FileExistsError(f'{out / "report.md"}: exists; pass --overwrite or '
                                      '--resume')
            if not a.storage:
                if (out / JOURNAL).exists() and not a.resume:
                    raise FileExistsError(f'{out / JOURNAL}: holds an earlier study; pass '
                                          '--resume to continue it or choose another --output')
                if a.resume and not (out / JOURNAL).exists():
                    raise FileNotFoundError(f'{out / JOURNAL}: no study to resume')
        if a.chunk is not None and a.chunk < 1:
            raise ConfigError('chunk', 'must be >= 1', a.chunk)
        if a.trials < 1:
            raise ConfigError('trials', 'must be >= 1', a.trials)
        if a.scheduler and not a.scheduler.startswith(('tcp://', 'tls://', 'inproc://')):
            raise ConfigError('scheduler', 'must be an address such as tcp://HOST:8786',
                              a.scheduler)
    except (ConfigError, FileExistsError, FileNotFoundError, ValueError) as exc:
        print(f'study: {exc}', file=sys.stderr)
        return 2
    client, cluster, where = _client(a)
    try:
        if a.monte_carlo is not None:
            return _main_monte_carlo(a, out, client, where, gains, sample, circles[0])
        return _main_study(a, out, client, where, dims, evaluator, sample, circles)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _main_monte_carlo(a, out, client, where, gains, sample, circle) -> int:
    t0 = time.monotonic()
    try:
        res = run_monte_carlo(gains, sample, circle, a.configuration, client,
                              a.chunk or 500, a.cycles, progress=not a.no_progress)
    except KeyboardInterrupt:
        print('study: Monte-Carlo interrupted; nothing written', file=sys.stderr)
        return 130
    wall = time.monotonic() - t0
    from ..io.axis_yaml import write_text_atomic
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(['draw', 'friction_drift', 'mass_scale', 'seed', 'max_error_um',
                'max_glitch_um', 'rms_um', 'saturated_samples'])
    for i in range(len(sample)):
        w.writerow([i, f'{sample.drift[i]:.5f}', f'{sample.mass_scale[i]:.5f}',
                    int(sample.seed[i])] + [f'{res[i, k] * 1e6:.5f}' for k in range(3)]
                   + [int(res[i, 3])])
    write_text_atomic(out / 'monte_carlo.csv', buf.getvalue(), overwrite=True)
    um = res[:, :3] * 1e6
    q = [50, 90, 99, 100]
    lines = ['# Monte-Carlo', '',
             f'{len(sample)} plant draws (friction x U{a.friction_drift}, mass error '
             f'U{a.mass_error} %, noise seeds {int(sample.seed[0])}-{int(sample.seed[-1])}), '
             f'configuration {a.configuration}, {circle}, gains '
             f'{a.gains or "of the paper"}; on {where}, {wall:.1f} s.', '',
             '| metric | mean | std | ' + ' | '.join(f'p{p}' for p in q) + ' |',
             '|---|---|---|' + '---|' * len(q)]
    for k, name in enumerate(('max contour error', 'max quadrant glitch', 'RMS')):
        lines.append(f'| {name} [um] | {um[:, k].mean():.4f} | {um[:, k].std():.4f} | '
                     + ' | '.join(f'{np.percentile(um[:, k], p):.4f}' for p in q) + ' |')
    lines += ['', f'Draws with a saturated command: {int((res[:, 3] > 0).sum())}.', '']
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(10, 4), dpi=110)
    axs[0].hist(um[:, 0], bins=50, color='C0')
    axs[0].set_xlabel('max contour error [um]')
    axs[0].set_ylabel('draws')
    sc = axs[1].scatter(sample.drift, 100 * (sample.mass_scale - 1), c=um[:, 0], s=4)
    fig.colorbar(sc, ax=axs[1], label='max contour error [um]')
    axs[1].set_xlabel('friction drift k')
    axs[1].set_ylabel('mass error [%]')
    fig.tight_layout()
    save_figure(fig, out / 'monte_carlo.png')
    write_text_atomic(out / 'monte_carlo.md', '\n'.join(lines), overwrite=True)
    print('\n'.join(lines))
    return 0


def _main_study(a, out, client, where, dims, evaluator, sample, circles) -> int:
    from ..io.axis_yaml import write_text_atomic
    settings = {'objective': a.objective, 'configuration': a.configuration,
                'circles': list(circles), 'metric': a.metric, 'aggregate': a.aggregate,
                'friction_drift': a.friction_drift, 'mass_error': a.mass_error,
                'grid': a.grid, 'seeds': a.seeds, 'margin_db': a.margin_db,
                'cycles': a.cycles, 'seed': a.seed}
    chunk = a.chunk or 8
    try:
        run = run_study(evaluator, dims, a.trials, out, client, seed=a.seed, sampler=a.sampler,
                        chunk=chunk, generation=a.generation, resume=a.resume,
                        prune=not a.no_prune, start=dict(DEFAULTS), settings=settings,
                        storage_url=a.storage, progress=not a.no_progress)
    except (ConfigError, FileExistsError, FileNotFoundError) as exc:
        print(f'study: {exc}', file=sys.stderr)
        return 2
    optuna = _optuna()
    study = run.study
    write_text_atomic(out / 'trials.csv', trials_csv(study), overwrite=True)
    print(f'study: {run.finished} finished trials ({run.failed} failed) in {run.wall:.1f} s',
          file=sys.stderr)
    if run.best is None:
        print('study: no feasible trial yet', file=sys.stderr)
        return 130 if run.interrupted else 1
    best = gains_of(run.best.params)
    header = (f'tuned by python -m feeddrive_ros.study, trial {run.best.number}: '
              f'{a.metric} {a.aggregate} {run.best.value:.4f} um\n'
              f'controller --ros-args --params-file tuned.yaml')
    write_text_atomic(out / 'tuned.yaml', params_document(best, a.configuration, header),
                      overwrite=True)
    write_text_atomic(out / 'paper.yaml', params_document(PAPER_GAINS, a.configuration,
                                                         "the paper's gains (Sec. 4.2)"),
                      overwrite=True)
    if a.objective == 'synthetic':
        print(f'study: best trial {run.best.number}: {run.best.value:.6f} {dict(best)}')
        return 130 if run.interrupted else 0
    # the paper's gains over the same sample: the first trial, or evaluated now
    paper_t = next((t for t in study.get_trials(deepcopy=False)
                    if t.state == optuna.trial.TrialState.COMPLETE and
                    all(abs({**DEFAULTS, **t.params}[k] - DEFAULTS[k]) < 1e-12
                        for k in SEARCHABLE)
                    and t.user_attrs.get('rows')), None)
    if paper_t is not None:
        paper_rows, paper_value = paper_t.user_attrs['rows'], paper_t.user_attrs['objective_um']
    else:
        o = client.submit(_chunk_task, evaluator, [(-1, None, dict(PAPER_GAINS))], None,
                          STUDY_NAME, False, pure=False).result()[0]
        paper_rows, paper_value = o.rows, o.value
    best_rows = run.best.user_attrs['rows']
    key = f'{a.metric}_um'
    info = {'date': time.strftime('%Y-%m-%d'), 'configuration': a.configuration,
            'metric': a.metric, 'aggregate': a.aggregate, 'circles': circles,
            'sample': f'friction x [{a.friction_drift}] and mass error [{a.mass_error}] % on a '
                      f'{a.grid} x {a.grid} grid, {a.seeds} noise seed(s)',
            'sampler': a.sampler, 'seed': a.seed, 'finished': run.finished,
            'pruned': sum(t.state == optuna.trial.TrialState.PRUNED
                          for t in study.get_trials(deepcopy=False)),
            'failed': run.failed, 'generation': run.generation, 'chunk': chunk,
            'cluster': where, 'wall': run.wall, 'interrupted': run.interrupted,
            'best_gains': best, 'best_value': run.best.value, 'paper_value': paper_value,
            'paper_rows': paper_rows, 'best_rows': best_rows, 'margin_db': a.margin_db,
            'paper_margin': stability_margin(PAPER_GAINS, gain_db=a.margin_db,
                                             configuration=a.configuration),
            'best_margin': stability_margin(best, gain_db=a.margin_db,
                                            configuration=a.configuration),
            'importances': importances(study)}
    if a.metric == 'max_error' and a.aggregate == 'worst':
        info['goal'] = run.best.value <= 0.7 * paper_value
    plot_history(study, out / 'history.png', paper_value)
    if info['importances']:
        plot_importance(info['importances'], out / 'importance.png')
    plot_robustness(paper_rows, best_rows, out / 'robustness.png', a.metric)
    if a.spot_check and not run.interrupted:
        worst = {'paper': max(paper_rows, key=lambda r: r[key]),
                 'tuned': max(best_rows, key=lambda r: r[key])}
        try:
            info['spot'] = spot_check({'paper': out / 'paper.yaml', 'tuned': out / 'tuned.yaml'},
                                      worst, a.configuration, out, a.cycles, a.domain_id,
                                      a.metric)
        except (RuntimeError, TimeoutError, ValueError, KeyboardInterrupt) as exc:
            info['spot'] = f'Spot check failed: {type(exc).__name__}: {exc}'
            print(f'study: {info["spot"]}', file=sys.stderr)
    write_text_atomic(out / 'report.md', report_markdown(info), overwrite=True)
    print((out / 'report.md').read_text())
    return 130 if run.interrupted else 0


if __name__ == '__main__':
    raise SystemExit(main())
