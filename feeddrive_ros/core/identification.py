"""Friction identification, Sec. 3.3-3.4: eq. (7), filtering, fits of eq. (1) and eq. (2).

* Friction estimate, eq. (7): ``d = f - m r''`` from the applied force and the reference
  acceleration (assuming r' ~ x', r'' ~ x''), or, without a reference, from the
  zero-phase filtered second derivative of the measured position.
* Zero-phase low-pass filter (Butterworth, forward-backward), which the paper only calls
  "a lower frequency filter".
* Conventional model, eq. (1), per direction from constant-velocity plateaus (Sec. 3.3):
  linear least squares for a0 (= a1) and a2.
* Proposed model, eq. (2), per direction by Nelder-Mead (Sec. 3.4), started from the
  linear part and the peaks of the residual; widths are fitted in log space so they stay
  positive.

Units: s, m, m/s, m/s^2, N, kg. Arrays are 1-D (one axis at a time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from .friction import ConventionalParams, FrictionMap, GaussianBranch


def lowpass(x, sample_period: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``x`` (1-D) sampled every ``sample_period`` s."""
    nyquist = 0.5 / sample_period
    if not 0 < cutoff_hz < nyquist:
        raise ValueError(f'cutoff {cutoff_hz} Hz must lie in (0, {nyquist}) Hz')
    b, a = signal.butter(order, cutoff_hz / nyquist)
    return signal.filtfilt(b, a, np.asarray(x, dtype=float))


def friction_estimate(force, mass: float, r_dd=None, position=None, sample_period=None,
                      cutoff_hz: float | None = None) -> np.ndarray:
    """Eq. (7): ``d = f - m r''`` [N] per sample.

    Parameters
    ----------
    force : array_like, shape (N,)
        Applied force f [N].
    mass : float
        Nominal mass m [kg].
    r_dd : array_like, shape (N,), optional
        Reference acceleration [m/s^2]; when absent, the measured ``position`` is
        low-pass filtered (``cutoff_hz``) and differentiated twice.
    """
    force = np.asarray(force, dtype=float)
    if r_dd is None:
        if position is None or sample_period is None or cutoff_hz is None:
            raise ValueError('without r_dd, position, sample_period and cutoff_hz are needed')
        smooth = lowpass(position, sample_period, cutoff_hz)
        r_dd = np.gradient(np.gradient(smooth, sample_period), sample_period)
    return force - mass * np.asarray(r_dd, dtype=float)          # eq. (7)


@dataclass(frozen=True)
class Plateau:
    """A constant-velocity stretch of the reference: its velocity and mean friction."""

    start: int
    stop: int
    velocity: float
    friction: float


def plateaus(v_ref, d, sample_period: float, settle: float = 1.0,
             min_length: float = 0.5) -> list[Plateau]:
    """Constant-velocity plateaus (exactly zero reference acceleration) of a sweep.

    The first ``settle`` seconds of each plateau are left out (the observer and the
    drive settle), and plateaus shorter than ``min_length`` after that are dropped.
    """
    v_ref = np.asarray(v_ref, dtype=float)
    d = np.asarray(d, dtype=float)
    const = np.concatenate([[False], np.diff(v_ref) == 0]) & (v_ref != 0)
    out = []
    k, n = 0, v_ref.size
    skip = int(round(settle / sample_period))
    need = int(round(min_length / sample_period))
    while k < n:
        if not const[k]:
            k += 1
            continue
        j = k
        while j < n and const[j] and v_ref[j] == v_ref[k]:
            j += 1
        a = k + skip
        if j - a >= need:
            out.append(Plateau(a, j, float(v_ref[k]), float(np.mean(d[a:j]))))
        k = j
    return out


def fit_conventional(v, friction) -> ConventionalParams:
    """Eq. (1) without a Stribeck term (as Sec. 3.3 found): least squares of
    ``F = a0 sgn(v) + a2 v`` over both directions; a1 = a0."""
    v = np.asarray(v, dtype=float)
    f = np.asarray(friction, dtype=float)
    A = np.stack([np.sign(v), v], axis=1)
    (a0, a2), *_ = np.linalg.lstsq(A, f, rcond=None)
    return ConventionalParams(coulomb=float(max(a0, 0.0)), static=float(max(a0, 0.0)),
                              viscous=float(max(a2, 0.0)))


def _branch_force(v, eta0, eta1, a, b, c):
    return FrictionMap._branch(v, eta0, eta1, a, b, c)       # eq. (2), the one implementation


def fit_gaussian_branch(v, friction, n: int, positive: bool,
                        max_iter: int = 20000) -> GaussianBranch:
    """Eq. (2) on one direction by Nelder-Mead, started from the detected peaks.

    Parameters
    ----------
    v, friction : array_like, shape (N,)
        Velocities [m/s] (all of one sign) and friction estimates [N].
    n : int
        Number of Gaussian terms.
    positive : bool
        Branch (sets the sign conventions of the result).
    """
    v = np.asarray(v, dtype=float)
    f = np.asarray(friction, dtype=float)
    order = np.argsort(v)
    v, f = v[order], f[order]
    sgn = 1.0 if positive else -1.0
    # linear start: the upper half of |v| is mostly Coulomb + viscous
    lin = np.polyfit(v, f, 1)
    eta1, eta0 = float(max(lin[0], 0.0)), float(lin[1])
    resid = f - (eta0 + eta1 * v)
    span = float(np.ptp(v)) or 1e-3
    peaks, props = signal.find_peaks(sgn * resid, prominence=0.0)
    if peaks.size:
        best = peaks[np.argsort(props['prominences'])[::-1][:n]]
    else:
        best = np.array([], dtype=int)
    b0 = list(v[best])
    a0 = list(resid[best])
    while len(b0) < n:                         # spread the missing starts over the range
        b0.append(float(v[0] + span * (len(b0) + 1) / (n + 1)))
        a0.append(0.1 * sgn * (float(np.max(np.abs(resid))) or 1e-3))
    c0 = [span / (2.0 * n)] * n
    x0 = np.concatenate([[eta0, eta1], a0, b0, np.log(c0)])

    def unpack(x):
        return x[0], x[1], x[2:2 + n], x[2 + n:2 + 2 * n], np.exp(x[2 + 2 * n:])

    def cost(x):
        return float(np.mean((_branch_force(v, *unpack(x)) - f) ** 2))

    res = optimize.minimize(cost, x0, method='Nelder-Mead',
                            options={'maxiter': max_iter, 'maxfev': max_iter,
                                     'xatol': 1e-10, 'fatol': 1e-14, 'adaptive': True})
    eta0, eta1, a, b, c = unpack(res.x)
    # the branch's sign conventions (eq. 2 / Table 1): keep centres on their side of zero
    b = np.clip(b, 0.0, None) if positive else np.clip(b, None, 0.0)
    eta0 = max(eta0, 0.0) if positive else min(eta0, 0.0)
    return GaussianBranch(coulomb=float(eta0), viscous=float(max(eta1, 0.0)),
                          height=tuple(float(x) for x in a), center=tuple(float(x) for x in b),
                          width=tuple(float(x) for x in c))


def branch_rms(branch: GaussianBranch, v, friction) -> float:
    """RMS residual [N] of a fitted branch on data (v, friction)."""
    v = np.asarray(v, dtype=float)
    f = _branch_force(v, branch.coulomb, branch.viscous, np.array(branch.height),
                      np.array(branch.center), np.array(branch.width))
    return float(np.sqrt(np.mean((f - np.asarray(friction, dtype=float)) ** 2)))
