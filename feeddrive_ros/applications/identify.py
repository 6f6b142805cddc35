"""Offline friction identification: rosbag2 bags in, per-axis parameter files out.

The ``identifier`` node is a thin wrapper around :func:`run`; the batch campaign calls
the same functions. Nothing here imports rclpy.

Pipeline, per axis (the math is in :mod:`feeddrive_ros.core.identification`):

1. read ``joint_states`` (stamp, position, effort = applied force) and, where the bag
   has it, ``reference`` (points at ``header.stamp + time_from_start``, read at the
   joint_states stamps plus the reference's lag found by cross-correlation); NaN
   samples are dropped and counted;
2. the eq. (7) estimate of every bag, standstill, filter edges and transients excluded;
   or, with no mass given, the inverse dynamic model ``f = m a + c + F(v)``: the mass
   from the acceleration at equal speeds on every sample away from standstill and
   reversals, ``d = f - m a`` (:func:`identify_axis`);
3. velocity bins per direction; the number of Gaussians per direction by K-fold
   cross-validation over passes; eq. (2) by Nelder-Mead; with the mass estimated, a
   second mass pass with the bristle terms of that curve, and the force offset split
   off (equal breakaway both ways);
4. eq. (1) on the constant-velocity plateaus (Sec. 3.3) when the bags have them, else
   on the bins; the Stribeck term kept only if it lowers the held-out RMS by 10 %;
5. ``friction.model`` = the model with the lower held-out RMS (``model`` forces one);
6. the inverse models' relative force error and RMS on the training samples and on the
   ``validation_bags`` (held out), beside a Coulomb + viscous + offset least-squares
   baseline with the mass unknown;
7. ``axis_<name>.yaml`` (contract schema plus a ``fit`` section) and ``axis_<name>.png``
   (the paper's Figs. 2 and 5, and the force over time), all written only after every
   axis succeeded, atomically, never over an existing file unless ``overwrite``.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from ..core import identification as idf
from ..core.axis import AxisParams
from ..core.errors import ConfigError
from ..core.friction import AxisFriction, FrictionMap, GaussianParams
from ..io.axis_yaml import axis_document

#: what to record when a bag lacks something
SWEEP_HINT = ('the constant-velocity sweep of Sec. 3.3 (trajectory preset paper_sweep, '
              'e.g. bags/constant_velocity_sweep)')
SINE_HINT = ('the sine experiment of Sec. 3.4 (trajectory preset paper_sine, '
             'e.g. bags/identification_sine)')
EXPERIMENT_HINT = f'{SINE_HINT} or {SWEEP_HINT}'
MODEL_CHOICES = ('auto', 'conventional', 'gaussian')
OFFSET_CHOICES = ('auto', 'estimate', 'zero')
#: what to record when the mass cannot be separated from friction
EXCITATION_HINT = ('an excitation that accelerates and decelerates at every speed, e.g. '
                   'the trajectory preset ident_multisine (or the sine of Sec. 3.4)')
#: the estimated mass is refused when its standard error exceeds this fraction
MASS_MAX_RELATIVE_ERROR = 0.02
#: or when the inertial force at equal speeds is below this fraction of the friction
MASS_MIN_INERTIAL_SHARE = 0.05
#: samples this many cut-off periods around a velocity reversal are not fitted
REVERSAL_GUARD_PERIODS = 1.0
STRIBECK_CHOICES = ('auto', 'on', 'off')
SOURCE_CHOICES = ('auto',) + idf.ACCELERATION_SOURCES

Progress = Callable[[str], None]
#: a bag is a constant-velocity sweep when this share of its fitted samples lies on
#: sliding plateaus and each direction has at least this many of them
PLATEAU_SHARE = 0.8
PLATEAU_MIN_PER_DIRECTION = 6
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
        Zero-phase low-pass cut-off [Hz]; 0 = from each bag's sample rate
        (:func:`~feeddrive_ros.core.identification.auto_cutoff`).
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
        Velocity bins per direction; 0 = from the samples and the speed range
        (:func:`~feeddrive_ros.core.identification.auto_bins`).
    edge : float
        Seconds dropped at both ends of every contiguous stretch.
    max_inertia_ratio : float
        Transient exclusion, see :func:`~feeddrive_ros.core.identification.estimate`;
        -1 = automatic: 0.5 with a given mass (eq. (7) as before), 0 (keep every
        sample) when the mass is estimated (acceleration is then a regressor).
    force_offset : str
        ``auto`` (estimate the offset when the mass is estimated, else 0 as eq. (7)
        has it), ``estimate`` or ``zero``. The offset is the mean of the fitted
        eq. (2) curve's limits at v -> 0+ and v -> 0-: the friction keeps a breakaway
        force of the same size both ways (as eq. (1) has it); any asymmetry of it is
        the offset.
    model : str
        ``auto`` (lower held-out RMS), ``conventional`` or ``gaussian``.
    stribeck : str
        ``auto`` (kept if it lowers the held-out RMS by 10 %), ``on`` or ``off``.
    lugre : bool
        Also fit LuGre bristle stiffness and damping around the eq. (2) curve at the
        velocity reversals (written as ``<axis>.lugre``; configuration G uses them).
    """

    cutoff_hz: float = 0.0
    n_gaussians: int = -1
    max_gaussians: int = 4
    velocity_min: float = 2e-4
    velocity_max: float = 0.0
    acceleration_source: str = 'auto'
    folds: int = 3
    bins: int = 0
    edge: float = 1.0
    max_inertia_ratio: float = -1.0
    model: str = 'auto'
    stribeck: str = 'auto'
    lugre: bool = True
    force_offset: str = 'auto'

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first invalid setting."""
        def positive(key):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(key, 'must be > 0', v)
        for key in ('velocity_min', 'edge'):
            positive(key)
        if not (isinstance(self.cutoff_hz, (int, float)) and math.isfinite(self.cutoff_hz)
                and self.cutoff_hz >= 0):
            raise ConfigError('cutoff_hz', 'must be > 0 Hz, or 0 (from the sample rate)',
                              self.cutoff_hz)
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
        if not (self.bins == 0 or 10 <= self.bins <= 5000):
            raise ConfigError('bins', 'must be 0 (automatic) or in 10..5000', self.bins)
        if not (math.isfinite(self.max_inertia_ratio) and (self.max_inertia_ratio >= 0
                                                           or self.max_inertia_ratio == -1)):
            raise ConfigError('max_inertia_ratio', 'must be >= 0 (0 = keep transients) or '
                              '-1 (automatic)', self.max_inertia_ratio)
        for key, choices in (('acceleration_source', SOURCE_CHOICES),
                             ('model', MODEL_CHOICES), ('stribeck', STRIBECK_CHOICES),
                             ('force_offset', OFFSET_CHOICES)):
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
    #: the reference was read at ``t + reference_shift`` [s] (it lagged the samples)
    reference_shift: float = 0.0
    #: why a recorded reference is not used ('' when it is, or there is none)
    reference_note: str = ''


def _topic_name(name: str) -> str:
    return name if name.startswith('/') else '/' + name


def _reference_points(raws, axes: Sequence[str]):
    """(t [s], p, v, a of shape (K, n_axes)) of the reference the controller followed.

    As :meth:`~feeddrive_ros.core.trajectory.ReferenceBuffer.insert` does, a message
    replaces every point of earlier messages at or after its own first point.
    """
    from ..io.cdr_batch import decode_joint_trajectories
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
    from ..io.bags import BagError, bag_topics, read_messages
    from ..io.cdr_batch import TYPENAME, decode_joint_states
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
            shift = reference_lag(t, x, rt, rv[:, j])
            if shift:
                rt = rt - shift
            # covered: within two reference periods of a point (no made-up ramp across a
            # gap between two runs in one bag)
            step = float(np.median(np.diff(rt))) if rt.size > 1 else 0.0
            i = np.clip(np.searchsorted(rt, t), 1, max(rt.size - 1, 1))
            near = np.minimum(np.abs(t - rt[i - 1]), np.abs(rt[np.minimum(i, rt.size - 1)] - t))
            inside = (t >= rt[0]) & (t <= rt[-1]) & (near <= 2.0 * step + 1e-9)
            if inside.sum() >= max(64, t.size // 2):
                s = AxisSeries(bag, t[inside], x[inside], f[inside],
                               np.interp(t[inside], rt, rp[:, j]),
                               np.interp(t[inside], rt, rv[:, j]),
                               np.interp(t[inside], rt, ra[:, j]), dropped, shift)
                if (~inside).sum():
                    s.dropped['outside reference'] = int((~inside).sum())
            else:
                s.reference_note = (f'the reference covers {int(inside.sum())} of {t.size} '
                                    'samples (another clock, or another run?): not used')
        out[name] = s
    return out


def reference_lag(t, x, rt, rv, max_lag: float = 2.0) -> float:
    """How late [s] the reference was stamped against the samples, 0 when within two
    sample periods: the lag of the cross-correlation peak of the measured velocity
    (filtered position differentiated) and the reference velocity, within ``max_lag``.
    A controller tracks its reference to within a few periods, so a larger lag is the
    recording's (another clock, a latency) and the reference is read that much later."""
    t = np.asarray(t, dtype=float)
    if t.size < 64 or np.size(rt) < 2:
        return 0.0
    period = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1], period)
    if grid.size < 64:
        return 0.0
    xg = np.interp(grid, t, x)
    cutoff = min(idf.auto_cutoff(period), 0.2 / period)
    vm = np.gradient(idf.lowpass(xg, period, cutoff), period)
    vr = np.interp(grid, rt, rv, left=0.0, right=0.0)
    vm, vr = vm - vm.mean(), vr - vr.mean()
    if not (np.any(vm) and np.any(vr)):
        return 0.0
    n = 1 << int(np.ceil(np.log2(2 * grid.size)))
    cc = np.fft.irfft(np.conj(np.fft.rfft(vm, n)) * np.fft.rfft(vr, n), n)
    k_max = min(int(max_lag / period), grid.size - 1)
    lags = np.r_[np.arange(0, k_max + 1), np.arange(-k_max, 0)]
    vals = np.r_[cc[:k_max + 1], cc[n - k_max:]]
    i = int(np.argmax(vals))
    k = int(lags[i])
    if abs(k) <= 2:
        return 0.0
    # sub-sample: the parabola through the peak and its neighbours
    c0, cm, cp = cc[k % n], cc[(k - 1) % n], cc[(k + 1) % n]
    den = cm - 2 * c0 + cp
    frac = 0.5 * (cm - cp) / den if den < 0 else 0.0
    return float((k + frac) * period)


