"""Offline friction identification: rosbag2 bags in, per-axis parameter files out.

The ``identifier`` node is a thin wrapper around :func:`run`; the batch campaign calls
the same functions. Nothing here imports rclpy.

Pipeline, per axis (the math is in :mod:`feeddrive_ros.core.identification`):

1. read ``joint_states`` (stamp, position, effort = applied force) and, where the bag
   has it, ``reference`` (points at ``header.stamp + time_from_start``, linearly
   interpolated at the joint_states stamps); NaN samples are dropped and counted;
2. the eq. (7) estimate of every bag, standstill, filter edges and transients excluded;
3. velocity bins per direction; the number of Gaussians per direction by K-fold
   cross-validation over passes; eq. (2) by Nelder-Mead;
4. eq. (1) on the constant-velocity plateaus (Sec. 3.3) when the bags have them, else
   on the bins; the Stribeck term kept only if it lowers the held-out RMS by 10 %;
5. ``friction.model`` = the model with the lower held-out RMS (``model`` forces one);
6. ``axis_<name>.yaml`` (contract schema plus a ``fit`` section) and ``axis_<name>.png``
   (the paper's Figs. 2 and 5), all written only after every axis succeeded, atomically,
   never over an existing file unless ``overwrite``.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from .core import identification as idf
from .core.axis import AxisParams
from .core.errors import ConfigError
from .core.friction import AxisFriction, FrictionMap, GaussianParams
from .io.axis_yaml import axis_document

#: what to record when a bag lacks something
SWEEP_HINT = ('the constant-velocity sweep of Sec. 3.3 (trajectory preset paper_sweep, '
              'e.g. bags/constant_velocity_sweep)')
SINE_HINT = ('the sine experiment of Sec. 3.4 (trajectory preset paper_sine, '
             'e.g. bags/identification_sine)')
EXPERIMENT_HINT = f'{SINE_HINT} or {SWEEP_HINT}'
MODEL_CHOICES = ('auto', 'conventional', 'gaussian')
STRIBECK_CHOICES = ('auto', 'on', 'off')
SOURCE_CHOICES = ('auto',) + idf.ACCELERATION_SOURCES

Progress = Callable[[str], None]
#: length [s] of the output-error windows around reversals for the LuGre fit
LUGRE_WINDOW = 0.3
#: at most this many reversal windows enter the LuGre fit (evenly spread over the bags)
LUGRE_MAX_WINDOWS = 64


class IdentificationError(RuntimeError):
    """The bags cannot give what was asked; the message says what is missing."""


@dataclass(frozen=True)
class Options:
    """Identifier settings (the node's parameters of the same names).

    Attributes
    ----------
    cutoff_hz : float
        Zero-phase low-pass cut-off [Hz].
    n_gaussians : int
        Gaussians per direction; -1 chooses by cross-validation.
    max_gaussians : int
        Largest n tried when choosing.
    velocity_min, velocity_max : float
        Speeds [m/s] used for fitting: ``velocity_min <= |v|`` and, unless
        ``velocity_max`` is 0, ``|v| <= velocity_max``.
    acceleration_source : str
        ``auto`` (``reference_corrected`` when a reference is recorded, else
        ``position``) or one of :data:`~feeddrive_ros.core.identification.ACCELERATION_SOURCES`.
    folds : int
        Cross-validation folds (passes dealt round-robin).
    bins : int
        Velocity bins per direction.
    edge : float
        Seconds dropped at both ends of every contiguous stretch.
    max_inertia_ratio : float
        Transient exclusion, see :func:`~feeddrive_ros.core.identification.estimate`.
    model : str
        ``auto`` (lower held-out RMS), ``conventional`` or ``gaussian``.
    stribeck : str
        ``auto`` (kept if it lowers the held-out RMS by 10 %), ``on`` or ``off``.
    lugre : bool
        Also fit LuGre bristle stiffness and damping around the eq. (2) curve at the
        velocity reversals (written as ``<axis>.lugre``; configuration G uses them).
    """

    cutoff_hz: float = 10.0
    n_gaussians: int = -1
    max_gaussians: int = 4
    velocity_min: float = 2e-4
    velocity_max: float = 0.0
    acceleration_source: str = 'auto'
    folds: int = 3
    bins: int = 150
    edge: float = 1.0
    max_inertia_ratio: float = 0.5
    model: str = 'auto'
    stribeck: str = 'auto'
    lugre: bool = True

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first invalid setting."""
        def positive(key):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(key, 'must be > 0', v)
        for key in ('cutoff_hz', 'velocity_min', 'edge'):
            positive(key)
        if not (math.isfinite(self.velocity_max) and self.velocity_max >= 0):
            raise ConfigError('velocity_max', 'must be >= 0 m/s (0 = no limit)', self.velocity_max)
        if self.velocity_max and self.velocity_max <= self.velocity_min:
            raise ConfigError('velocity_max', f'must exceed velocity_min ({self.velocity_min})',
                              self.velocity_max)
        if not 0 <= self.max_gaussians <= 8:
            raise ConfigError('max_gaussians', 'must be in 0..8', self.max_gaussians)
        if not -1 <= self.n_gaussians <= 8:
            raise ConfigError('n_gaussians', 'must be -1 (automatic) or 0..8', self.n_gaussians)
        if not 2 <= self.folds <= 20:
            raise ConfigError('folds', 'must be in 2..20', self.folds)
        if not 10 <= self.bins <= 5000:
            raise ConfigError('bins', 'must be in 10..5000', self.bins)
        if not (math.isfinite(self.max_inertia_ratio) and self.max_inertia_ratio >= 0):
            raise ConfigError('max_inertia_ratio', 'must be >= 0 (0 = keep transients)',
                              self.max_inertia_ratio)
        for key, choices in (('acceleration_source', SOURCE_CHOICES),
                             ('model', MODEL_CHOICES), ('stribeck', STRIBECK_CHOICES)):
            if getattr(self, key) not in choices:
                raise ConfigError(key, f'must be one of {", ".join(choices)}', getattr(self, key))


# --- reading ---------------------------------------------------------------------------

@dataclass
class AxisSeries:
    """One bag's samples of one axis, sorted by stamp; arrays of shape (N,)."""

    bag: str
    t: np.ndarray
    position: np.ndarray
    effort: np.ndarray
    ref_p: np.ndarray | None = None
    ref_v: np.ndarray | None = None
    ref_a: np.ndarray | None = None
    dropped: dict[str, int] = field(default_factory=dict)


def _topic_name(name: str) -> str:
    return name if name.startswith('/') else '/' + name


def _reference_points(raws, axes: Sequence[str]):
    """(t [s], p, v, a of shape (K, n_axes)) of the reference the controller followed.

    As :meth:`~feeddrive_ros.core.trajectory.ReferenceBuffer.insert` does, a message
    replaces every point of earlier messages at or after its own first point.
    """
    from .io.cdr_batch import decode_joint_trajectories
    pts = decode_joint_trajectories(raws, list(axes))
    if len(pts) == 0:
        return None
    msg, t = pts.message, pts.time_ns
    ids = np.unique(msg)
    first = _first_times(msg, t, ids)
    # earliest first time among the later messages, per message
    later = np.minimum.accumulate(first[::-1])[::-1]
    later = np.concatenate([later[1:], [np.iinfo(np.int64).max]])
    keep = t < later[np.searchsorted(ids, msg)]
    order = np.lexsort((np.arange(len(pts))[keep], t[keep]))
    sel = np.flatnonzero(keep)[order]
    ts = t[sel]
    uniq = np.concatenate([ts[1:] != ts[:-1], [True]])     # equal times: the later point
    sel = sel[uniq]
    return (pts.time_ns[sel] * 1e-9, pts.positions[sel], pts.velocities[sel],
            pts.accelerations[sel])


def _first_times(msg, t, ids):
    out = np.full(ids.size, np.iinfo(np.int64).max)
    np.minimum.at(out, np.searchsorted(ids, msg), t)
    return out


def read_bag(path: str | os.PathLike, axes: Sequence[str] | None = None,
             joint_states_topic: str = 'joint_states', reference_topic: str = 'reference',
             progress: Progress | None = None) -> dict[str, AxisSeries]:
    """Per-axis series of one bag.

    Raises
    ------
    IdentificationError
        No ``joint_states`` topic, or no message with the requested axes.
    """
    from .io.bags import BagError, bag_topics, read_messages
    from .io.cdr_batch import TYPENAME, decode_joint_states
    bag = str(path)
    js_topic, ref_topic = _topic_name(joint_states_topic), _topic_name(reference_topic)
    try:
        topics = {t.name: t for t in bag_topics(path)}
    except BagError as exc:
        raise IdentificationError(str(exc)) from None
    if js_topic not in topics:
        raise IdentificationError(
            f'{bag}: no {js_topic} topic (it has {", ".join(sorted(topics)) or "none"}); '
            f'the identifier needs the plant\'s joint_states (position, effort) of '
            f'{EXPERIMENT_HINT}')
    if topics[js_topic].msgtype != TYPENAME:
        raise IdentificationError(f'{bag}: {js_topic} is {topics[js_topic].msgtype}, '
                                  f'not {TYPENAME}')
    wanted = [js_topic] + ([ref_topic] if ref_topic in topics else [])
    total = sum(topics[t].count for t in wanted) or 1
    js_raw, ref_raw = [], []
    last = time.monotonic()
    try:
        for i, (topic, _, _, raw) in enumerate(read_messages(path, wanted)):
            (js_raw if topic == js_topic else ref_raw).append(raw)
            if progress is not None and i % 20000 == 0 and time.monotonic() - last > 2.0:
                last = time.monotonic()
                progress(f'{bag}: read {i} of {total} messages ({100 * i / total:.0f} %)')
    except BagError as exc:
        raise IdentificationError(str(exc)) from None
    batch = decode_joint_states(js_raw)
    if len(batch) == 0:
        raise IdentificationError(f'{bag}: {js_topic} has no usable message '
                                  f'({len(js_raw)} messages; dropped: {batch.dropped or "none"})')
    missing = [a for a in axes or () if a not in batch.names]
    if missing:
        raise IdentificationError(f'{bag}: axis {", ".join(missing)} not in the {js_topic} '
                                  f'names (found {", ".join(batch.names) or "none"})')
    names = [n for n in batch.names if not axes or n in axes]
    ref = _reference_points(ref_raw, list(batch.names)) if ref_raw else None
    t_all = batch.stamp.astype(np.float64) * 1e-9
    out = {}
    for name in names:
        j = batch.names.index(name)
        x, f = batch.position[:, j], batch.effort[:, j]
        dropped = dict(batch.dropped)
        ok = np.isfinite(x) & np.isfinite(f) & np.isfinite(t_all)
        if (~ok).sum():
            dropped['nan'] = int((~ok).sum())
        t, x, f = t_all[ok], x[ok], f[ok]
        order = np.argsort(t, kind='stable')
        t, x, f = t[order], x[order], f[order]
        uniq = np.concatenate([[True], np.diff(t) > 0])
        if (~uniq).sum():
            dropped['repeated stamp'] = int((~uniq).sum())
        t, x, f = t[uniq], x[uniq], f[uniq]
        s = AxisSeries(bag, t, x, f, dropped=dropped)
        if ref is not None:
            rt, rp, rv, ra = ref
            # covered: within two reference periods of a point (no made-up ramp across a
            # gap between two runs in one bag)
            step = float(np.median(np.diff(rt))) if rt.size > 1 else 0.0
            i = np.clip(np.searchsorted(rt, t), 1, max(rt.size - 1, 1))
            near = np.minimum(np.abs(t - rt[i - 1]), np.abs(rt[np.minimum(i, rt.size - 1)] - t))
            inside = (t >= rt[0]) & (t <= rt[-1]) & (near <= 2.0 * step + 1e-9)
            if inside.sum() >= 2:
                s = AxisSeries(bag, t[inside], x[inside], f[inside],
                               np.interp(t[inside], rt, rp[:, j]),
                               np.interp(t[inside], rt, rv[:, j]),
                               np.interp(t[inside], rt, ra[:, j]), dropped)
                if (~inside).sum():
                    s.dropped['outside reference'] = int((~inside).sum())
        out[name] = s
    return out


# --- identification --------------------------------------------------------------------

@dataclass
class AxisResult:
    """What the identifier found for one axis (and what it plots)."""

    params: AxisParams
    fit: dict
    v: np.ndarray                      # valid samples' velocities [m/s]
    d: np.ndarray                      # and friction estimates [N]
    bins: dict[bool, idf.Bins]
    plateaus: list[idf.Plateau]


def _side_check(name: str, v: np.ndarray, min_bins: int) -> None:
    pos, neg = v > 0, v < 0
    if not v.size:
        raise IdentificationError(
            f'axis {name}: no moving samples (|v| >= velocity_min) after standstill, filter '
            f'edges and transients are removed; the axis was not excited: record {EXPERIMENT_HINT}')
    if not pos.any() or not neg.any():
        missing = 'negative' if pos.any() else 'positive'
        raise IdentificationError(
            f'axis {name}: no velocity reversal, it only moved in the '
            f'{"positive" if pos.any() else "negative"} direction, so the {missing} branch of '
            f'eq. (2) has no excitation; record an experiment that moves the axis both ways: '
            f'{EXPERIMENT_HINT}')
    for side, m in (('positive', pos), ('negative', neg)):
        if m.sum() < min_bins * 3:
            raise IdentificationError(
                f'axis {name}: too few samples in the {side} direction ({int(m.sum())}, '
                f'need {min_bins * 3}); record a longer run of {EXPERIMENT_HINT}')


def _cv_conventional(v, d, fold, edges, plateaus_by_fold, stribeck: bool):
    """Held-out RMS [N] of eq. (1) on the test bins of every fold (both directions)."""
    sse, cnt = 0.0, 0
    for k in np.unique(fold[fold >= 0]):
        train = fold != k
        pv, pd = plateaus_by_fold(k)
        if pv is None:
            tb = [idf.bin_samples(v[train], d[train], edges[s], s) for s in (True, False)]
            pv = np.concatenate([b.v for b in tb])
            pd = np.concatenate([b.d for b in tb])
        if pv.size < (4 if stribeck else 2):
            continue
        p = idf.fit_conventional(pv, pd, stribeck=stribeck)
        for s in (True, False):
            test = idf.bin_samples(v[fold == k], d[fold == k], edges[s], s)
            if test.size:
                r = idf.conventional_rms(p, test.v, test.d)
                sse += r * r * test.size
                cnt += test.size
    return math.sqrt(sse / cnt) if cnt else math.inf


def identify_axis(name: str, series: Sequence[AxisSeries], mass: float, opts: Options,
                  progress: Progress | None = None) -> AxisResult:
    """Identify eq. (1) and eq. (2) for one axis from its series (one per bag)."""
    opts.validate()
    vs, ds, pids, plats, plat_pass, plat_sign, sources = [], [], [], [], [], [], set()
    pass_base = 0
    dropped: dict[str, int] = {}
    n_samples = stick_slip = 0
    windows: dict[float, list] = {}             # reversal windows by sample period
    for s in series:
        for k, c in s.dropped.items():
            dropped[k] = dropped.get(k, 0) + c
        n_samples += s.t.size
        if s.t.size < 64:
            continue
        src = opts.acceleration_source
        if src == 'auto':
            src = 'reference_corrected' if s.ref_a is not None else 'position'
        if src != 'position' and s.ref_a is None:
            raise IdentificationError(f'{s.bag}: acceleration_source {src} needs the reference '
                                      f'topic, which the bag does not have for axis {name}')
        sources.add(src)
        period = float(np.median(np.diff(s.t)))
        if not opts.cutoff_hz < 0.5 / period:
            raise ConfigError('cutoff_hz', f'must be below the Nyquist frequency '
                              f'{0.5 / period:g} Hz of {s.bag}', opts.cutoff_hz)
        est = idf.estimate(s.t, s.position, s.effort, mass, ref_p=s.ref_p, ref_v=s.ref_v,
                           ref_a=s.ref_a, source=src, cutoff_hz=opts.cutoff_hz,
                           v_min=opts.velocity_min, edge=opts.edge,
                           max_inertia_ratio=opts.max_inertia_ratio)
        valid = est.valid
        if opts.velocity_max:
            valid = valid & (np.abs(est.v) <= opts.velocity_max)
        # plateaus may be slower than velocity_min (Sec. 3.3 goes down to 0.01 mm/s):
        # steady, moving samples; with a reference "moving" is a non-zero r'
        moving = (s.ref_v != 0) if s.ref_v is not None else (np.abs(est.v) > 5e-6)
        steady = est.steady & moving
        if opts.velocity_max:
            steady &= np.abs(est.v) <= opts.velocity_max
        accel = est.ref_a if est.ref_a is not None else est.a
        tol = 1e-9 if est.ref_a is not None else 2e-4
        pid = idf.passes(est.v, steady)             # one pass = one direction's stretch
        for q in idf.plateaus(est.v, est.d, accel, steady, period, accel_tol=tol):
            if not q.sliding:           # stuck or stick-slipping: not eq. (1)'s steady state
                stick_slip += 1
                continue
            plats.append(q)
            plat_pass.append(int(pid[q.start]) + pass_base)
            plat_sign.append(q.velocity > 0)
        length = int(round(LUGRE_WINDOW / period))
        for k0 in idf.reversal_windows(est.v, s.t, opts.velocity_min, pre=LUGRE_WINDOW / 2,
                                       post=LUGRE_WINDOW / 2):
            if not est.steady[k0:k0 + length + 1].all():
                continue                # a transient (a sweep's fast blend): not modelled
            windows.setdefault(round(period, 9), []).append(
                (float(s.position[k0]), float(est.v[k0]), s.effort[k0 + 1:k0 + 1 + length],
                 s.position[k0 + 1:k0 + 1 + length]))
        vs.append(est.v[valid])
        ds.append(est.d[valid])
        pids.append(pid[valid] + pass_base)
        pass_base += int(pid.max()) + 1 if steady.any() else 0
    if n_samples < 200:
        raise IdentificationError(f'axis {name}: too few joint_states samples ({n_samples}, '
                                  f'need 200 or more); record {EXPERIMENT_HINT}')
    v = np.concatenate(vs) if vs else np.zeros(0)
    d = np.concatenate(ds) if ds else np.zeros(0)
    pid = np.concatenate(pids) if pids else np.zeros(0, int)
    _side_check(name, v, 5)
    # passes dealt to folds per direction; a plateau is held out with its pass
    fold_all = idf.folds_of(np.concatenate([pid, np.array(plat_pass, dtype=int)]), opts.folds,
                            np.concatenate([v, np.where(plat_sign, 1.0, -1.0)]))
    fold, plat_fold = fold_all[:pid.size], fold_all[pid.size:]
    edges, sel, bins, ranges = {}, {}, {}, {}
    for positive in (True, False):
        side = 'positive' if positive else 'negative'
        speed = np.abs(v[v > 0] if positive else v[v < 0])
        edges[positive] = idf.bin_edges(float(speed.min()), float(speed.max()), opts.bins)
        ranges[side] = [float(speed.min()), float(speed.max())]
        if progress:
            progress(f'axis {name}: fitting eq. (2), {side} direction ({opts.bins} velocity '
                     'bins)')
        try:
            sel[positive] = idf.select_gaussians(
                v, d, fold, edges[positive], positive, n_max=opts.max_gaussians,
                n_force=None if opts.n_gaussians < 0 else opts.n_gaussians)
        except ValueError as exc:
            raise IdentificationError(f'axis {name}, {side} direction: {exc}; record a run '
                                      f'that covers more speeds: {EXPERIMENT_HINT}') from None
        bins[positive] = sel[positive].bins
    gauss = GaussianParams(sel[True].branch, sel[False].branch)

    # eq. (1): plateaus of a sweep when there are some in both directions, else bins
    pv = np.array([p.velocity for p in plats])
    use_plateaus = (pv > 0).sum() >= 2 and (pv < 0).sum() >= 2
    plateau_fold = None
    if use_plateaus:
        plateau_fold = plat_fold
        pdv = np.array([p.friction for p in plats])

    def plateaus_by_fold(k):
        if not use_plateaus:
            return None, None
        m = plateau_fold != k
        return pv[m], pdv[m]

    if use_plateaus:
        cv_x, cv_y = pv, pdv
    else:
        cv_x = np.concatenate([bins[True].v, bins[False].v])
        cv_y = np.concatenate([bins[True].d, bins[False].d])
    has_folds = all(np.unique(fold[(fold >= 0) & m]).size >= 2 for m in (v > 0, v < 0))
    cv_plain = _cv_conventional(v, d, fold, edges, plateaus_by_fold, False) if has_folds \
        else math.inf
    stribeck = opts.stribeck == 'on'
    cv_str = math.inf
    if opts.stribeck == 'auto' and cv_x.size >= 6 and has_folds:
        cv_str = _cv_conventional(v, d, fold, edges, plateaus_by_fold, True)
        stribeck = cv_str < (1.0 - idf.STRIBECK_GAIN) * cv_plain
    conv = idf.fit_conventional(cv_x, cv_y, stribeck=stribeck)
    cv_conv = cv_str if stribeck and math.isfinite(cv_str) else cv_plain

    # held-out RMS of eq. (2) on the same test bins, both directions
    cnt = sum(sel[p].cv_count[sel[p].n] for p in (True, False))
    sse = sum(sel[p].cv_sse[sel[p].n] for p in (True, False))
    cv_gauss = math.sqrt(sse / cnt) if cnt and has_folds else math.inf
    fit_conv = float(np.sqrt(np.mean(np.concatenate([
        (FrictionMap(['conventional'], [conv], [None])(b.v[:, None])[:, 0] - b.d) ** 2
        for b in bins.values()]))))
    fit_gauss = float(np.sqrt((sel[True].fit_rms ** 2 * bins[True].size
                               + sel[False].fit_rms ** 2 * bins[False].size)
                              / (bins[True].size + bins[False].size)))
    if opts.model != 'auto':
        model, selected_by = opts.model, 'forced by the model parameter'
    elif math.isfinite(cv_conv) and math.isfinite(cv_gauss):
        model = 'gaussian' if cv_gauss <= cv_conv else 'conventional'
        selected_by = f'held-out RMS, {opts.folds}-fold cross-validation by pass'
    else:
        model = 'gaussian' if fit_gauss <= fit_conv else 'conventional'
        selected_by = 'in-sample RMS (too few passes to hold data out)'

    def finite(x):
        return round(float(x), 9) if math.isfinite(x) else -1.0

    fit = {
        'selected_by': selected_by,
        'source': sorted({s.bag for s in series}),
        'acceleration_source': ','.join(sorted(sources)),
        'cutoff_hz': float(opts.cutoff_hz),
        'samples': int(n_samples),
        'samples_used': int(v.size),
        'dropped_nan': int(dropped.get('nan', 0)),
        'dropped_other': int(sum(c for k, c in dropped.items() if k != 'nan')),
        'velocity_range_positive': [round(x, 9) for x in ranges['positive']],
        'velocity_range_negative': [round(-ranges['negative'][1], 9),
                                    round(-ranges['negative'][0], 9)],
        'n_positive': int(sel[True].n),
        'n_negative': int(sel[False].n),
        'n_selection': ('forced by n_gaussians' if opts.n_gaussians >= 0 else
                        f'smallest n within {idf.N_TOLERANCE * 100:g} % of the peak friction '
                        f'of the best {opts.folds}-fold cross-validated RMS'),
        'cv_rms_positive': [finite(x) for x in sel[True].cv_rms],
        'cv_rms_negative': [finite(x) for x in sel[False].cv_rms],
        'rms_heldout_conventional': finite(cv_conv),
        'rms_heldout_gaussian': finite(cv_gauss),
        'rms_fit_conventional': finite(fit_conv),
        'rms_fit_gaussian': finite(fit_gauss),
        'conventional_data': (f'{len(plats)} constant-velocity plateaus' if use_plateaus
                              else 'velocity bins (no constant-velocity plateaus)'),
        'plateaus_stick_slip': int(stick_slip),
        'stribeck': bool(stribeck),
    }
    extra: dict = {'fit': fit}
    if opts.lugre:
        # bags of different rates: the period with the most windows
        window_period, wins = max(windows.items(), key=lambda kv: len(kv[1]),
                                  default=(0.0, []))
        if len(wins) > LUGRE_MAX_WINDOWS:       # a long bag: an even spread is plenty
            keep = np.linspace(0, len(wins) - 1, LUGRE_MAX_WINDOWS).round().astype(int)
            wins = [wins[i] for i in keep]
        if progress:
            progress(f'axis {name}: fitting LuGre bristles at {len(wins)} reversals')
        try:
            br = idf.fit_bristles(wins, mass, FrictionMap(['gaussian'], [None], [gauss]),
                                  window_period)
            extra['lugre'] = {'bristle_stiffness': br.sigma0, 'bristle_damping': br.sigma1}
            fit['lugre_windows'] = br.windows
            fit['lugre_rms_position'] = round(br.rms, 12)
        except ValueError as exc:
            fit['lugre_windows'] = len(wins)
            fit['lugre_rms_position'] = -1.0
            if progress:
                progress(f'axis {name}: LuGre bristles not fitted ({exc})')
    params = AxisParams(name, float(mass), AxisFriction(model, conv, gauss), extra)
    AxisParams.from_mapping(name, params.to_mapping())          # refuse invalid results
    return AxisResult(params, fit, v, d, bins, plats)


# --- output ----------------------------------------------------------------------------

def plot_axis(result: AxisResult, path: Path) -> Path:
    """Friction estimate vs velocity with both fitted models (Figs. 2 and 5), as PNG."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    p = result.params
    fig, ax = plt.subplots(figsize=(8, 5), dpi=110)
    step = max(1, result.v.size // 20000)
    ax.plot(result.v[::step] * 1e3, result.d[::step], ',', color='0.75',
            label='eq. (7) estimate (samples)')
    for positive, b in result.bins.items():
        ax.plot(b.v * 1e3, b.d, '.', ms=3, color='tab:blue',
                label='bin means' if positive else None)
    if result.plateaus:
        ax.plot([q.velocity * 1e3 for q in result.plateaus],
                [q.friction for q in result.plateaus], 'kx', ms=5,
                label='constant-velocity plateaus (Sec. 3.3)')
    lo = min(float(np.min(result.v)), -1e-5)
    hi = max(float(np.max(result.v)), 1e-5)
    grid = np.concatenate([np.linspace(lo, -1e-9, 400), np.linspace(1e-9, hi, 400)])
    for model, style in (('conventional', 'tab:orange'), ('gaussian', 'tab:red')):
        fm = FrictionMap([model], [p.friction.conventional], [p.friction.gaussian])
        curve = fm(grid[:, None])[:, 0]
        chosen = ' (selected)' if p.friction.model == model else ''
        label = ('eq. (1) conventional' if model == 'conventional' else
                 f'eq. (2) Gaussians n = {p.friction.gaussian.positive.n}/'
                 f'{p.friction.gaussian.negative.n}') + chosen
        ax.plot(grid[grid < 0] * 1e3, curve[grid < 0], color=style, lw=1.6, label=label)
        ax.plot(grid[grid > 0] * 1e3, curve[grid > 0], color=style, lw=1.6)
    ax.axhline(0, color='k', lw=0.5)
    ax.axvline(0, color='k', lw=0.5)
    ax.set_xlabel('velocity [mm/s]')
    ax.set_ylabel('friction [N]')
    ax.set_title(f'axis {p.name}: identified friction (held-out RMS: conventional '
                 f'{result.fit["rms_heldout_conventional"]:.4f} N, Gaussian '
                 f'{result.fit["rms_heldout_gaussian"]:.4f} N)', fontsize=9)
    ax.legend(fontsize=8, loc='upper left')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, format='png')
    plt.close(fig)
    return Path(path)


def _stage(output_dir: Path, name: str) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f'.{name}.', suffix='.tmp', dir=output_dir)
    os.close(fd)
    return Path(tmp)


def _commit(staged: Sequence[tuple[Path, Path]], overwrite: bool) -> None:
    """Move every staged ``(temp, target)`` into place, all or none.

    Without ``overwrite`` a target that exists stops the commit (hard links never
    replace a file); with it, the old targets are kept as backups until every new file
    is in place and are restored if any step fails.
    """
    done: list[Path] = []
    backups: dict[Path, Path] = {}
    try:
        for tmp, target in staged:
            os.chmod(tmp, 0o666 & ~_umask())
            if overwrite:
                if target.exists():
                    backup = target.with_name(f'.{target.name}.{os.getpid()}.bak')
                    os.link(target, backup)
                    backups[target] = backup
                os.replace(tmp, target)
            else:
                try:
                    os.link(tmp, target)
                except FileExistsError:
                    raise FileExistsError(f'{target}: exists; refusing to overwrite '
                                          '(set overwrite)') from None
            done.append(target)
    except BaseException:
        for target in done:             # undo: the old files back, the new ones gone
            if target in backups:
                os.replace(backups.pop(target), target)
            else:
                target.unlink(missing_ok=True)
        raise
    finally:
        for backup in backups.values():
            backup.unlink(missing_ok=True)
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
    dir_fd = os.open(staged[0][1].parent if staged else '.', os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def output_paths(output_dir: Path, names: Sequence[str], plot: bool) -> list[Path]:
    out = []
    for n in names:
        out.append(output_dir / f'axis_{n}.yaml')
        if plot:
            out.append(output_dir / f'axis_{n}.png')
    return out


def _refuse_existing(paths: Sequence[Path]) -> None:
    for p in paths:
        if p.exists():
            raise FileExistsError(f'{p}: exists; refusing to overwrite (set overwrite)')


def run(bags: Sequence[str], output_dir: str | os.PathLike,
        masses: Mapping[str, float] | Callable[[str], float | None],
        opts: Options = Options(), axes: Sequence[str] = (), overwrite: bool = False,
        plot: bool = True, joint_states_topic: str = 'joint_states',
        reference_topic: str = 'reference', progress: Progress | None = None
        ) -> list[AxisResult]:
    """Identify every axis of ``bags`` and write ``output_dir/axis_<name>.yaml`` (+ PNG).

    Nothing is written unless every axis succeeds; an existing output file stops the
    run before any work unless ``overwrite``.

    Parameters
    ----------
    masses : mapping or callable
        Nominal mass [kg] per axis name (or a function of the name returning it or
        None); an axis without one is an error.

    Raises
    ------
    IdentificationError, ConfigError, FileExistsError
    """
    opts.validate()
    if not bags:
        raise ConfigError('bag', 'is empty: give the path of a rosbag2 bag')
    seen: dict[str, str] = {}
    for b in bags:
        key = os.path.realpath(b)
        if key in seen:
            raise ConfigError('bag', f'lists the same bag twice ({seen[key]} and {b}); its '
                              'passes would be held out against themselves', list(bags))
        seen[key] = b
    output_dir = Path(output_dir)
    if output_dir.exists() and not output_dir.is_dir():
        raise ConfigError('output_dir', 'exists and is not a folder', str(output_dir))
    if axes and not overwrite:
        _refuse_existing(output_paths(output_dir, axes, plot))
    series: dict[str, list[AxisSeries]] = {}
    t0 = time.monotonic()
    for bag in bags:
        if progress:
            progress(f'reading {bag}')
        for name, s in read_bag(bag, axes or None, joint_states_topic, reference_topic,
                                progress).items():
            series.setdefault(name, []).append(s)
    names = list(axes) if axes else list(series)
    mass: dict[str, float | None] = {}
    for n in names:
        if n not in series:
            raise IdentificationError(f'axis {n}: not in the joint_states of '
                                      f'{", ".join(map(str, bags))} (found {", ".join(series)})')
        mass[n] = masses(n) if callable(masses) else masses.get(n)
        if mass[n] is None:
            raise ConfigError(f'{n}.mass', 'is not known: pass masses (one per axis) or a '
                              f'--params-file with {n}.mass')
    if not overwrite:
        _refuse_existing(output_paths(output_dir, names, plot))
    if progress:
        progress(f'read {sum(s.t.size for v in series.values() for s in v)} samples of '
                 f'{len(names)} axes in {time.monotonic() - t0:.1f} s')
    results = [identify_axis(n, series[n], float(mass[n]), opts, progress) for n in names]
    header = (f'identified by feeddrive_ros identifier from {", ".join(map(str, bags))}\n'
              'fit: quality of this identification (velocities m/s, RMS N); not a node '
              'parameter')
    created = not output_dir.exists()
    output_dir.mkdir(parents=True, exist_ok=True)
    staged: list[tuple[Path, Path]] = []
    try:                                # everything rendered first, then moved in at once
        for r in results:
            tmp = _stage(output_dir, f'axis_{r.params.name}.yaml')
            staged.append((tmp, output_dir / f'axis_{r.params.name}.yaml'))
            with open(tmp, 'w') as fh:
                fh.write(axis_document(r.params, header))
                fh.flush()
                os.fsync(fh.fileno())
            if plot:
                tmp = _stage(output_dir, f'axis_{r.params.name}.png')
                staged.append((tmp, output_dir / f'axis_{r.params.name}.png'))
                plot_axis(r, tmp)
        _commit(staged, overwrite)
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        if created and not any(output_dir.iterdir()):
            output_dir.rmdir()
        raise
    if progress:
        for r in results:
            f = r.fit
            progress(f'axis {r.params.name}: model {r.params.friction.model} '
                     f'(held-out RMS conventional {f["rms_heldout_conventional"]:.4f} N, '
                     f'gaussian {f["rms_heldout_gaussian"]:.4f} N; n = {f["n_positive"]}/'
                     f'{f["n_negative"]}) -> {output_dir / ("axis_" + r.params.name + ".yaml")}')
    return results


__all__ = ['AxisResult', 'AxisSeries', 'IdentificationError', 'Options', 'identify_axis',
           'plot_axis', 'read_bag', 'run']
