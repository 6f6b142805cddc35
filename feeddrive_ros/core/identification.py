"""Friction identification, Sec. 3.3-3.4: eq. (7), filtering, fits of eq. (1) and eq. (2).

The steps, each a function here so that the identifier node, the batch campaign and the
tests run the same code:

1. :func:`estimate` -- the friction estimate of eq. (7), ``d = f - m x''``, per sample of
   one axis, with a zero-phase low-pass filter. ``x''`` is the reference acceleration
   r'' (the paper's choice, valid when x tracks r), by default corrected by the
   measured tracking error (``x'' = r'' + e''`` with ``e = x - r`` filtered and
   differentiated), or, without a reference, the filtered second derivative of the
   measured position. The applied force of a sample is the force held over the period
   that *ended* at its stamp (CONTRACT.md), so it is re-centred on the stamps first.
   Standstill (``|v| < v_min``), the edges of each contiguous stretch (filter
   start-up) and gaps are excluded explicitly.
2. :func:`bin_samples` -- per direction, the estimates are averaged in velocity bins, so
   every velocity counts once however long the experiment dwelt there, and the fits
   below cost the same for a one-minute and a one-hour bag.
3. :func:`fit_conventional` -- eq. (1) on constant-velocity plateaus (Sec. 3.3) or on
   bins, by linear least squares; the Stribeck term is kept only when it lowers the
   held-out error by :data:`STRIBECK_GAIN`.
4. :func:`fit_gaussian_branch` -- eq. (2) on one direction by Nelder-Mead (Sec. 3.4),
   started from the peaks of the residual. Eq. (2) is linear in eta0, eta1 and a_i, so
   Nelder-Mead searches the centres and log-widths with the linear parameters solved
   exactly inside the cost (variable projection), then a last Nelder-Mead pass polishes
   all parameters together as the paper does.
5. :func:`select_gaussians` -- the number of Gaussians per direction by K-fold
   cross-validation over passes (stretches of one direction): the smallest n whose
   held-out RMS is within :data:`N_TOLERANCE` (of the curve's peak) of the best.
6. The inverse dynamic model ``f = m a + c + F(v)`` (eq. (3) with a force offset c) when
   the mass is not known: :func:`estimate_mass` (fixed effects per velocity bin, with
   :func:`bristle_regressors` for LuGre friction's acceleration terms), the
   least-squares Coulomb + viscous + offset baseline :func:`fit_inverse_lsq`,
   :func:`regressor_condition` and :func:`force_error`; :func:`near_reversal`,
   :func:`auto_cutoff` and :func:`auto_bins` choose what is fitted from the data.

Units: s, m, m/s, m/s^2, N, kg. Arrays are 1-D (one axis at a time) unless stated.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal

from .friction import ConventionalParams, FrictionMap, GaussianBranch, _conventional

try:        # the compiled solver under optimize.nnls, called without its argument checks
    from scipy.optimize._slsqplib import nnls as _NNLS_KERNEL
except ImportError:         # another SciPy layout: the public function (same results)
    _NNLS_KERNEL = None


def _nnls(A: np.ndarray, b: np.ndarray):
    """``optimize.nnls(A, b)`` for a finite, C-contiguous float64 ``A`` and ``b``.

    The Gaussian search solves ~10^5 tiny problems per identification; the public
    function's input checks cost twice the solve. ``test_identification.py`` pins
    the kernel (present, and equal to the public function)."""
    if _NNLS_KERNEL is None:
        return optimize.nnls(A, b)
    x, rnorm, info = _NNLS_KERNEL(A, b, 3 * A.shape[1])
    if info == 3:
        raise RuntimeError('Maximum number of iterations reached.')
    return x, rnorm

#: acceleration sources of :func:`estimate`
ACCELERATION_SOURCES = ('reference_corrected', 'reference', 'position')
#: n is the smallest whose cross-validated RMS is within this fraction of the branch's
#: peak friction of the best n's: a further Gaussian must buy a practically visible gain
N_TOLERANCE = 0.0025
#: gaps of up to this many missing samples are bridged (linearly) for the filter
MAX_FILL = 10
#: a plateau sample has stopped when its speed along the plateau's direction is below
#: this fraction of the plateau's mean speed (or it moves backwards)
STOP_SPEED = 0.1
#: a plateau is stick-slip, not sliding, when this fraction of its samples stopped
MAX_STOPPED = 0.05
#: cost of a point outside the bounds (finite: Nelder-Mead compares costs by difference)
_OUTSIDE = 1e30
#: the Stribeck term of eq. (1) is kept when it lowers the held-out RMS by this fraction
STRIBECK_GAIN = 0.10


# --- eq. (7) ---------------------------------------------------------------------------

def lowpass(x, sample_period: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass (forward-backward) of ``x`` along axis 0.

    Parameters
    ----------
    x : array_like, shape (N, ...)
    sample_period : float
        [s].
    cutoff_hz : float
        -3 dB frequency of each pass [Hz], in (0, Nyquist).
    """
    nyquist = 0.5 / sample_period
    if not 0 < cutoff_hz < nyquist:
        raise ValueError(f'cutoff {cutoff_hz} Hz must lie in (0, {nyquist:g}) Hz '
                         f'(Nyquist of the {sample_period:g} s sampling)')
    sos = signal.butter(order, cutoff_hz / nyquist, output='sos')
    return signal.sosfiltfilt(sos, np.asarray(x, dtype=float), axis=0)