# --- identification --------------------------------------------------------------------

@dataclass
class AxisResult:
    """What the identifier found for one axis (and what it plots)."""

    params: AxisParams
    fit: dict
    v: np.ndarray                      # valid samples' velocities [m/s]
    d: np.ndarray                      # and friction estimates [N] (offset removed)
    bins: dict[bool, idf.Bins]
    plateaus: list[idf.Plateau]
    #: (title, t [s], measured f [N], {label: predicted f [N]}) for the force plot
    trace: tuple | None = None


@dataclass
class _Prepared:
    """One bag's eq. (7) ingredients for one axis (see :func:`_prepare`)."""

    series: AxisSeries
    est: idf.Estimate
    usable: np.ndarray          # moving, inside a stretch, away from reversals, finite
    period: float
    cutoff: float
    source: str


def _prepare(name: str, s: AxisSeries, mass: float, opts: Options, inertia: float,
             inverse: bool) -> _Prepared | None:
    """The filtered force, acceleration and velocity of one bag (None: too short)."""
    if s.t.size < 64:
        return None
    src = opts.acceleration_source
    if src == 'auto':
        src = 'reference_corrected' if s.ref_a is not None else 'position'
    if src != 'position' and s.ref_a is None:
        raise IdentificationError(f'{s.bag}: acceleration_source {src} needs the reference '
                                  f'topic, which the bag does not have for axis {name}')
    period = float(np.median(np.diff(s.t)))
    cutoff = opts.cutoff_hz or idf.auto_cutoff(period, inverse)
    if not cutoff < 0.5 / period:
        raise ConfigError('cutoff_hz', f'must be below the Nyquist frequency '
                          f'{0.5 / period:g} Hz of {s.bag}', opts.cutoff_hz)
    est = idf.estimate(s.t, s.position, s.effort, mass, ref_p=s.ref_p, ref_v=s.ref_v,
                       ref_a=s.ref_a, source=src, cutoff_hz=cutoff,
                       v_min=opts.velocity_min, edge=opts.edge, max_inertia_ratio=inertia)
    usable = (est.inner & (np.abs(est.v) >= opts.velocity_min)
              & ~idf.near_reversal(est.v, s.t, REVERSAL_GUARD_PERIODS / cutoff))
    if opts.velocity_max:
        usable &= np.abs(est.v) <= opts.velocity_max
    return _Prepared(s, est, usable, period, cutoff, src)


def _inverse_samples(preps: Sequence[_Prepared]):
    """(t, f, a, v) of the usable samples of the bags, concatenated."""
    if not preps:
        z = np.zeros(0)
        return z, z, z, z
    cat = [np.concatenate(x) for x in zip(*[
        (p.series.t[p.usable], p.est.f[p.usable], p.est.a_model[p.usable],
         p.est.v[p.usable]) for p in preps])]
    return tuple(cat)


def _figures(f, f_hat) -> dict:
    rel, rms = idf.force_error(f, f_hat)
    return {'relative_error': round(rel, 6), 'rms': round(rms, 6)}


def _inverse_figures(f, a, v, mass, offset, fmaps, base: idf.InverseLSQ) -> dict:
    """||f - f_hat|| / ||f|| and RMS [N] of each inverse model on (f, a, v)."""
    out = {'samples': int(f.size)}
    for model, fmap in fmaps.items():
        out[model] = _figures(f, mass * a + offset + fmap(v[:, None])[:, 0])
    out['baseline_lsq'] = _figures(f, base.predict(a, v))
    return out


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


def _lopo_conventional(pv, pf, w, stribeck: bool, offset: bool) -> float:
    """Weighted held-out RMS [N] of eq. (1) (with an offset) on plateau means, each interior
    plateau of each direction held out in turn and the rest of both directions fitted."""
    sse = cnt = 0.0
    full, _ = idf.fit_conventional_offset(pv, pf, stribeck=stribeck, offset=offset)
    start = (full.stribeck_velocity, full.stribeck_exponent) if stribeck else None
    for positive in (True, False):
        idx = np.flatnonzero((pv > 0) == positive)
        idx = idx[np.argsort(np.abs(pv[idx]))][1:-1]
        for i in idx:
            keep = np.arange(pv.size) != i
            p, c = idf.fit_conventional_offset(pv[keep], pf[keep], stribeck=stribeck,
                                               offset=offset, start=start)
            r = c + float(FrictionMap(['conventional'], [p], [None])(pv[i:i + 1, None])[0, 0]
                          ) - pf[i]
            sse += w[i] * r * r
            cnt += w[i]
    return math.sqrt(sse / cnt) if cnt else math.inf