def segments(t, max_gap: float) -> list[slice]:
    """Contiguous stretches of stamps ``t`` [s] with no step above ``max_gap``."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(t) > max_gap) + 1
    edges = np.concatenate([[0], cuts, [t.size]])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def runs(t) -> list[slice]:
    """Contiguous stretches of stamps ``t`` [s] of one sample period each.

    A step above :data:`MAX_FILL` + 0.5 periods of the local period (the median step of
    the neighbours) ends a stretch, and so does a change of the sample period by more
    than 30 % (a bag holding runs recorded at different rates)."""
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return segments(t, math.inf)
    d = np.diff(t)
    # gaps first: a step far above both neighbouring steps
    near = np.minimum(np.r_[d[:1], d[:-1]], np.r_[d[1:], d[-1:]])
    gap = d > (MAX_FILL + 0.5) * near
    e = np.concatenate([[0], np.flatnonzero(gap) + 1, [t.size]])
    out = []
    for a, b in zip(e[:-1], e[1:]):
        if b - a < 8:
            out.append(slice(int(a), int(b)))
            continue
        # then changes of the period (median of 5 steps) inside a gap-free stretch
        dd = d[a:b - 1]
        pad = np.concatenate([dd[:1], dd[:1], dd, dd[-1:], dd[-1:]])
        local = np.median(np.lib.stride_tricks.sliding_window_view(pad, 5), axis=1)
        ratio = local[1:] / local[:-1]
        k = np.flatnonzero((ratio > 1.3) | (ratio < 1 / 1.3)) + 1 + a
        c = np.concatenate([[a], k, [b]])
        out += [slice(int(x), int(y)) for x, y in zip(c[:-1], c[1:]) if y > x]
    return out


@dataclass
class Estimate:
    """Output of :func:`estimate` for one axis, arrays of shape (N,).

    Attributes
    ----------
    v : ndarray
        Velocity at each stamp [m/s] (filtered).
    d : ndarray
        Friction estimate of eq. (7) [N].
    a : ndarray
        Acceleration used in eq. (7) [m/s^2].
    ref_a : ndarray or None
        Reference acceleration [m/s^2] (plateau detection), if there was a reference.
    valid : ndarray of bool
        Samples usable for fitting: inside a stretch (not its filter edges), moving
        (``|v| >= v_min``), not in a transient, finite.
    steady : ndarray of bool
        As ``valid`` but at any speed: what plateau detection may use (a slow
        constant-velocity plateau of a sweep is steady sliding, not standstill).
    f : ndarray
        The filtered applied force [N] of eq. (7), so that ``d = f - m * a_model``.
    a_model : ndarray
        The acceleration [m/s^2] that multiplies the mass in ``d`` (as filtered as
        ``f``): the regressor of the inverse dynamic model ``f = m a + c + F(v)``.
    inner : ndarray of bool
        Inside a stretch (not its filter edges) and finite, at any speed.
    """

    v: np.ndarray
    d: np.ndarray
    a: np.ndarray
    ref_a: np.ndarray | None
    valid: np.ndarray
    steady: np.ndarray
    f: np.ndarray | None = None
    a_model: np.ndarray | None = None
    inner: np.ndarray | None = None


def estimate(t, position, force, mass: float, *, ref_p=None, ref_v=None, ref_a=None,
             source: str = 'reference_corrected', cutoff_hz: float = 10.0,
             v_min: float = 2e-4, edge: float = 1.0,
             max_inertia_ratio: float = 0.5) -> Estimate:
    """Eq. (7), ``d = f - m x''``, for one axis.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample stamps [s], increasing. Gaps of up to :data:`MAX_FILL` missing samples
        are bridged by linear interpolation for the filter (the bridged points are not
        fitted); longer gaps split the data into stretches filtered separately.
    position : array_like, shape (N,)
        Measured position [m].
    force : array_like, shape (N,)
        Applied force [N], held over the period that ended at each stamp.
    mass : float
        Nominal mass m [kg].
    ref_p, ref_v, ref_a : array_like, shape (N,), optional
        Reference position, velocity, acceleration at the stamps (all three or none).
    source : str
        ``reference_corrected`` (default): ``x'' = r'' + e''``, ``v = r' + e'``;
        ``reference``: ``x'' = r''``, ``v = r'`` (eq. 7 exactly as printed);
        ``position``: derivatives of the filtered measured position.
    cutoff_hz : float
        Low-pass cut-off [Hz].
    v_min : float
        Standstill threshold [m/s]; slower samples are not used.
    edge : float
        Time [s] dropped at both ends of every stretch (filter start-up, drive start).
    max_inertia_ratio : float
        Transients: samples whose inertial force ``|m x''|`` exceeds this fraction of
        the median ``|d|`` of the moving samples are not used, nor those within
        ``2 / cutoff_hz`` s of them (the filter smears a transient over that time).
        A sweep's accelerations between plateaus go; a slow sine's stay.
    """
    if source not in ACCELERATION_SOURCES:
        raise ValueError(f'acceleration source {source!r}: must be one of '
                         f'{", ".join(ACCELERATION_SOURCES)}')
    t = np.asarray(t, dtype=float)
    x = np.asarray(position, dtype=float)
    f = np.asarray(force, dtype=float)
    have_ref = ref_a is not None
    if source != 'position' and not have_ref:
        raise ValueError(f'acceleration source {source!r} needs the reference')
    n = t.size
    v_out, a_out, d_out = np.zeros(n), np.zeros(n), np.zeros(n)
    f_out, am_out = np.zeros(n), np.zeros(n)
    valid = np.zeros(n, dtype=bool)
    if n < 2:
        return Estimate(v_out, d_out, a_out, None, valid, valid.copy(), f_out, am_out,
                        valid.copy())
    period0 = float(np.median(np.diff(t)))
    refs = [None if r is None else np.asarray(r, dtype=float) for r in (ref_p, ref_v, ref_a)]
    for seg in runs(t):
        ts = t[seg]
        # each run (one sample period) is filtered at its own rate: the cut-off holds for
        # the bag's median period, a run at another rate keeps the same fraction of its
        # Nyquist frequency (at most 25 Hz faster than that, as auto_cutoff)
        period = float(np.median(np.diff(ts))) if ts.size > 1 else period0
        fc = min(cutoff_hz * period0 / period, max(cutoff_hz, 25.0))
        # the edge dropped at both ends: as asked, but a run shorter than four edges
        # (a short constant-speed run) loses 15 % of its length at each end, never
        # less than the filter's start-up (2 cut-off periods)
        dur = float(ts[-1] - ts[0])
        edge_s = edge if dur >= 4 * edge else max(min(edge, 0.15 * dur),
                                                   min(edge, 2.0 / fc))
        min_len = max(int(np.ceil(2 * edge_s / period)) + 16, 32)
        k = int(round((ts[-1] - ts[0]) / period)) + 1
        if k < min_len:
            continue
        # short gaps (dropped samples) are bridged on a uniform grid for the filter
        grid = ts[0] + period * np.arange(k)
        on_grid = ts.size == k and np.allclose(grid, ts, rtol=0, atol=0.01 * period)

        def g(y):
            return y[seg] if on_grid else np.interp(grid, ts, y[seg])
        fs = g(f)
        # re-centre the held force on the stamps: f(t_k) ~ (f_k + f_{k+1}) / 2
        fk = np.concatenate([0.5 * (fs[:-1] + fs[1:]), fs[-1:]])
        ff = lowpass(fk, period, fc)
        if source == 'position':
            xf = lowpass(g(x), period, fc)
            v = np.gradient(xf, period)
            a = np.gradient(v, period)
            am = a
            d = ff - mass * a                                          # eq. (7)
        else:
            rp, rv, ra = (g(r) for r in refs)
            base = lowpass(fk - mass * ra, period, fc)                # eq. (7) with r''
            ra_f = lowpass(ra, period, fc)
            if source == 'reference':
                v, a, d, am = rv, ra, base, ra_f
            else:
                ef = lowpass(g(x) - rp, period, fc)
                e_d = np.gradient(ef, period)
                e_dd = np.gradient(e_d, period)
                v, a, d = rv + e_d, ra + e_dd, base - mass * e_dd    # x'' = r'' + e''
                am = ra_f + e_dd
        if not on_grid:
            v, a, d, ff, am = (np.interp(ts, grid, y) for y in (v, a, d, ff, am))
        v_out[seg], a_out[seg], d_out[seg] = v, a, d
        f_out[seg], am_out[seg] = ff, am
        valid[seg] = (ts >= ts[0] + edge_s) & (ts <= ts[-1] - edge_s)
    period = period0
    inner = valid & np.isfinite(d_out) & np.isfinite(v_out) & np.isfinite(am_out)
    valid = inner & (np.abs(v_out) >= v_min)
    steady = inner
    if valid.any() and max_inertia_ratio > 0:
        level = float(np.median(np.abs(d_out[valid])))
        fast = np.abs(mass * a_out) > max_inertia_ratio * level
        w = int(round(2.0 / (cutoff_hz * period)))
        if fast.any() and w > 0:
            fast = np.convolve(fast.astype(float), np.ones(2 * w + 1), mode='same') > 0
        valid &= ~fast
        steady = inner & ~fast
    return Estimate(v_out, d_out, a_out, np.asarray(ref_a, float) if have_ref else None,
                    valid, steady, f_out, am_out, inner)


def auto_cutoff(sample_period: float, inverse: bool = False) -> float:
    """Default low-pass cut-off [Hz] for a sampling period [s].

    Eq. (7) with a given mass: a tenth of the Nyquist frequency (10 Hz at the paper's
    200 Hz), at most 25 Hz. The inverse model (mass estimated) fits the fast samples
    near reversals too, where the filter smears the friction step over about a cut-off
    period: a quarter of the Nyquist frequency (25 Hz at 200 Hz), at most 25 Hz (beyond,
    the encoder's quantisation and the controller's reaction to it enter x'' and f)."""
    if inverse:
        return float(min(0.125 / sample_period, 25.0))
    return float(min(0.05 / sample_period, 25.0))


def auto_bins(counts, span: float, sample_period: float = 0.005) -> int:
    """Default velocity bins per direction: about 0.2 s of samples per bin on the
    sparser direction (40 samples at 200 Hz: filtered samples closer than that are not
    independent), bins no narrower than 20 um/s over the speed span [m/s], 20..150."""
    n = int(min(int(c) for c in counts) * sample_period / 0.2 + 1e-9)
    return int(np.clip(min(n, int(span / 2e-5)), 20, 150))


def near_reversal(v, t, guard: float) -> np.ndarray:
    """Samples within ``guard`` [s] of a sign change of ``v`` (filtered velocity): the
    filter smears the friction step of a reversal over about a cut-off period, and the
    bristles of the pre-sliding regime do not follow the static map there."""
    v = np.asarray(v, dtype=float)
    t = np.asarray(t, dtype=float)
    out = np.zeros(v.size, dtype=bool)
    if v.size < 2:
        return out
    k = np.flatnonzero(np.sign(v[1:]) * np.sign(v[:-1]) <= 0) + 1
    if k.size == 0:
        return out
    tk = t[k]
    i = np.searchsorted(tk, t)
    before = np.abs(t - tk[np.maximum(i - 1, 0)])
    after = np.abs(tk[np.minimum(i, tk.size - 1)] - t)
    return np.minimum(before, after) <= guard


# --- inverse dynamic model: f = m a + c + F(v) ------------------------------------------

@dataclass(frozen=True)
class MassEstimate:
    """The mass of ``f = m a + c + F(v)`` from the acceleration at equal speeds."""

    mass: float             # [kg]
    standard_error: float   # [kg], delete-one-block jackknife over time blocks
    inertial_share: float   # RMS of m a within velocity bins / RMS of the friction
    samples: int

    @property
    def relative_error(self) -> float:
        return self.standard_error / abs(self.mass) if self.mass else math.inf


def _within_bins(v, y, idx, nb):
    """``y`` minus its per-bin straight line in ``v`` (bins ``idx`` in 0..nb-1)."""
    cnt = np.bincount(idx, minlength=nb).astype(float)
    c = np.maximum(cnt, 1.0)
    mv = np.bincount(idx, weights=v, minlength=nb) / c
    my = np.bincount(idx, weights=y, minlength=nb) / c
    dv = v - mv[idx]
    dy = y - my[idx]
    svv = np.bincount(idx, weights=dv * dv, minlength=nb)
    svy = np.bincount(idx, weights=dv * dy, minlength=nb)
    slope = np.where(svv > 0, svy / np.where(svv > 0, svv, 1.0), 0.0)
    return dy - slope[idx] * dv


def estimate_mass(v, f, a, edges_pos, edges_neg, blocks: int = 20,
                  extra=None) -> MassEstimate:
    """The mass of the inverse dynamic model without assuming a friction model.

    Friction is a function of velocity alone, so within a narrow velocity bin of one
    direction (a straight line in v per bin absorbs its slope, any offset and every
    Gaussian) only the inertial force ``m a`` varies with the acceleration: ``m`` is
    the least-squares slope of the force on the acceleration after both are
    residualised per bin (fixed effects). Its standard error is the delete-one-block
    jackknife over ``blocks`` contiguous stretches of samples (the filtered samples are
    correlated over a cut-off period, so the textbook formula would flatter it).

    Parameters
    ----------
    v, f, a : array_like, shape (N,)
        Usable samples: filtered velocity [m/s], force [N], acceleration [m/s^2].
    edges_pos, edges_neg : ndarray
        Bin edges of |v| [m/s] per direction.
    extra : array_like, shape (N, k), optional
        Further regressors beside ``a`` (see :func:`bristle_regressors`): friction with
        bristles lags the static curve in proportion to the acceleration, which would
        otherwise bias ``m``.
    """
    v, f, a = (np.asarray(x, dtype=float) for x in (v, f, a))
    idx = np.full(v.size, -1)
    nb_pos = edges_pos.size - 1
    for positive, edges, base in ((True, edges_pos, 0), (False, edges_neg, nb_pos)):
        side = v > 0 if positive else v < 0
        k = np.searchsorted(edges, np.abs(v[side]), side='right') - 1
        k = np.where((k >= 0) & (k < edges.size - 1), k + base, -1)
        idx[side] = k
    keep = idx >= 0
    cols = [a] if extra is None else [a] + list(np.asarray(extra, dtype=float).T)
    v, f, idx = v[keep], f[keep], idx[keep]
    cols = [c[keep] for c in cols]
    nb = nb_pos + edges_neg.size - 1
    if v.size < 10:
        return MassEstimate(math.nan, math.inf, 0.0, int(v.size))
    X = np.column_stack([_within_bins(v, c, idx, nb) for c in cols])
    ft = _within_bins(v, f, idx, nb)
    blk = np.minimum((np.arange(v.size) * blocks) // v.size, blocks - 1)
    k = X.shape[1]
    xx = np.stack([np.bincount(blk, weights=X[:, i] * X[:, j], minlength=blocks)
                   for i in range(k) for j in range(k)], axis=1).reshape(blocks, k, k)
    xf = np.stack([np.bincount(blk, weights=X[:, i] * ft, minlength=blocks)
                   for i in range(k)], axis=1)
    XX, XF = xx.sum(axis=0), xf.sum(axis=0)
    if not np.linalg.cond(XX) < 1e12:
        return MassEstimate(math.nan, math.inf, 0.0, int(v.size))
    beta = np.linalg.solve(XX, XF)
    m = float(beta[0])
    loo = np.array([np.linalg.solve(XX - xx[b], XF - xf[b])[0] for b in range(blocks)])
    se = float(np.sqrt((blocks - 1) / blocks * np.sum((loo - loo.mean()) ** 2)))
    d = f - m * cols[0]
    share = float(np.sqrt(np.mean((m * X[:, 0]) ** 2)) / max(np.sqrt(np.mean(d * d)), 1e-300))
    return MassEstimate(m, se, share, int(v.size))


def bristle_regressors(fmap: FrictionMap, v, a) -> np.ndarray:
    """The acceleration terms of LuGre friction in steady sliding, shape (N, 2).

    Linearised about the static curve ``g(v) sgn(v) + sigma2 v`` (g without the viscous
    term), the bristle force lags by ``g / (sigma0 |v|)`` and its damping adds
    ``sigma1 z'``: ``F ~ F(v) + a g' (sigma1 - g / |v|) / sigma0``. The columns are
    ``g' a`` and ``g g' a / |v|`` (g' = dg/dv); their coefficients are sigma1/sigma0 and
    -1/sigma0. ``fmap`` is one axis of eq. (2).
    """
    v = np.asarray(v, dtype=float)
    a = np.asarray(a, dtype=float)
    g, _ = fmap.sliding(v[:, None])
    g = np.abs(g[:, 0])
    h = 1e-7
    g_d = (np.abs(fmap.sliding((v + h)[:, None])[0][:, 0])
           - np.abs(fmap.sliding((v - h)[:, None])[0][:, 0])) / (2 * h) * np.sign(v)
    return np.column_stack([g_d * a, g * g_d * a / np.maximum(np.abs(v), 1e-9)])


def gaussian_slope(branch: GaussianBranch, v) -> np.ndarray:
    """d/dv of the Gaussian terms of one branch of eq. (2) [N s/m] (no eta0, no eta1)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape)
    for a_i, b_i, c_i in zip(branch.height, branch.center, branch.width):
        u = (v - b_i) / c_i
        out += a_i * (-2.0 * u / c_i) * np.exp(-u * u)
    return out