def identify_axis(name: str, series: Sequence[AxisSeries], mass: float | None, opts: Options,
                  progress: Progress | None = None,
                  validation: Sequence[AxisSeries] = ()) -> AxisResult:
    """Identify one axis from its series (one per bag).

    With ``mass`` the friction is eq. (7), ``d = f - m x''``, as the paper does. With
    ``mass`` None the inverse dynamic model ``f = m a + c + F(v)`` is identified: the
    mass from the acceleration at equal speeds (:func:`~feeddrive_ros.core.identification.estimate_mass`),
    then F and the offset c on ``f - m a`` of every usable sample. ``validation``
    series are not fitted: the inverse models' force errors are measured on them.
    """
    opts.validate()
    estimated = mass is None
    inertia = opts.max_inertia_ratio if opts.max_inertia_ratio >= 0 else (
        0.0 if estimated else 0.5)
    with_offset = opts.force_offset == 'estimate' or (opts.force_offset == 'auto'
                                                      and estimated)
    vs, ds, pids, plats, plat_pass, plat_sign, sources = [], [], [], [], [], [], set()
    pass_base = 0
    dropped: dict[str, int] = {}
    n_samples = stick_slip = 0
    windows: dict[float, list] = {}             # reversal windows by sample period
    preps, accs = [], []
    for s in series:
        for k, c in s.dropped.items():
            dropped[k] = dropped.get(k, 0) + c
        n_samples += s.t.size
        p = _prepare(name, s, 0.0 if estimated else float(mass), opts, inertia, estimated)
        if p is not None:
            preps.append(p)
    if n_samples < 200:
        raise IdentificationError(f'axis {name}: too few joint_states samples ({n_samples}, '
                                  f'need 200 or more); record {EXPERIMENT_HINT}')
    mass_fit = None
    if estimated:
        _, f_u, a_u, v_u = _inverse_samples(preps)
        _side_check(name, v_u, 5)
        counts = [(v_u > 0).sum(), (v_u < 0).sum()]
        edges_m = []
        for side in (v_u > 0, v_u < 0):
            sp = np.abs(v_u[side])
            nb = opts.bins or idf.auto_bins(counts, float(sp.max() - sp.min()),
                                            preps[0].period)
            edges_m.append(idf.bin_edges(float(sp.min()), float(sp.max()), nb))
        mass_fit = idf.estimate_mass(v_u, f_u, a_u, *edges_m)
        m_est, rse = mass_fit.mass, mass_fit.relative_error
        if progress:
            progress(f'axis {name}: mass {m_est:.4g} kg +- {mass_fit.standard_error:.2g} kg '
                     f'estimated from {mass_fit.samples} samples (not given)')
        if (not (m_est > 0) or not rse <= MASS_MAX_RELATIVE_ERROR
                or not mass_fit.inertial_share >= MASS_MIN_INERTIAL_SHARE):
            raise IdentificationError(
                f'axis {name}: the mass cannot be separated from friction: at equal speeds '
                f'the bags hardly accelerate (inertial force {100 * mass_fit.inertial_share:.1f} % '
                f'of the friction, need {100 * MASS_MIN_INERTIAL_SHARE:g} %; mass estimate '
                f'{m_est:.4g} kg with a standard error of {100 * rse:.1f} %, need '
                f'{100 * MASS_MAX_RELATIVE_ERROR:g} %), as constant-velocity plateaus '
                f'alone do; record {EXCITATION_HINT}, or give the mass (masses, or a '
                f'--params-file with {name}.mass)')
        mass = m_est
    mass = float(mass)
    for p in preps:
        s, est, period = p.series, p.est, p.period
        sources.add(p.source)
        if estimated:                   # f = m a + c + F(v): every usable sample
            est.d = est.f - mass * est.a_model
            valid = p.usable
        else:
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
        for q in idf.plateaus(est.v, est.d, accel, steady, period, accel_tol=tol, t=s.t,
                              cutoff_hz=p.cutoff):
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
        accs.append(est.a_model[valid])
        pids.append(pid[valid] + pass_base)
        pass_base += int(pid.max()) + 1 if steady.any() else 0
    v = np.concatenate(vs) if vs else np.zeros(0)
    d = np.concatenate(ds) if ds else np.zeros(0)
    pid = np.concatenate(pids) if pids else np.zeros(0, int)
    _side_check(name, v, 5)
    # passes dealt to folds per direction; a plateau is held out with its pass
    fold_all = idf.folds_of(np.concatenate([pid, np.array(plat_pass, dtype=int)]), opts.folds,
                            np.concatenate([v, np.where(plat_sign, 1.0, -1.0)]))
    fold, plat_fold = fold_all[:pid.size], fold_all[pid.size:]
    # a constant-velocity sweep (Sec. 3.3): most samples on sliding plateaus, enough of
    # them per direction. Its speeds are sparse, so eq. (2) is fitted on the plateau means
    # and n chosen by leave-one-plateau-out (idf.select_gaussians_plateaus)
    plat_v = np.array([q.velocity for q in plats])
    on_plateaus = sum(q.samples for q in plats if abs(q.velocity) >= opts.velocity_min)
    sweep = (not estimated and all(np.sum(m) >= PLATEAU_MIN_PER_DIRECTION
                                   for m in (plat_v > 0, plat_v < 0))
             and on_plateaus >= PLATEAU_SHARE * v.size)
    edges, sel, bins, ranges = {}, {}, {}, {}
    counts = [(v > 0).sum(), (v < 0).sum()]
    n_bins = opts.bins or min(idf.auto_bins(counts, float(np.ptp(np.abs(v[m]))),
                                            max(p.period for p in preps))
                              for m in (v > 0, v < 0))
    for positive in (True, False):
        side = 'positive' if positive else 'negative'
        speed = np.abs(v[v > 0] if positive else v[v < 0])
        edges[positive] = idf.bin_edges(float(speed.min()), float(speed.max()), n_bins)
        ranges[side] = [float(speed.min()), float(speed.max())]
        if progress:
            progress(f'axis {name}: fitting eq. (2), {side} direction ({n_bins} velocity '
                     'bins)')
        try:
            if sweep:
                qs = [q for q in plats if (q.velocity > 0) == positive]
                sel[positive] = idf.select_gaussians_plateaus(
                    [q.velocity for q in qs], [q.friction for q in qs],
                    [q.standard_error for q in qs], positive, n_max=opts.max_gaussians,
                    n_force=None if opts.n_gaussians < 0 else opts.n_gaussians,
                    free_level=with_offset, counts=[q.samples for q in qs])
            else:
                sel[positive] = idf.select_gaussians(
                    v, d, fold, edges[positive], positive, n_max=opts.max_gaussians,
                    n_force=None if opts.n_gaussians < 0 else opts.n_gaussians,
                    free_level=with_offset)
        except ValueError as exc:
            raise IdentificationError(f'axis {name}, {side} direction: {exc}; record a run '
                                      f'that covers more speeds: {EXPERIMENT_HINT}') from None
        bins[positive] = sel[positive].bins
    def breakaway_offset() -> float:
        """The offset: the mean of the fitted eq. (2) curve's limits at v -> 0+ and 0-
        (the breakaway force is taken to be the same both ways, as in eq. (1))."""
        fm = FrictionMap(['gaussian'], [None],
                         [GaussianParams(sel[True].branch, sel[False].branch)])
        return 0.5 * float(fm.limit_at_zero(True)[0] + fm.limit_at_zero(False)[0])

    if estimated:
        # second pass: the bristle terms of the fitted curve as regressors beside the
        # acceleration (estimate_mass), then the branches again from the first pass's
        # fits with the corrected mass (warm starts: n stays)
        acc = np.concatenate(accs)
        c1 = breakaway_offset() if with_offset else 0.0
        first = FrictionMap(['gaussian'], [None], [GaussianParams(
            replace(sel[True].branch, coulomb=sel[True].branch.coulomb - c1),
            replace(sel[False].branch, coulomb=sel[False].branch.coulomb - c1))])
        f_all = d + mass * acc
        second = idf.estimate_mass(v, f_all, acc, edges[True], edges[False],
                                   extra=idf.bristle_regressors(first, v, acc))
        if second.mass > 0 and second.relative_error <= MASS_MAX_RELATIVE_ERROR:
            if progress:
                progress(f'axis {name}: mass {second.mass:.4g} kg +- '
                         f'{second.standard_error:.2g} kg with the bristle terms')
            d = f_all - second.mass * acc
            mass, mass_fit = second.mass, second
            for positive in (True, False):
                sl = sel[positive]
                b = idf.bin_samples(v, d, edges[positive], positive)
                seq = idf.fit_gaussian_sequence(b.v, b.d, positive, sl.n, warm=sl.sequence,
                                                free_level=with_offset)
                if len(seq) > sl.n:
                    sl.branch, mse = seq[sl.n]
                    sl.fit_rms, sl.bins = float(np.sqrt(mse)), b
                    bins[positive] = b
    offset = 0.0
    if with_offset:
        if sweep:       # the offset of eq. (1) fitted with one on the plateau means
            offset = idf.fit_conventional_offset(
                plat_v, [q.friction for q in plats], stribeck=False)[1]
        else:
            offset = breakaway_offset()
        for positive in (True, False):
            sl = sel[positive]
            sgn = 1.0 if positive else -1.0
            br = replace(sl.branch, coulomb=sl.branch.coulomb - offset)
            b = idf.Bins(sl.bins.v, sl.bins.d - offset, sl.bins.count)
            if sgn * br.coulomb < 0:
                # the level took the other sign (a Gaussian holds the breakaway force):
                # the branch again on the data without the offset, eta0 of its sign
                pw = (idf.plateau_weights([q.standard_error for q in plats
                                           if (q.velocity > 0) == positive])
                      if sweep else None)
                seq = idf.fit_gaussian_sequence(b.v, b.d, positive, sl.n, warm=sl.sequence,
                                                weight=pw, spaced=sweep)
                if len(seq) > sl.n:
                    br, mse = seq[sl.n]
                    sl.fit_rms = float(np.sqrt(mse))
            sl.branch, sl.bins = br, b
            bins[positive] = b
        d = d - offset
        for i, q in enumerate(plats):
            plats[i] = replace(q, friction=q.friction - offset)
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
    if sweep:
        has_folds = True
        pw = np.empty(pv.size)
        for positive in (True, False):
            m = (pv > 0) == positive
            pw[m] = idf.plateau_weights([q.standard_error for q, k in zip(plats, m) if k])
        cv_plain = _lopo_conventional(pv, pdv, pw, False, with_offset)
    else:
        cv_plain = _cv_conventional(v, d, fold, edges, plateaus_by_fold, False) if has_folds \
            else math.inf
    # eq. (1) has one parameter set for both directions: on an asymmetric axis it is a
    # fair baseline only with the force offset beside it (force_offset:=estimate); on a
    # sweep without one, the figure eq. (1) would have with an offset is reported too
    stribeck = opts.stribeck == 'on'
    cv_str = math.inf
    if opts.stribeck == 'auto' and cv_x.size >= 6 and has_folds:
        cv_str = (_lopo_conventional(pv, pdv, pw, True, with_offset) if sweep else
                  _cv_conventional(v, d, fold, edges, plateaus_by_fold, True))
        stribeck = cv_str < (1.0 - idf.STRIBECK_GAIN) * cv_plain
    conv = idf.fit_conventional(cv_x, cv_y, stribeck=stribeck)
    cv_offset = (_lopo_conventional(pv, pdv, pw, stribeck, True) if sweep and not with_offset
                 else math.inf)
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
        selected_by = ('held-out RMS, leave-one-plateau-out on the plateau means (weighted '
                       'by their standard errors)' if sweep else
                       f'held-out RMS, {opts.folds}-fold cross-validation by pass')
    else:
        model = 'gaussian' if fit_gauss <= fit_conv else 'conventional'
        selected_by = 'in-sample RMS (too few passes to hold data out)'

    def rounded(x):
        return round(float(x), 9)

    def evaluated(values):
        """The cross-validated RMS per n up to the last n evaluated (no placeholders)."""
        vals = [float(x) for x in values]
        while vals and not math.isfinite(vals[-1]):
            vals.pop()
        return [rounded(x) if math.isfinite(x) else None for x in vals]

    cutoffs = sorted({round(p.cutoff, 6) for p in preps})
    fit = {
        'selected_by': selected_by,
        'source': sorted({s.bag for s in series}),
        'acceleration_source': ','.join(sorted(sources)),
        'cutoff_hz': cutoffs[0] if len(cutoffs) == 1 else cutoffs,
        'cutoff_source': ('cutoff_hz parameter' if opts.cutoff_hz else
                          'automatic: a quarter of the Nyquist frequency, at most 25 Hz '
                          '(mass estimated)' if estimated else
                          'automatic: a tenth of the Nyquist frequency, at most 25 Hz'),
        'bins': int(n_bins),
        'bins_source': ('bins parameter' if opts.bins else 'automatic: about 0.2 s of '
                        'samples a bin on the sparser direction, 20..150, at least 20 um/s '
                        'wide'),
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
                        'of the best leave-one-plateau-out RMS, among fits inside the '
                        'envelope of neighbouring plateau means' if sweep else
                        f'smallest n within {idf.N_TOLERANCE * 100:g} % of the peak friction '
                        f'of the best {opts.folds}-fold cross-validated RMS'),
    }
    for side, positive in (('positive', True), ('negative', False)):
        cv = evaluated(sel[positive].cv_rms)
        if cv and all(x is not None for x in cv):
            fit[f'cv_rms_{side}'] = cv
    for key, value in (('rms_heldout_conventional', cv_conv),
                       ('rms_heldout_gaussian', cv_gauss),
                       ('rms_heldout_conventional_with_offset',
                        cv_offset if not with_offset else math.inf)):
        if math.isfinite(value):
            fit[key] = rounded(value)
    # in-sample RMS only where the bins outnumber the parameters (else it is 0 by
    # construction, not a figure of the fit)
    n_bins_fit = bins[True].size + bins[False].size
    if n_bins_fit > 2 + (4 if stribeck else 2):
        fit['rms_fit_conventional'] = rounded(fit_conv)
    if all(bins[p].size > 2 + 3 * sel[p].n for p in (True, False)):
        fit['rms_fit_gaussian'] = rounded(fit_gauss)
    fit['conventional_data'] = (f'{len(plats)} constant-velocity plateaus' if use_plateaus
                                else 'velocity bins (no constant-velocity plateaus)')
    fit['plateaus_stick_slip'] = int(stick_slip)
    fit['gaussian_data'] = ('constant-velocity plateau means (a sweep: sparse speeds)'
                            if sweep else 'velocity bins')
    fit['plateau_test'] = (f'stick-slip when {100 * idf.MAX_STOPPED:g} % or more of a '
                           f'plateau\'s samples stopped (speed below '
                           f'{100 * idf.STOP_SPEED:g} % of its mean, or reversed)')
    if plats:
        # per-plateau means (offset removed, as the curves) with their uncertainty, as
        # parallel arrays (a ROS 2 parameter file holds arrays of one scalar type only)
        qs = sorted(plats, key=lambda q: q.velocity)
        fit['plateaus'] = {'velocity': [rounded(q.velocity) for q in qs],
                           'friction': [rounded(q.friction) for q in qs],
                           'standard_error': [rounded(q.standard_error) for q in qs],
                           'samples': [int(q.samples) for q in qs],
                           'period': [round(q.period, 9) for q in qs]}
    fit['stribeck'] = bool(stribeck)
    shifts = {s.bag: s.reference_shift for s in series if s.reference_shift}
    if shifts:
        fit['reference_shift_s'] = [round(x, 6) for x in shifts.values()]
    notes = [f'{s.bag}: {s.reference_note}' for s in series if s.reference_note]
    if notes:
        fit['reference_note'] = notes

    # the inverse dynamic model f = m a + c + F(v) and the least-squares baseline
    _, f_u, a_u, v_u = _inverse_samples(preps)
    base = idf.fit_inverse_lsq(a_u, v_u, f_u)
    fit['mass_source'] = ('estimated: inverse dynamic model f = m a + c + F(v), the '
                          'acceleration at equal speeds' if estimated else 'given')
    if mass_fit is not None:
        fit['mass_estimate'] = {
            'mass': rounded(mass_fit.mass), 'standard_error': rounded(mass_fit.standard_error),
            'relative_standard_error': round(mass_fit.relative_error, 6),
            'inertial_share': round(mass_fit.inertial_share, 6), 'samples': mass_fit.samples}
    fit['force_offset_source'] = (
        'estimated: the mean of the fitted eq. (2) limits at v -> 0+ and 0- (the '
        'breakaway force taken equal both ways)' if with_offset else
        'not estimated (0): ' + ('force_offset parameter' if opts.force_offset == 'zero'
                                 else 'the mass is given, eq. (7) as the paper'))
    fit['excitation_condition_number'] = round(base.condition_number, 6)
    fmaps = {m_: FrictionMap([m_], [conv], [gauss]) for m_ in ('gaussian', 'conventional')}
    fit['inverse_model_training'] = _inverse_figures(f_u, a_u, v_u, mass, offset, fmaps, base)
    fit['baseline_lsq'] = {'mass': rounded(base.mass), 'offset': rounded(base.offset),
                           'coulomb': rounded(base.coulomb), 'viscous': rounded(base.viscous)}
    trace_src = ('training', preps[0]) if preps else None
    if validation:
        vpreps = []
        for s in validation:
            p = _prepare(name, s, mass, opts, inertia, estimated)
            if p is None or not p.usable.any():
                raise IdentificationError(f'{s.bag}: validation bag has no usable samples of '
                                          f'axis {name} (moving, away from reversals)')
            vpreps.append(p)
        _, f_v, a_v, v_v = _inverse_samples(vpreps)
        val = {'bags': [s.bag for s in validation]}
        val.update(_inverse_figures(f_v, a_v, v_v, mass, offset, fmaps, base))
        val['selected'] = model
        val['selected_vs_baseline'] = round(val[model]['relative_error']
                                            / val['baseline_lsq']['relative_error'], 6)
        fit['validation'] = val
        trace_src = ('validation', vpreps[0])
        if progress:
            o = 'conventional' if model == 'gaussian' else 'gaussian'
            progress(f'axis {name}: held-out force error on {len(validation)} validation '
                     f'bag(s), {val["samples"]} samples: {model} (selected) '
                     f'{100 * val[model]["relative_error"]:.2f} % ({val[model]["rms"]:.4f} N), '
                     f'{o} {100 * val[o]["relative_error"]:.2f} %, least-squares Coulomb + '
                     f'viscous + offset baseline {100 * val["baseline_lsq"]["relative_error"]:.2f} '
                     f'% ({val["baseline_lsq"]["rms"]:.4f} N)')
    trace = None
    if trace_src is not None:
        kind, p = trace_src
        u = p.usable
        t_, f_, a_, v_ = p.series.t, p.est.f, p.est.a_model, p.est.v
        pred = {f'{model} (selected)': mass * a_ + offset + fmaps[model](v_[:, None])[:, 0],
                'least-squares baseline': base.predict(a_, v_)}
        trace = (f'{kind} bag {Path(p.series.bag).name}', t_, np.where(u, f_, np.nan),
                 {k: np.where(u, x, np.nan) for k, x in pred.items()})
    extra: dict = {'fit': fit}
    if opts.lugre:
        # bags of different rates: the period with the most windows
        window_period, wins = max(windows.items(), key=lambda kv: len(kv[1]),
                                  default=(0.0, []))
        if len(wins) > LUGRE_MAX_WINDOWS:       # a long bag: an even spread is plenty
            keep = np.linspace(0, len(wins) - 1, LUGRE_MAX_WINDOWS).round().astype(int)
            wins = [wins[i] for i in keep]
        if offset:                      # the bristles see the force beyond the offset
            wins = [(x0, v0, fw - offset, xw) for x0, v0, fw, xw in wins]
        if progress:
            progress(f'axis {name}: fitting LuGre bristles at {len(wins)} reversals')
        fit['lugre_windows'] = len(wins)
        try:
            br = idf.fit_bristles(wins, mass, FrictionMap(['gaussian'], [None], [gauss]),
                                  window_period)
            extra['lugre'] = {'bristle_stiffness': br.sigma0, 'bristle_damping': br.sigma1}
            fit['lugre_windows'] = br.windows
            fit['lugre_rms_position'] = round(br.rms, 12)
        except ValueError as exc:
            fit['lugre_note'] = f'not fitted: {exc}'
            if progress:
                progress(f'axis {name}: LuGre bristles not fitted ({exc})')
    params = AxisParams(name, float(mass), AxisFriction(model, conv, gauss), extra,
                        round(float(offset), 9) if (with_offset or estimated) else None)
    AxisParams.from_mapping(name, params.to_mapping())          # refuse invalid results
    return AxisResult(params, fit, v, d, bins, plats, trace)