@dataclass(frozen=True)
class InverseLSQ:
    """Coulomb + viscous + offset inverse model ``f = m a + c + Fc sgn(v) + Fv v``."""

    mass: float
    offset: float
    coulomb: float
    viscous: float
    condition_number: float    # of the column-normalised regressor [a, 1, sgn v, v]

    def predict(self, a, v) -> np.ndarray:
        return (self.mass * np.asarray(a) + self.offset + self.coulomb * np.sign(v)
                + self.viscous * np.asarray(v))


def regressor_condition(a, v) -> float:
    """Condition number of the column-normalised regressor ``[a, 1, sgn v, v]`` of the
    inverse model: large when the excitation cannot tell the columns apart (no
    acceleration at equal speeds, one direction only, one speed)."""
    W = np.column_stack([np.asarray(a, float), np.ones(np.size(v)), np.sign(v),
                         np.asarray(v, float)])
    norm = np.sqrt(np.sum(W * W, axis=0))
    if not np.all(norm > 0):
        return math.inf
    sv = np.linalg.svd(W / norm, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf


def fit_inverse_lsq(a, v, f) -> InverseLSQ:
    """The least-squares baseline: mass, offset, Coulomb and viscous together."""
    a, v, f = (np.asarray(x, dtype=float) for x in (a, v, f))
    W = np.column_stack([a, np.ones(v.size), np.sign(v), v])
    x, *_ = np.linalg.lstsq(W, f, rcond=None)
    return InverseLSQ(float(x[0]), float(x[1]), float(x[2]), float(x[3]),
                      regressor_condition(a, v))


def force_error(f, f_hat) -> tuple[float, float]:
    """(||f - f_hat|| / ||f||, RMS of f - f_hat [N])."""
    f, f_hat = np.asarray(f, dtype=float), np.asarray(f_hat, dtype=float)
    r = f - f_hat
    nf = float(np.sqrt(np.sum(f * f)))
    return (float(np.sqrt(np.sum(r * r)) / nf) if nf > 0 else math.inf,
            float(np.sqrt(np.mean(r * r))) if r.size else math.inf)


# --- passes, plateaus, bins -------------------------------------------------------------

def passes(v, valid) -> np.ndarray:
    """Pass id per sample: runs of valid samples of one sign (-1 where not valid)."""
    v = np.asarray(v, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    sgn = np.where(valid, np.sign(v), 0)
    start = valid & np.concatenate([[True], sgn[1:] != sgn[:-1]])
    ids = np.cumsum(start) - 1
    return np.where(valid, ids, -1)


@dataclass(frozen=True)
class Plateau:
    """A constant-velocity stretch: sample range, mean velocity [m/s], mean friction [N],
    the spread std(v) / |mean v|, the standard error of the mean friction [N] (batch
    means, so correlated samples do not flatter it), the samples used, their period [s]
    and the fraction of them that stopped (see :attr:`sliding`)."""

    start: int
    stop: int
    velocity: float
    friction: float
    spread: float = 0.0
    standard_error: float = 0.0
    samples: int = 0
    period: float = 0.0
    stopped: float = 0.0

    @property
    def sliding(self) -> bool:
        """Steady sliding: fewer than :data:`MAX_STOPPED` of the samples stopped (speed
        below :data:`STOP_SPEED` of the plateau's mean speed, or reversed). A
        stick-slipping axis stops in every cycle; noise on a slow plateau widens the
        spread without stopping it."""
        return self.stopped < MAX_STOPPED


def _batch_se(x, blocks: int = 10) -> float:
    """Standard error of the mean of correlated samples by batch means."""
    n = x.size
    nb = min(blocks, n // 4)
    if nb < 2:
        return float(np.std(x) / math.sqrt(max(n, 1)))
    m = np.array([np.mean(c) for c in np.array_split(x, nb)])
    return float(max(np.std(m, ddof=1) / math.sqrt(nb), np.std(x) / math.sqrt(n)))


def settle_samples(v, period: float, cutoff_hz: float | None = None) -> int:
    """Samples at the start of a plateau before the closed loop has settled, from the data.

    The velocity's settled level and noise are the median and MAD of the plateau's second
    half; the loop has settled after the last sample of the first half more than four
    noise widths (at least 1 % of the speed) away from it. At least the filter's smear
    (one cut-off period), at most a third of the plateau."""
    v = np.asarray(v, dtype=float)
    n = v.size
    if n < 6:
        return 0
    tail = v[n // 2:]
    m = float(np.median(tail))
    noise = 1.4826 * float(np.median(np.abs(tail - m)))
    off = np.flatnonzero(np.abs(v[:n // 2] - m) > max(4 * noise, 0.01 * abs(m)))
    k = int(off[-1]) + 1 if off.size else 0
    if cutoff_hz:
        k = max(k, int(math.ceil(1.0 / (cutoff_hz * period))))
    return min(k, n // 3)


def plateaus(v, d, accel, valid, sample_period: float, accel_tol: float = 1e-9,
             settle: float | None = None, min_length: float | None = None, t=None,
             cutoff_hz: float | None = None, min_samples: int = 8) -> list[Plateau]:
    """Constant-velocity plateaus (``|accel| <= accel_tol``) of a sweep, Sec. 3.3.

    ``accel`` is the reference acceleration (exactly zero on a plateau) or, without a
    reference, the filtered measured one (then a tolerance of order 1e-4 m/s^2 is
    needed). The start of each plateau is left out while the loop settles: ``settle``
    seconds, or with ``settle`` None from the data (:func:`settle_samples`). Plateaus
    shorter than ``min_length`` seconds after that (None: ``min_samples`` samples) are
    dropped; short ones are kept with their larger standard error. With the stamps
    ``t`` each plateau's sample period is its own (bags with runs at several rates), and
    ``cutoff_hz`` (for ``sample_period``) is scaled to it as :func:`estimate` does.
    """
    v = np.asarray(v, dtype=float)
    d = np.asarray(d, dtype=float)
    flat = (np.abs(np.asarray(accel, dtype=float)) <= accel_tol) & np.asarray(valid, bool)
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flat.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        period = sample_period
        if t is not None and b - a > 2:
            period = float(np.median(np.diff(np.asarray(t)[a:b])))
        if settle is None:
            # the run's own cut-off (see estimate: the same fraction of its Nyquist)
            fc = (min(cutoff_hz * sample_period / period, max(cutoff_hz, 25.0))
                  if cutoff_hz else None)
            a2 = a + settle_samples(v[a:b], period, fc)
        else:
            a2 = a + int(round(settle / period))
        need = (max(int(round(min_length / period)), 1) if min_length is not None
                else min_samples)
        if b - a2 >= need:
            vm = float(np.mean(v[a2:b]))
            stopped = (float(np.mean(np.sign(vm) * v[a2:b] < STOP_SPEED * abs(vm)))
                       if vm else 1.0)
            out.append(Plateau(int(a2), int(b), vm, float(np.mean(d[a2:b])),
                               float(np.std(v[a2:b]) / abs(vm)) if vm else math.inf,
                               _batch_se(d[a2:b]), int(b - a2), period, stopped))
    return out


@dataclass(frozen=True)
class Bins:
    """Velocity-binned friction estimates of one direction, arrays of shape (B,)."""

    v: np.ndarray       # mean velocity in the bin [m/s]
    d: np.ndarray       # mean friction estimate [N]
    count: np.ndarray   # samples in the bin

    @property
    def size(self) -> int:
        return int(self.v.size)


def bin_edges(v_lo: float, v_hi: float, n_bins: int) -> np.ndarray:
    """``n_bins`` equal bins over [v_lo, v_hi] (magnitudes, m/s)."""
    return np.linspace(v_lo, v_hi, n_bins + 1)


def bin_samples(v, d, edges, positive: bool, min_count: int = 3) -> Bins:
    """Average (v, d) of one direction in bins of ``|v|`` with ``edges`` [m/s]."""
    v = np.asarray(v, dtype=float)
    d = np.asarray(d, dtype=float)
    side = v > 0 if positive else v < 0
    speed = np.abs(v[side])
    idx = np.searchsorted(edges, speed, side='right') - 1
    inside = (idx >= 0) & (idx < edges.size - 1)
    idx = idx[inside]
    nb = edges.size - 1
    count = np.bincount(idx, minlength=nb)
    sv = np.bincount(idx, weights=v[side][inside], minlength=nb)
    sd = np.bincount(idx, weights=d[side][inside], minlength=nb)
    keep = count >= min_count
    c = count[keep]
    return Bins(sv[keep] / c, sd[keep] / c, c)


# --- eq. (1) ----------------------------------------------------------------------------

def _stribeck_design(v, v0: float, delta: float) -> np.ndarray:
    s = np.sign(v)
    cols = [s, v]
    if v0 > 0:
        cols.append(np.exp(-(np.abs(v) / v0) ** delta) * s)
    return np.stack(cols, axis=1)


def _conventional_lsq(v, f, v0: float, delta: float, offset: bool = False
                      ) -> tuple[np.ndarray, float]:
    """Eq. (1) is linear in (a0, a2, a1 - a0) for fixed (v0, delta): bounded least squares.
    With ``offset`` a last column of ones takes a force offset of either sign."""
    A = _stribeck_design(v, v0, delta)
    lo = [0.0, 0.0] + ([0.0] if v0 > 0 else [])
    if offset:
        A = np.column_stack([A, np.ones(A.shape[0])])
        lo = lo + [-np.inf]
    sol = optimize.lsq_linear(A, f, bounds=(lo, np.inf), method='bvls')
    return sol.x, float(np.mean((A @ sol.x - f) ** 2))


def fit_conventional(v, friction, stribeck: bool = False) -> ConventionalParams:
    """Eq. (1) by least squares over both directions (see :func:`fit_conventional_offset`)."""
    return fit_conventional_offset(v, friction, stribeck, offset=False)[0]


def fit_conventional_offset(v, friction, stribeck: bool = False, offset: bool = True,
                            start: tuple[float, float] | None = None
                            ) -> tuple[ConventionalParams, float]:
    """Eq. (1) by least squares over both directions.

    Parameters
    ----------
    v, friction : array_like, shape (N,)
        Plateau (or bin) velocities [m/s] and friction [N], both signs together.
    stribeck : bool
        Also fit v0 and delta (Nelder-Mead over them, a0, a1, a2 solved linearly);
        otherwise a1 = a0 and v0 = 0, as Sec. 3.3 found.
    offset : bool
        Fit a constant force c beside eq. (1), ``f = c + F(v)``: an axis whose Coulomb
        level differs between the directions (amplifier offset, cable drag) is then
        ``c`` plus a symmetric eq. (1) (``<axis>.force_offset``).
    start : (v0, delta), optional
        One Nelder-Mead search from here instead of six starts over the speed range
        (refits of nearly the same data, e.g. leave-one-out).

    Returns
    -------
    (ConventionalParams, float)
        The parameters and the offset c [N] (0 without ``offset``).
    """
    v = np.asarray(v, dtype=float)
    f = np.asarray(friction, dtype=float)
    if not stribeck:
        x, _ = _conventional_lsq(v, f, 0.0, 2.0, offset)
        return (ConventionalParams(coulomb=float(x[0]), static=float(x[0]),
                                   viscous=float(x[1])), float(x[2]) if offset else 0.0)
    speed = np.abs(v[v != 0])
    lo, hi = float(np.min(speed)), float(np.max(speed))

    def cost(x):
        v0, delta = np.exp(x[0]), x[1]
        if not (lo * 0.5 <= v0 <= hi and 0.5 <= delta <= 4.0):
            return _OUTSIDE
        return _conventional_lsq(v, f, v0, delta, offset)[1]

    best = None
    starts = ([(v0_, 2.0) for v0_ in np.geomspace(max(lo, 1e-6), hi, 6)]
              if start is None else [(min(max(start[0], 0.5 * lo), hi), start[1])])
    for v0, d0 in starts:
        res = optimize.minimize(cost, [np.log(v0), d0], method='Nelder-Mead',
                                options={'xatol': 1e-4, 'fatol': 1e-12, 'maxiter': 400})
        if best is None or res.fun < best.fun:
            best = res
    v0, delta = float(np.exp(best.x[0])), float(best.x[1])
    x, _ = _conventional_lsq(v, f, v0, delta, offset)
    a0, a2, da = x[:3]
    return (ConventionalParams(coulomb=float(a0), static=float(a0 + da), viscous=float(a2),
                               stribeck_velocity=v0, stribeck_exponent=delta),
            float(x[3]) if offset else 0.0)


def conventional_rms(p: ConventionalParams, v, friction) -> float:
    """RMS residual [N] of eq. (1) with ``p`` on (v, friction)."""
    v = np.asarray(v, dtype=float)
    fit = _conventional(v, p.coulomb, p.static, p.viscous, p.stribeck_velocity,
                        p.stribeck_exponent)
    return float(np.sqrt(np.mean((fit - np.asarray(friction, dtype=float)) ** 2)))


# --- eq. (2) ----------------------------------------------------------------------------

def _branch_force(v, eta0, eta1, a, b, c):
    return FrictionMap._branch(v, eta0, eta1, a, b, c)       # eq. (2), the one implementation


def branch_rms(branch: GaussianBranch, v, friction) -> float:
    """RMS residual [N] of a fitted branch on data (v, friction)."""
    f = _branch_eval(branch, np.asarray(v, dtype=float))
    return float(np.sqrt(np.mean((f - np.asarray(friction, dtype=float)) ** 2)))


@dataclass
class _Problem:
    """Bins of one direction with the bounds the centres and widths must keep."""

    v: np.ndarray
    f: np.ndarray
    positive: bool
    free_level: bool = False      # eta0 of either sign (a force offset is in the data)
    weight: np.ndarray | None = None    # per point (plateau means: by their uncertainty)
    spaced: bool = False          # widths >= the local spacing of the measured speeds
    b_lo: float = field(init=False)
    b_hi: float = field(init=False)
    c_lo: float = field(init=False)
    c_hi: float = field(init=False)

    def __post_init__(self) -> None:
        speed = np.abs(self.v)
        lo, hi = float(np.min(speed)), float(np.max(speed))
        span = max(hi - lo, 1e-9)
        step = span / max(self.v.size - 1, 1)
        # centres stay on their side of zero and in (a little beyond) the data
        self.b_lo, self.b_hi = 0.0, hi
        self.c_lo, self.c_hi = max(1.5 * step, 1e-3 * span), span
        self.sw = None if self.weight is None else np.sqrt(self.weight / np.mean(self.weight))
        # the design matrix's constant columns, per n (see :meth:`design`)
        self._col = np.ascontiguousarray(self.v)[:, None]
        self._designs: dict[int, np.ndarray] = {}
        self.width_at = None
        if self.spaced and speed.size >= 2:
            # sparse speeds (a sweep's plateaus): a Gaussian may not be narrower than the
            # spacing of the measured speeds where it sits, so it cannot fit the scatter
            # of one speed or sit in a gap between two
            gap = np.diff(speed)
            local = np.maximum(np.r_[gap[:1], gap], np.r_[gap, gap[-1:]])
            self.width_at = (speed.tolist(), local.tolist())
            self.c_lo = max(float(np.min(local)), 1e-3 * span)

    def sign(self) -> float:
        return 1.0 if self.positive else -1.0

    def linear(self, b, c):
        """Eq. (2)'s linear parameters for centres ``b`` (signed) and widths ``c``.

        Returns ``(coef, mse)`` with ``coef = (|eta0|, eta1, |a_1|, ...)``, all >= 0: the
        branch's sign is carried by the design matrix, so eta0 and every height take the
        branch's sign (CONTRACT.md, Table 1) and eta1 >= 0; solved by non-negative least
        squares.
        """
        A = self.design(b, c)
        if self.sw is None:
            coef, rnorm = _nnls(A, self.f)
        else:
            coef, rnorm = _nnls(A * self.sw[:, None], self.f * self.sw)
        if self.free_level:         # eta0 = p - q with p, q >= 0 (last column): either sign
            q = coef[-1]
            coef = coef[:-1]
            coef[0] -= q
        return coef, float(rnorm * rnorm) / self.f.size

    def design(self, b, c) -> np.ndarray:
        """The design matrix of eq. (2) for centres ``b`` and widths ``c``: columns
        sign, v, sign exp(-((v - b_i) / c_i)^2) and, with ``free_level``, -sign. One
        buffer per n is kept with its constant columns and refilled (the solver does
        not write to it): the caller must not keep it past the next call."""
        n = b.size
        A = self._designs.get(n)
        if A is None:
            extra = 1 if self.free_level else 0
            A = np.empty((self.v.size, 2 + n + extra))
            A[:, 0] = self.sign()
            A[:, 1] = self.v
            if extra:
                A[:, -1] = -self.sign()
            self._designs[n] = A
        g = self._col - b
        g /= c
        np.square(g, out=g)
        np.negative(g, out=g)
        np.exp(g, out=g)
        if self.positive:
            A[:, 2:2 + n] = g
        else:
            np.negative(g, out=A[:, 2:2 + n])
        return A

    def in_bounds(self, speed_b, c) -> bool:
        # on Python floats (the search calls this ~10^5 times on 1-4 values); a NaN is
        # out of bounds, as with the array reductions
        b_lo, b_hi, c_lo, c_hi = self.b_lo, self.b_hi, self.c_lo, self.c_hi
        ok = (all(b_lo <= x <= b_hi for x in speed_b.tolist())
              and all(c_lo <= x <= c_hi for x in c.tolist()))
        if ok and self.width_at is not None:
            xp, fp = self.width_at
            for b, w in zip(speed_b.tolist(), c.tolist()):
                i = bisect.bisect_right(xp, b)
                if i == 0:
                    lim = fp[0]
                elif i == len(xp):
                    lim = fp[-1]
                else:               # linear between the measured speeds, as np.interp
                    u = (b - xp[i - 1]) / (xp[i] - xp[i - 1])
                    lim = fp[i - 1] + u * (fp[i] - fp[i - 1])
                if w < lim:
                    return False
        return ok

    def projected_cost(self, x) -> float:
        """MSE for the scaled centres/log-widths ``x`` (see :meth:`unscale`)."""
        speed_b, c = self.unscale(x)
        if not self.in_bounds(speed_b, c):
            return _OUTSIDE
        return self.linear(self.sign() * speed_b, c)[1]

    def scale(self, speed_b, c) -> np.ndarray:
        """Search coordinates: centre / v_hi and log(width / v_hi), all of order 1."""
        return np.concatenate([np.asarray(speed_b) / self.b_hi,
                               np.log(np.asarray(c) / self.b_hi)])

    def unscale(self, x):
        n = x.size // 2
        return x[:n] * self.b_hi, np.exp(x[n:]) * self.b_hi


@dataclass
class _Minimum:
    x: np.ndarray
    fun: float


def _nelder_mead(fun, x0, step, max_iter: int, xatol: float = 1e-5) -> _Minimum:
    """Nelder-Mead from the simplex ``x0``, ``x0 + step_i e_i``: SciPy's
    ``optimize.minimize(method='Nelder-Mead')`` with ``maxiter = maxfev = max_iter``,
    ``fatol = 1e-12`` and ``adaptive`` above 4 dimensions, step for step the same
    arithmetic (so the same result, bit for bit), without its per-call wrapping (the
    searches here make ~10^5 calls of a ~20 us cost). ``fun`` must not modify its
    argument. ``test_identification.py`` compares the two."""
    x0 = np.asarray(x0, dtype=float)
    step = np.broadcast_to(np.asarray(step, dtype=float), x0.shape)
    sim = np.vstack([x0] + [x0 + np.eye(x0.size)[i] * step[i] for i in range(x0.size)])
    N = sim.shape[1]
    if x0.size > 4:
        dim = float(N)
        rho, chi, psi, sigma = 1, 1 + 2 / dim, 0.75 - 1 / (2 * dim), 1 - 1 / dim
    else:
        rho, chi, psi, sigma = 1, 2, 0.5, 0.5
    maxfun = max_iter
    calls = 0
    fsim = np.full((N + 1,), np.inf, dtype=float)
    for k in range(min(N + 1, maxfun)):
        fsim[k] = fun(sim[k])
        calls += 1
    ind = fsim.argsort()
    sim, fsim = sim[ind], fsim[ind]
    ind = fsim.argsort()
    sim, fsim = sim[ind], fsim[ind]
    iterations = 1
    while calls < maxfun and iterations < max_iter:
        if (np.abs(sim[1:] - sim[0]).max() <= xatol
                and np.abs(fsim[0] - fsim[1:]).max() <= 1e-12):
            break
        xbar = np.add.reduce(sim[:-1], 0) / N
        xr = (1 + rho) * xbar - rho * sim[-1]
        fxr = fun(xr)
        calls += 1
        doshrink = 0
        if fxr < fsim[0]:
            if calls >= maxfun:             # SciPy stops before the next call
                ind = fsim.argsort()
                sim, fsim = sim[ind], fsim[ind]
                break
            xe = (1 + rho * chi) * xbar - rho * chi * sim[-1]
            fxe = fun(xe)
            calls += 1
            if fxe < fxr:
                sim[-1] = xe
                fsim[-1] = fxe
            else:
                sim[-1] = xr
                fsim[-1] = fxr
        else:
            if fxr < fsim[-2]:
                sim[-1] = xr
                fsim[-1] = fxr
            else:
                if calls >= maxfun:
                    ind = fsim.argsort()
                    sim, fsim = sim[ind], fsim[ind]
                    break
                if fxr < fsim[-1]:
                    xc = (1 + psi * rho) * xbar - psi * rho * sim[-1]
                    fxc = fun(xc)
                    calls += 1
                    if fxc <= fxr:
                        sim[-1] = xc
                        fsim[-1] = fxc
                    else:
                        doshrink = 1
                else:
                    xcc = (1 - psi) * xbar + psi * sim[-1]
                    fxcc = fun(xcc)
                    calls += 1
                    if fxcc < fsim[-1]:
                        sim[-1] = xcc
                        fsim[-1] = fxcc
                    else:
                        doshrink = 1
                if doshrink:
                    for j in range(1, N + 1):
                        if calls >= maxfun:
                            # SciPy: the points moved so far keep their old values
                            sim[j] = sim[0] + sigma * (sim[j] - sim[0])
                            break
                        sim[j] = sim[0] + sigma * (sim[j] - sim[0])
                        fsim[j] = fun(sim[j])
                        calls += 1
                    else:
                        iterations += 1
                        ind = fsim.argsort()
                        sim, fsim = sim[ind], fsim[ind]
                        continue
                    ind = fsim.argsort()
                    sim, fsim = sim[ind], fsim[ind]
                    break
        iterations += 1
        ind = fsim.argsort()
        sim, fsim = sim[ind], fsim[ind]
    return _Minimum(sim[0], float(fsim.min()))


def _to_branch(p: _Problem, speed_b, c) -> tuple[GaussianBranch, float]:
    order = np.argsort(speed_b)
    speed_b, c = np.asarray(speed_b)[order], np.asarray(c)[order]
    coef, mse = p.linear(p.sign() * speed_b, c)
    return GaussianBranch(coulomb=float(p.sign() * coef[0]), viscous=float(coef[1]),
                          height=tuple(float(p.sign() * a) for a in coef[2:]),
                          center=tuple(float(p.sign() * s) for s in speed_b),
                          width=tuple(float(w) for w in c)), mse


def _polish(p: _Problem, br: GaussianBranch, mse: float, max_iter: int
            ) -> tuple[GaussianBranch, float]:
    """All parameters together by Nelder-Mead (Sec. 3.4), kept only if it helps."""
    n = br.n
    if n == 0:
        return br, mse
    sgn = p.sign()
    lin0 = np.r_[br.coulomb, br.viscous, br.height]
    lin_step = np.abs(lin0) * 0.01 + 1e-4
    x0 = np.concatenate([lin0 / lin_step, p.scale(np.abs(br.center), br.width)])

    def unpack(x):
        lin = x[:2 + n] * lin_step
        speed_b, c = p.unscale(x[2 + n:])
        return lin, speed_b, c

    def cost(x):
        lin, speed_b, c = unpack(x)
        if (not p.in_bounds(speed_b, c) or (sgn * lin[0] < 0 and not p.free_level) or lin[1] < 0
                or np.any(sgn * lin[2:] < 0)):
            return _OUTSIDE
        r = _branch_force(p.v, lin[0], lin[1], lin[2:], sgn * speed_b, c) - p.f
        if p.sw is not None:
            r = r * p.sw
        return float(r @ r) / r.size

    res = _nelder_mead(cost, x0, np.r_[np.ones(2 + n), np.full(2 * n, 0.01)], max_iter)
    if not res.fun < mse:
        return br, mse
    lin, speed_b, c = unpack(res.x)
    order = np.argsort(speed_b)
    return GaussianBranch(coulomb=float(lin[0]), viscous=float(lin[1]),
                          height=tuple(float(h) for h in lin[2:][order]),
                          center=tuple(float(sgn * s) for s in speed_b[order]),
                          width=tuple(float(w) for w in c[order])), float(res.fun)


def _residual_peaks(resid, k: int) -> list[int]:
    """Indices of the ``k`` most prominent peaks of the smoothed residual (either sign)."""
    if resid.size < 3:
        return []
    w = max(int(resid.size // 40), 1)
    smooth = np.convolve(resid, np.ones(2 * w + 1) / (2 * w + 1), mode='same')
    out = []
    for s in (1.0, -1.0):
        pk, props = signal.find_peaks(s * smooth, prominence=0.0)
        out += [(props['prominences'][i], int(pk[i])) for i in range(pk.size)]
    out.sort(reverse=True)
    return [i for _, i in out[:k]]


def _branch_eval(br: GaussianBranch, v) -> np.ndarray:
    return _branch_force(v, br.coulomb, br.viscous, np.array(br.height),
                         np.array(br.center), np.array(br.width))


def fit_gaussian_sequence(v, friction, positive: bool, n_max: int, starts: int = 3,
                          max_iter: int = 2000, polish: bool = True,
                          warm: list[GaussianBranch] | None = None,
                          free_level: bool = False, weight=None, spaced: bool = False
                          ) -> list[tuple[GaussianBranch, float]]:
    """Eq. (2) fits with n = 0, 1, ..., n_max Gaussians on one direction.

    Each n is searched by Nelder-Mead over the centres and log-widths (the linear
    parameters solved exactly inside the cost), from these starts, best kept:

    * the n-1 solution plus a new term at each of the ``starts`` most prominent peaks
      of its residual (Sec. 3.4 starts from the peaks of the data);
    * n of the n + 2 most prominent peaks of the residual of the straight line (n = 0),
      up to ``2 * starts`` such choices.

    With ``polish`` the best start is refined over all parameters together by
    Nelder-Mead, as the paper does. With ``warm`` (branches per n from a previous fit,
    e.g. on all data before cross-validating on part of it) each n instead starts
    only from ``warm[n]``.

    Parameters
    ----------
    v, friction : array_like, shape (B,)
        Velocities [m/s] of one sign and friction [N] (usually bins).

    Returns
    -------
    list of (GaussianBranch, float)
        Per n, the branch and its mean squared residual [N^2] on the data; shorter
        than n_max + 1 when the data has too few points for more parameters.
    """
    v = np.asarray(v, dtype=float)
    f = np.asarray(friction, dtype=float)
    order = np.argsort(np.abs(v))
    p = _Problem(v[order], f[order], positive, free_level,
                 None if weight is None else np.asarray(weight, dtype=float)[order], spaced)
    speed = np.abs(p.v)
    out = [_to_branch(p, np.zeros(0), np.zeros(0))]
    line_resid = p.f - _branch_eval(out[0][0], p.v)
    line_peaks = _residual_peaks(line_resid, n_max + 2)
    width0 = (speed[-1] - speed[0]) / 8
    for n in range(1, n_max + 1):
        if p.v.size < 2 + 3 * n + 1:           # fewer bins than parameters: stop
            break
        x0s = []
        if warm is not None:
            if n < len(warm) and warm[n].n == n:
                x0s.append(p.scale(np.abs(warm[n].center), warm[n].width))
        else:
            prev = out[-1][0]
            pb, pc = np.abs(np.array(prev.center)), np.array(prev.width)
            cands = _residual_peaks(p.f - _branch_eval(prev, p.v), starts)
            cands += [int(i) for i in np.linspace(0, p.v.size - 1, starts + 2)[1:-1]]
            for i in cands[:starts]:
                x0s.append(p.scale(np.r_[pb, speed[i]], np.r_[pc, width0]))
            for combo in itertools.islice(itertools.combinations(line_peaks[:n + 2], n),
                                            2 * starts):
                x0s.append(p.scale(speed[list(combo)], np.full(n, width0)))
        best = None
        tried = set()
        for x0 in x0s:
            c_lo = np.log(p.c_lo / p.b_hi) + 1e-9
            x0 = np.r_[np.clip(x0[:n], 0, 1), np.clip(x0[n:], c_lo, 0)]
            if p.width_at is not None:          # start inside the spacing bound
                sb, cw = p.unscale(x0)
                x0 = p.scale(sb, np.maximum(cw, 1.01 * np.interp(sb, *p.width_at)))
            if x0.tobytes() in tried:           # the same search again (n = 1: the line's
                continue                        # residual peaks are both kinds of start)
            tried.add(x0.tobytes())
            res = _nelder_mead(p.projected_cost, x0, np.r_[np.full(n, 0.05), np.full(n, 0.2)],
                               max_iter)
            if res.fun < _OUTSIDE and (best is None or res.fun < best.fun):
                best = res
        if best is None:
            break
        br, mse = _to_branch(p, *p.unscale(best.x))
        if polish:
            br, mse = _polish(p, br, mse, max_iter)
        out.append((br, mse))
    return out


def fit_gaussian_branch(v, friction, n: int, positive: bool,
                        max_iter: int = 2000) -> GaussianBranch:
    """Eq. (2) with exactly ``n`` Gaussians on one direction (see
    :func:`fit_gaussian_sequence`)."""
    seq = fit_gaussian_sequence(v, friction, positive, n, max_iter=max_iter)
    if len(seq) <= n:
        raise ValueError(f'{np.size(v)} points cannot fit {n} Gaussians '
                         f'({2 + 3 * n} parameters)')
    return seq[n][0]


# --- cross-validation -------------------------------------------------------------------

def folds_of(pass_ids, k: int, v=None) -> np.ndarray:
    """Fold per sample (-1 where ``pass_ids`` is -1): passes dealt round-robin.

    With the velocities ``v`` the passes of each direction are dealt separately, so
    both directions have passes in every fold (passes alternate in sign, and dealing
    them together with an even ``k`` would put each direction in half the folds).
    """
    pass_ids = np.asarray(pass_ids)
    ok = pass_ids >= 0
    uniq, first = np.unique(pass_ids[ok], return_index=True)
    rank = np.full(int(uniq.max()) + 1 if uniq.size else 0, -1)
    if v is None:
        rank[uniq] = np.arange(uniq.size) % k
    else:
        side = np.asarray(v)[ok][first] > 0
        for s in (True, False):
            rank[uniq[side == s]] = np.arange(int(np.sum(side == s))) % k
    return np.where(ok, rank[np.maximum(pass_ids, 0)] if rank.size else -1, -1)


@dataclass
class GaussianSelection:
    """Cross-validated choice of n for one direction.

    ``cv_sse[n]`` and ``cv_count[n]`` sum the squared held-out residuals [N^2] and the
    held-out bins over the folds, so directions (and models) combine exactly:
    ``cv_rms[n] = sqrt(cv_sse[n] / cv_count[n])``.
    """

    n: int
    cv_rms: list[float]           # held-out RMS [N] per n = 0..n_max (inf if not evaluated)
    cv_sse: list[float]
    cv_count: list[int]
    branch: GaussianBranch        # fit on all data with the chosen n
    fit_rms: float                # its RMS residual on all bins [N]
    sequence: list[GaussianBranch]
    bins: Bins                    # all of this direction's data, binned


def select_gaussians(v, d, fold, edges, positive: bool, n_max: int = 4,
                     n_force: int | None = None, min_count: int = 3,
                     free_level: bool = False) -> GaussianSelection:
    """Fit eq. (2) on one direction and choose n by cross-validation.

    For every fold the whole sequence n = 0..n_max is fitted on the other folds' bins
    alone (no start taken from the held-out data) and scored on the fold's bins.

    Parameters
    ----------
    v, d : array_like, shape (N,)
        Valid samples' velocities [m/s] and friction estimates [N] (both directions
        may be present; this direction's are used).
    fold : array_like of int, shape (N,)
        Fold of each sample (see :func:`folds_of`); with fewer than two folds on this
        side n cannot be cross-validated and ``n_force`` (or ``n_max``) is used.
    edges : ndarray
        Bin edges of |v| [m/s].
    n_force : int, optional
        Use this n instead of choosing (its held-out RMS is still evaluated).
    free_level : bool
        Let eta0 take either sign (the data hold a force offset still to be split off).
    """
    v, d, fold = np.asarray(v, float), np.asarray(d, float), np.asarray(fold)
    side = v > 0 if positive else v < 0
    all_bins = bin_samples(v, d, edges, positive, min_count)
    top = n_max if n_force is None else n_force
    seq = fit_gaussian_sequence(all_bins.v, all_bins.d, positive, top, free_level=free_level)
    if n_force is not None and len(seq) <= n_force:
        raise ValueError(f'{all_bins.size} velocity bins cannot fit {n_force} Gaussians')
    ks = np.unique(fold[side & (fold >= 0)])
    sse, cnt = np.zeros(top + 1), np.zeros(top + 1, dtype=int)
    if ks.size >= 2:
        for k in ks:
            train = bin_samples(v[fold != k], d[fold != k], edges, positive, min_count)
            test = bin_samples(v[fold == k], d[fold == k], edges, positive, min_count)
            if train.size == 0 or test.size == 0:
                continue
            fits = fit_gaussian_sequence(train.v, train.d, positive, len(seq) - 1,
                                         starts=2, polish=False, free_level=free_level)
            for n, (br, _) in enumerate(fits):
                r = branch_rms(br, test.v, test.d)
                sse[n] += r * r * test.size
                cnt[n] += test.size
    full = (cnt == cnt.max()) & (cnt > 0)        # n evaluated on every fold
    cv = [float(np.sqrt(sse[n] / cnt[n])) if full[n] else np.inf for n in range(top + 1)]
    cv += [np.inf] * (n_max - top)
    if n_force is not None:
        n = n_force
    elif np.isfinite(min(cv)):
        best = min(cv)
        peak = float(np.max(np.abs(all_bins.d)))
        n = next(i for i, c in enumerate(cv) if c <= best + N_TOLERANCE * peak)
        n = min(n, len(seq) - 1)
    else:
        n = len(seq) - 1
    br, mse = seq[n]
    return GaussianSelection(n, cv, [float(x) for x in sse] + [0.0] * (n_max - top),
                             [int(x) for x in cnt] + [0] * (n_max - top), br,
                             float(np.sqrt(mse)), [b for b, _ in seq], all_bins)


def plateau_weights(se) -> np.ndarray:
    """Weights of plateau means: 1 / (se^2 + median(se)^2), so a short (noisy) plateau
    counts less, and none counts more than twice the typical one."""
    se = np.asarray(se, dtype=float)
    floor = float(np.median(se)) if se.size else 0.0
    w = 1.0 / (se * se + floor * floor + 1e-300)
    return w / np.mean(w)


def envelope_excursion(branch: GaussianBranch, v, f, se, grid: int = 24) -> float:
    """How far [N] the branch leaves the envelope of neighbouring measured means.

    Between consecutive measured speeds the curve must stay within the two means'
    range widened by twice their combined standard error, by a quarter of the larger second
    difference of the means around the gap (a smooth curve's bulge between samples) and
    by :data:`N_TOLERANCE` of the peak. Returns the largest excess (<= 0: inside)."""
    v, f, se = (np.asarray(x, dtype=float) for x in (v, f, se))
    o = np.argsort(np.abs(v))
    v, f, se = v[o], f[o], se[o]
    if v.size < 2:
        return -math.inf
    d2 = np.zeros(v.size)
    d2[1:-1] = np.abs(f[:-2] - 2 * f[1:-1] + f[2:])
    peak = float(np.max(np.abs(f)))
    worst = -math.inf
    for i in range(v.size - 1):
        g = np.linspace(v[i], v[i + 1], grid)
        c = _branch_eval(branch, g)
        slack = (2 * math.hypot(se[i], se[i + 1]) + 0.25 * max(d2[i], d2[i + 1])
                 + N_TOLERANCE * peak)
        hi, lo = max(f[i], f[i + 1]) + slack, min(f[i], f[i + 1]) - slack
        worst = max(worst, float(np.max(c - hi)), float(np.max(lo - c)))
    return worst


def select_gaussians_plateaus(v, f, se, positive: bool, n_max: int = 4,
                              n_force: int | None = None, free_level: bool = False,
                              counts=None, max_held: int = 14) -> GaussianSelection:
    """Eq. (2) on the plateau means of one direction (a constant-velocity sweep), n chosen
    by leave-one-plateau-out.

    Each interior plateau (not the slowest or fastest: that would score extrapolation; at
    most ``max_held`` of them, evenly spread) is held out in turn; the sequence
    n = 0..n_max is fitted on the other means (weighted by
    :func:`plateau_weights`, widths bounded by the local spacing of *their* speeds, so a
    held-out speed leaves a gap no Gaussian can fill with a spike) and scored on the
    held-out mean. n is the smallest whose weighted held-out RMS is within
    :data:`N_TOLERANCE` of the peak of the best, among the fits on all plateaus that stay
    inside the envelope of neighbouring means (:func:`envelope_excursion`).
    """
    v, f, se = (np.asarray(x, dtype=float) for x in (v, f, se))
    o = np.argsort(np.abs(v))
    v, f, se = v[o], f[o], se[o]
    counts = np.ones(v.size, int) if counts is None else np.asarray(counts)[o]
    w = plateau_weights(se)
    top = n_max if n_force is None else n_force
    seq = fit_gaussian_sequence(v, f, positive, top, free_level=free_level, weight=w,
                                spaced=True)
    if n_force is not None and len(seq) <= n_force:
        raise ValueError(f'{v.size} constant-velocity plateaus cannot fit {n_force} '
                         'Gaussians')
    sse, cnt = np.zeros(top + 1), np.zeros(top + 1)
    held = np.arange(1, v.size - 1)
    if held.size > max_held:        # many speeds: an even spread of them is held out
        held = held[np.linspace(0, held.size - 1, max_held).round().astype(int)]
    for i in held:
        keep = np.arange(v.size) != i
        fits = fit_gaussian_sequence(v[keep], f[keep], positive, len(seq) - 1, starts=1,
                                     polish=False, free_level=free_level, weight=w[keep],
                                     spaced=True, max_iter=500)
        for n, (br, _) in enumerate(fits):
            r = float(_branch_eval(br, v[i:i + 1])[0] - f[i])
            sse[n] += w[i] * r * r
            cnt[n] += w[i]
    full = np.isclose(cnt, cnt.max()) & (cnt > 0)
    cv = [float(np.sqrt(sse[n] / cnt[n])) if full[n] else np.inf for n in range(top + 1)]
    peak = float(np.max(np.abs(f)))
    inside = [n == 0 or envelope_excursion(seq[n][0], v, f, se) <= 0
              for n in range(len(seq))]
    if n_force is not None:
        n = n_force
    else:
        ok = [c if n < len(seq) and inside[n] else np.inf for n, c in enumerate(cv)]
        if np.isfinite(min(ok)):
            best = min(ok)
            n = next(i for i, c in enumerate(ok) if c <= best + N_TOLERANCE * peak)
        else:
            n = 0
    cv += [np.inf] * (n_max - top)
    # scaled so that sqrt(sse / count) is the weighted RMS and directions combine
    scale = held.size / max(cnt.max(), 1e-300)
    br, mse = seq[n]
    return GaussianSelection(n, cv, [float(x * scale) for x in sse] + [0.0] * (n_max - top),
                             [int(held.size) if full[k] else 0 for k in range(top + 1)]
                             + [0] * (n_max - top), br, float(np.sqrt(mse)),
                             [b for b, _ in seq], Bins(v, f, counts))


# --- LuGre bristles (beyond the paper: its named future work) ----------------------------

@dataclass(frozen=True)
class BristleFit:
    """LuGre bristle parameters fitted at the reversals of one axis."""

    sigma0: float           # bristle stiffness [N/m]
    sigma1: float           # bristle damping [N s/m]
    rms: float              # position output error after the fit [m]
    windows: int            # reversals used


def reversal_windows(v, t, v_min: float, pre: float = 0.15, post: float = 0.15) -> list[int]:
    """Start indices of windows ``[k - pre, k + post]`` around velocity reversals ``k``:
    moving (``|v| >= v_min``) in opposite directions at both ends, stamps uniform to
    10 % of the period (a real recording's jitter)."""
    v = np.asarray(v, dtype=float)
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return []
    period = float(np.median(np.diff(t)))
    a, b = int(round(pre / period)), int(round(post / period))
    out = []
    cross = np.flatnonzero(np.sign(v[1:]) * np.sign(v[:-1]) < 0) + 1
    last = -10 ** 9
    for k in cross:
        if k - a < 0 or k + b + 1 >= v.size or k - a <= last + a + b:
            continue
        if not (abs(v[k - a]) >= v_min and abs(v[k + b]) >= v_min
                and np.sign(v[k - a]) != np.sign(v[k + b])):
            continue
        if np.max(np.abs(np.diff(t[k - a:k + b + 2]) - period)) > 0.1 * period:
            continue
        out.append(int(k - a))
        last = k - a
    return out


def fit_bristles(segments_, mass: float, static: FrictionMap, period: float,
                 length: float = 0.3) -> BristleFit:
    """LuGre sigma0, sigma1 around ``static`` by output error at reversals.

    Each window starts in steady sliding shortly before a reversal; the simulated plant
    model (nominal mass, ``static`` with LuGre bristles, no noise or ripple) is driven
    by the recorded applied force from the measured position and velocity, and its
    position is compared with the encoder's. A straight line per window is removed from
    the error first (it absorbs the unknown initial velocity error), so what is fitted
    is the shape of the pre-sliding transition. Nelder-Mead over log sigma0, log sigma1
    from the best point of a coarse grid.

    Parameters
    ----------
    segments_ : sequence of (x0, v0, force, position)
        Per window: start position [m] and velocity [m/s], the forces applied over the
        following periods [N], shape (L,), and the measured positions at their ends [m],
        shape (L,).
    static : FrictionMap
        One axis: the identified static curve (eq. (2)).
    """
    from .plant import PlantConfig, SimulatedPlant
    if len(segments_) < 2:
        raise ValueError(f'{len(segments_)} reversal windows; at least 2 are needed')
    n = min(len(s[2]) for s in segments_)
    x0 = np.array([s[0] for s in segments_])[:, None]
    v0 = np.array([s[1] for s in segments_])[:, None]
    force = np.stack([s[2][:n] for s in segments_], axis=1)       # (n, W)
    meas = np.stack([s[3][:n] for s in segments_], axis=1)
    w = x0.shape[0]
    A = np.column_stack([np.ones(n), np.arange(n) * period])
    proj = np.eye(n) - A @ np.linalg.pinv(A)

    def error(log_s0, log_s1) -> float:
        s0, s1 = math.exp(log_s0), math.exp(log_s1)
        if not (1e3 <= s0 <= 1e10 and 1e-2 <= s1 <= 1e7):
            return _OUTSIDE
        cfg = PlantConfig(period=period, encoder_resolution=0.0, bristle_stiffness=s0,
                          bristle_damping=s1, ripple_amplitude=0.0, force_noise_std=0.0,
                          max_force=1e9)
        pl = SimulatedPlant([mass], static, cfg, batch_shape=(w,))
        pl.x, pl.v = x0.copy(), v0.copy()
        g, _ = static.sliding(v0)
        pl.z = np.abs(g) * np.sign(v0) / s0
        sim = np.empty((n, w))
        for j in range(n):
            pl.step(force[j][:, None])
            sim[j] = pl.x[:, 0]
        e = proj @ (sim - meas)
        return float(np.sqrt(np.mean(e * e)))

    grid = [(a, b) for a in np.log([3e5, 1e6, 3e6, 1e7, 3e7]) for b in np.log([1e2, 3e3, 1e4, 3e4])]
    start = min(grid, key=lambda p: error(*p))
    res = optimize.minimize(lambda p: error(*p), np.array(start), method='Nelder-Mead',
                            options={'xatol': 1e-3, 'fatol': 1e-13, 'maxiter': 200,
                                     'initial_simplex': np.array(start) + np.array(
                                         [[0, 0], [0.5, 0], [0, 0.5]])})
    return BristleFit(float(math.exp(res.x[0])), float(math.exp(res.x[1])), float(res.fun), w)