# --- output ----------------------------------------------------------------------------

def plot_axis(result: AxisResult, path: Path) -> Path:
    """Friction estimate vs velocity with both fitted models (Figs. 2 and 5), as PNG."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    p = result.params
    if result.trace is None:
        fig, ax = plt.subplots(figsize=(8, 5), dpi=110)
    else:
        fig, (ax, ax_t) = plt.subplots(1, 2, figsize=(15, 5), dpi=110,
                                       gridspec_kw={'width_ratios': [1.0, 1.2]})
        _plot_trace(ax_t, result)
    step = max(1, result.v.size // 20000)
    ax.plot(result.v[::step] * 1e3, result.d[::step], ',', color='0.75',
            label='eq. (7) estimate (samples)')
    sweep = result.fit.get('gaussian_data', '').startswith('constant')
    for positive, b in ({} if sweep else result.bins).items():
        ax.plot(b.v * 1e3, b.d, '.', ms=3, color='tab:blue',
                label='bin means' if positive else None)
    if result.plateaus:
        # plateau means with 2 standard errors (batch means), both curves drawn over them
        ax.errorbar([q.velocity * 1e3 for q in result.plateaus],
                    [q.friction for q in result.plateaus],
                    yerr=[2 * q.standard_error for q in result.plateaus], fmt='kx', ms=5,
                    capsize=2, lw=0.8,
                    label='constant-velocity plateau means +- 2 s.e. (Sec. 3.3)')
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
    held = {m: result.fit.get(f'rms_heldout_{m}') for m in ('conventional', 'gaussian')}
    if all(x is not None for x in held.values()):
        quality = (f'held-out RMS: conventional {held["conventional"]:.4f} N, Gaussian '
                   f'{held["gaussian"]:.4f} N')
    else:
        quality = 'in-sample RMS only (too few passes to hold data out)'
    ax.set_title(f'axis {p.name}: identified friction, m = {p.mass:.4g} kg '
                 f'({result.fit.get("mass_source", "given").split(":")[0]}), offset '
                 f'{p.offset:.4f} N\n{quality}', fontsize=9)
    ax.legend(fontsize=8, loc='upper left')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, format='png')
    plt.close(fig)
    return Path(path)


def _plot_trace(ax, result: AxisResult) -> None:
    """Measured force and the inverse models' predictions over time (one bag)."""
    title, t, f, preds = result.trace
    step = max(1, t.size // 20000)
    t0 = float(t[0])
    ax.plot((t[::step] - t0), f[::step], color='k', lw=0.8, label='measured force (filtered)')
    for (label, fh), color in zip(preds.items(), ('tab:red', 'tab:green')):
        ax.plot((t[::step] - t0), fh[::step], color=color, lw=0.8, alpha=0.8, label=label)
    val = result.fit.get('validation') or result.fit.get('inverse_model_training', {})
    sel = result.params.friction.model
    if sel in val:
        ax.set_title(f'{title}: ||f - f_hat|| / ||f|| = {100 * val[sel]["relative_error"]:.2f} % '
                     f'({sel}),\n{100 * val["baseline_lsq"]["relative_error"]:.2f} % '
                     '(least-squares Coulomb + viscous + offset, mass unknown)', fontsize=8)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('force [N] (gaps: standstill, reversals, edges)')
    ax.legend(fontsize=8, loc='upper right')
    ax.grid(alpha=0.3)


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
        reference_topic: str = 'reference', progress: Progress | None = None,
        validation_bags: Sequence[str] = ()) -> list[AxisResult]:
    """Identify every axis of ``bags`` and write ``output_dir/axis_<name>.yaml`` (+ PNG).

    Nothing is written unless every axis succeeds; an existing output file stops the
    run before any work unless ``overwrite``.

    Parameters
    ----------
    masses : mapping or callable
        Nominal mass [kg] per axis name (or a function of the name returning it or
        None); an axis without one has its mass estimated (inverse dynamic model).
    validation_bags : sequence of str
        Held-out bags: not fitted; the inverse models' force errors on them are written
        in ``<axis>.fit.validation`` (a bag may also be a training bag: then the figures
        are the training ones).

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
    held: dict[str, list[AxisSeries]] = {}
    t0 = time.monotonic()
    for bag in bags:
        if progress:
            progress(f'reading {bag}')
        for name, s in read_bag(bag, axes or None, joint_states_topic, reference_topic,
                                progress).items():
            series.setdefault(name, []).append(s)
    for bag in validation_bags:
        if progress:
            progress(f'reading validation bag {bag}')
        for name, s in read_bag(bag, axes or None, joint_states_topic, reference_topic,
                                progress).items():
            held.setdefault(name, []).append(s)
    names = list(axes) if axes else list(series)
    mass: dict[str, float | None] = {}
    for n in names:
        if n not in series:
            raise IdentificationError(f'axis {n}: not in the joint_states of '
                                      f'{", ".join(map(str, bags))} (found {", ".join(series)})')
        if validation_bags and n not in held:
            raise IdentificationError(f'axis {n}: not in the joint_states of the validation '
                                      f'bags {", ".join(map(str, validation_bags))} (found '
                                      f'{", ".join(held) or "none"})')
        mass[n] = masses(n) if callable(masses) else masses.get(n)
        if mass[n] is not None and not (math.isfinite(mass[n]) and mass[n] > 0):
            raise ConfigError(f'{n}.mass', 'must be > 0 kg', mass[n])
        if mass[n] is None and progress:
            progress(f'axis {n}: no mass given, it is estimated (inverse dynamic model)')
    if not overwrite:
        _refuse_existing(output_paths(output_dir, names, plot))
    if progress:
        progress(f'read {sum(s.t.size for v in series.values() for s in v)} samples of '
                 f'{len(names)} axes in {time.monotonic() - t0:.1f} s')
    results = [identify_axis(n, series[n], mass[n], opts, progress, held.get(n, ()))
               for n in names]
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
            held = ', '.join(f'{m} {f[f"rms_heldout_{m}"]:.4f} N' for m in
                             ('conventional', 'gaussian') if f'rms_heldout_{m}' in f)
            progress(f'axis {r.params.name}: model {r.params.friction.model} '
                     f'(held-out RMS {held or "not computed"}; n = {f["n_positive"]}/'
                     f'{f["n_negative"]}; mass {r.params.mass:.4g} kg {f["mass_source"].split(":")[0]}, '
                     f'force_offset {r.params.offset:.4f} N) -> '
                     f'{output_dir / ("axis_" + r.params.name + ".yaml")}')
    return results


__all__ = ['AxisResult', 'AxisSeries', 'IdentificationError', 'Options', 'identify_axis',
           'plot_axis', 'read_bag', 'run']
