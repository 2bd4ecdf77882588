"""Fit the rate-loop model of each axis to a flight log, or refuse with the reasons.

Per axis (roll, pitch, yaw), on the log's uniform grid (rate f_s, period dt):

1. **Stretch.** The span where the axis is excited (the log's added u_a where it has one, else
   u): a log that chirps one axis after another gives each axis its own span; a log without such
   a span is used whole. u and omega are detrended (``scipy.signal.detrend``). The stretch is cut
   into ten equal blocks; blocks 3, 6 and 9 (30 %) are held out, the rest trains the fit.
2. **Excitation.** The band [f_5, f_95] holding 90 % of the excitation's power (Welch), the RMS
   of u in the band-pass [f_lo, f_hi] below, the rate's RMS against its white-noise floor (from
   second differences), and the coherence (``scipy.signal.coherence``) from the excitation to
   omega, its median over the band on a logarithmic frequency axis. The excitation is the log's
   added u_a (the chirp) when it drives u (coherence from u_a to u >= 0.6): in closed loop the
   gyro noise fed back through the baseline makes S_u omega / S_uu biased, the reference does not
   (H = S_r omega / S_ru); otherwise u itself (H = S_u omega / S_uu).
3. **Band.** f_lo = max(0.1 Hz, 5 / stretch length), f_hi = min(0.4 f_s, max(2 f_95, 5 Hz),
   80 Hz): the zero-phase Butterworth band-pass (``sosfiltfilt``) of the equation-error start,
   of the variance explained and of the figure.
4. **Start.** Equation error, linear least squares (``numpy.linalg.lstsq``) of the band-passed
   omega[k+1] - omega[k] on the exact integral of g over the step and the trapezoid of omega, on
   a grid of tau and T; then splits of its tau + T between lag and delay, b by linear least
   squares on the simulated rate.
5. **Fit.** Output error: ``scipy.optimize.least_squares`` over (b, a, tau, T), a <= 0, of the
   measured omega against the model simulated from u alone (:mod:`mavaug.identify.model`), on
   the training blocks, with a start value, a constant torque and a slow drift (1, t, t^2,
   t^3) taken out of the error over each 5 s segment. No filter on the error: in closed loop
   a filter (zero-phase or not) correlates the residual with the gyro noise the baseline fed back
   into u, and biases the split between lag and delay (seen on the SITL: lag +15 %, delay 0).
6. **Intervals.** 95 % intervals from the least-squares covariance with the score summed over
   1 s blocks (a block sandwich, robust to correlated residuals), Student's t on the number of
   blocks less one.
7. **Held-out.** The model simulated from the input over the whole stretch; variance explained
   (1 - var(error) / var(omega), both band-passed) on the held-out blocks.

Refusals (each adds one reason; any reason refuses the axis): the rate is below
:data:`MIN_RATE_HZ` or its Nyquist below :data:`NYQUIST_OVER_CORNER` times the fitted corner
1 / (2 pi tau); u's RMS below :data:`MIN_U_RMS` or omega's below :data:`MIN_OMEGA_SNR` times
its noise; the coherence below :data:`MIN_COHERENCE`; the held-out variance explained below
:data:`MIN_HELDOUT_VAF`; the 95 % interval on b wider than +-:data:`MAX_B_HALF_WIDTH`; b not
positive; the lag or delay on its search bound; too few samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy import optimize, signal, stats

from mavaug.identify.model import RateModel, simulate

AXES = ("roll", "pitch", "yaw")

#: below this a log cannot resolve an actuator lag: Nyquist 50 Hz, a few samples across the
#: 5-80 ms lags of multirotor motors
MIN_RATE_HZ = 100.0
#: Nyquist must be this many times the fitted actuator corner 1 / (2 pi tau)
NYQUIST_OVER_CORNER = 3.0
#: RMS of the band-passed normalised torque demand below which nothing is excited
MIN_U_RMS = 0.01
#: the band-passed rate's RMS must be this many times its noise floor in the band
MIN_OMEGA_SNR = 3.0
#: median coherence (log frequency) over the excitation band
MIN_COHERENCE = 0.6
#: variance explained on the held-out part
MIN_HELDOUT_VAF = 0.5
#: largest half-width of b's 95 % interval, as a fraction of b
MAX_B_HALF_WIDTH = 0.25
#: the stretch is cut into this many equal blocks; these (0-based) are held out (30 %)
N_BLOCKS = 10
HELD_OUT_BLOCKS = (2, 5, 8)
#: fewest samples in a stretch worth fitting
MIN_SAMPLES = 100
#: search bounds
TAU_MAX_S = 0.3
DELAY_MAX_S = 0.1
A_MIN_1_S = -50.0


@dataclass(frozen=True)
class Interval:
    """An estimate and its 95 % interval."""

    value: float
    lo: float
    hi: float

    @property
    def half_width_frac(self) -> float:
        """Half the interval's width over |value| (inf at 0)."""
        v = abs(self.value)
        return float((self.hi - self.lo) / (2.0 * v)) if v > 0 else math.inf

    def as_dict(self) -> dict:
        """The interval as plain types (``--json``).

        Returns
        -------
        dict
            ``value``, ``lo95`` and ``hi95``, in the quantity's unit.
        """
        return {"value": self.value, "lo95": self.lo, "hi95": self.hi}


@dataclass(frozen=True)
class Excitation:
    """What the log excited on one axis.

    Attributes
    ----------
    u_rms : float
        RMS of the band-passed normalised torque demand.
    band_hz : (float, float)
        f_5 and f_95 of the excitation's power, Hz.
    coherence : float
        Median coherence (log frequency axis) from the excitation to omega over ``band_hz``.
    source : str
        ``"reference"`` (the log's added u_a, a chirp) or ``"u"``.
    omega_rms_rad_s, omega_noise_rad_s : float
        The band-passed rate's RMS and its white-noise floor in the band, rad/s.
    saturated_frac : float
        Share of samples with |u| >= 0.999.
    """

    u_rms: float
    band_hz: tuple
    coherence: float
    source: str
    omega_rms_rad_s: float
    omega_noise_rad_s: float
    saturated_frac: float

    def as_dict(self) -> dict:
        """The excitation as plain types (``--json``).

        Returns
        -------
        dict
            Every attribute by name (``band_hz`` a list, Hz).
        """
        return dict(self.__dict__, band_hz=list(self.band_hz))


@dataclass
class AxisTraces:
    """What the figure draws: the stretch's band-passed rate, measured and simulated from the
    input alone, the held-out blocks (index ranges), and the measured frequency response."""

    t_s: np.ndarray
    omega_meas_rad_s: np.ndarray
    omega_model_rad_s: np.ndarray
    held_out: list
    f_hz: np.ndarray
    h_meas: np.ndarray
    coherence: np.ndarray
    has_reference: bool


@dataclass
class AxisFit:
    """One axis: the model with its intervals, or the reasons it was refused.

    ``b`` (rad/s^2 per unit normalised torque), ``a`` (1/s), ``tau_s`` and ``delay_s`` (s) are
    None when no fit could be made. ``vaf_heldout`` / ``vaf_train`` are the variance explained
    (0..1; negative when the model is worse than zero). ``fit_band_hz`` is the band-pass both
    signals were filtered with.
    """

    axis: str
    reasons: list
    b: Interval | None = None
    a: Interval | None = None
    tau_s: Interval | None = None
    delay_s: Interval | None = None
    vaf_heldout: float = math.nan
    vaf_train: float = math.nan
    excitation: Excitation | None = None
    stretch_s: tuple = (math.nan, math.nan)
    fit_band_hz: tuple = (math.nan, math.nan)
    n_samples: int = 0
    rate_hz: float = math.nan
    traces: AxisTraces | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """A model (no reason to refuse it)."""
        return not self.reasons and self.b is not None

    @property
    def model(self) -> RateModel | None:
        if self.b is None:
            return None
        return RateModel(self.b.value, self.a.value, self.tau_s.value, self.delay_s.value)

    @property
    def corner_hz(self) -> float:
        """The actuator corner 1 / (2 pi tau), Hz (inf without a lag)."""
        if self.tau_s is None or self.tau_s.value <= 0:
            return math.inf
        return 1.0 / (2.0 * math.pi * self.tau_s.value)


# -- the steps --------------------------------------------------------------------------------

def active_span(u, rate_hz: float):
    """The index range where one axis's demand is active: the span from the first to the last
    1 s window whose RMS (after a 0.3 Hz high-pass) reaches a quarter of the largest; the whole
    log unless that span is at least 5 s and under 80 % of it.

    Parameters
    ----------
    u : numpy.ndarray, shape (n,)
        One axis's normalised demand (or added u_a).
    rate_hz : float
        The grid's rate, Hz.

    Returns
    -------
    i0, i1 : int
        The span [i0, i1) (0, n for the whole log).
    """
    n = len(u)
    win = max(8, int(round(rate_hz)))
    if n < 4 * win or rate_hz < 2.0:
        return 0, n
    sos = signal.butter(2, 0.3, "highpass", fs=rate_hz, output="sos")
    x = signal.sosfiltfilt(sos, signal.detrend(u))
    ms = np.convolve(x * x, np.ones(win) / win, mode="same")
    rms = np.sqrt(np.maximum(ms, 0.0))
    on = np.flatnonzero(rms >= 0.25 * rms.max())
    if len(on) == 0:
        return 0, n
    pad = win // 2
    i0, i1 = max(0, on[0] - pad), min(n, on[-1] + pad + 1)
    if (i1 - i0) < 5.0 * rate_hz or (i1 - i0) >= 0.8 * n:
        return 0, n
    return int(i0), int(i1)


def _welch_seg(n: int, rate_hz: float) -> int:
    return int(max(16, min(n // 4, round(8.0 * rate_hz))))


def power_band(x, rate_hz: float, f_lo: float, f_top: float):
    """f_5 and f_95 of ``x``'s power between ``f_lo`` and ``f_top`` (Welch), Hz.

    Parameters
    ----------
    x : numpy.ndarray
        The signal.
    rate_hz : float
        Its sample rate, Hz.
    f_lo, f_top : float
        The range searched, Hz.

    Returns
    -------
    f5_hz, f95_hz : float
        The band, Hz; (f_lo, f_top) when the range holds no power.
    """
    f, p = signal.welch(x, fs=rate_hz, nperseg=_welch_seg(len(x), rate_hz))
    m = (f >= f_lo) & (f <= f_top)
    if m.sum() < 2 or p[m].sum() <= 0:
        return (f_lo, f_top)
    c = np.cumsum(p[m]) / p[m].sum()
    fm = f[m]
    return (float(fm[np.searchsorted(c, 0.05)]), float(fm[min(len(fm) - 1,
                                                              np.searchsorted(c, 0.95))]))


def log_median(f_hz, y, band) -> float:
    """Median of ``y(f)`` over ``band`` on a logarithmic frequency axis (NaN if empty).

    Parameters
    ----------
    f_hz : numpy.ndarray
        The frequencies, Hz, increasing.
    y : numpy.ndarray
        The values at them.
    band : (float, float)
        The band, Hz.

    Returns
    -------
    float
        The median, in y's unit.
    """
    lo, hi = band
    m = (f_hz >= lo) & (f_hz <= hi) & (f_hz > 0)
    if m.sum() < 1:
        return math.nan
    if m.sum() == 1 or hi <= lo:
        return float(np.median(y[m]))
    grid = np.geomspace(max(lo, f_hz[m][0]), min(hi, f_hz[m][-1]), 200)
    return float(np.median(np.interp(grid, f_hz[m], y[m])))


def white_noise_rms(x) -> float:
    """The white-noise standard deviation of ``x`` from its second differences
    (var(x[k+1] - 2 x[k] + x[k-1]) = 6 sigma^2 for white noise; a smooth signal adds little).

    Parameters
    ----------
    x : numpy.ndarray
        The signal.

    Returns
    -------
    float
        sigma, in x's unit (NaN for fewer than 4 samples).
    """
    if len(x) < 4:
        return math.nan
    return float(np.std(np.diff(x, 2)) / math.sqrt(6.0))


def vaf(meas, model) -> float:
    """Variance explained: 1 - var(meas - model) / var(meas).

    Parameters
    ----------
    meas, model : numpy.ndarray
        The measured and the modelled signal, same unit and length.

    Returns
    -------
    float
        The share explained (1: all; NaN for a constant ``meas``).
    """
    v = float(np.var(meas))
    return 1.0 - float(np.var(meas - model)) / v if v > 0 else math.nan


def _lag_integral(uf, dt_s: float, tau_s: float, delay_s: float):
    """g[k] and the exact integral of g over [t_k, t_k+1] for a held, delayed u (the lag and
    delay of :mod:`mavaug.identify.model`), for the equation-error regression."""
    d_float = delay_s / dt_s
    d = int(math.floor(d_float + 1e-12))
    f = d_float - d
    v = np.concatenate([np.zeros(d), uf[:len(uf) - d]]) if d else uf
    v_prev = np.concatenate([[0.0], v[:-1]])
    held = f * v_prev + (1.0 - f) * v           # the delayed input's mean over the step
    if tau_s <= 1e-6:
        return held * dt_s
    a1 = math.exp(-f * dt_s / tau_s)
    a2 = math.exp(-(1.0 - f) * dt_s / tau_s)
    # g[k+1] = a g[k] + a2 (1 - a1) v[k-1] + (1 - a2) v[k]
    drive = a2 * (1.0 - a1) * v_prev + (1.0 - a2) * v
    g_next = signal.lfilter([1.0], [1.0, -a1 * a2], drive)
    g = np.concatenate([[0.0], g_next[:-1]])
    return tau_s * (g - g_next) + dt_s * held


def _dot(x, y) -> float:
    # einsum, not BLAS: a threaded BLAS dot can stall for milliseconds on a busy machine
    return float(np.einsum("i,i->", x, y))


def equation_error(runs, dt_s: float):
    """The grid search: (b, a, tau, T) minimising the one-step equation error.

    Parameters
    ----------
    runs : list of (numpy.ndarray, numpy.ndarray)
        Contiguous pieces (band-passed u, band-passed omega) of the training data.
    dt_s : float
        Sample period, s.

    Returns
    -------
    tuple of 4 float
        b (rad/s^2), a (1/s), tau (s) and T (s); (1, 0, 0.01, 0) when no grid point
        has a solvable regression.
    """
    ys, ws = [], []
    for _, wf in runs:
        ys.append(wf[1:] - wf[:-1])
        ws.append(0.5 * dt_s * (wf[1:] + wf[:-1]))
    y = np.concatenate(ys)
    w_int = np.concatenate(ws)
    # coarse: it only has to find tau + T; the split is searched in output error
    taus = np.concatenate([[0.0], np.geomspace(max(0.25 * dt_s, 1e-3), 0.2, 10)])
    steps = np.unique(np.round(np.geomspace(1.0, max(1.0, min(0.05 / dt_s, 30.0)), 8)))
    delays = np.concatenate([[0.0], steps * dt_s])
    dot = _dot
    ww, wy, yy = dot(w_int, w_int), dot(w_int, y), dot(y, y)
    best = None
    for tau in taus:
        for td in delays:
            gi = np.concatenate([_lag_integral(uf, dt_s, tau, td)[:-1] for uf, _ in runs])
            gg, gw, gy = dot(gi, gi), dot(gi, w_int), dot(gi, y)
            det = gg * ww - gw * gw
            if not det > 1e-300:
                continue
            b = (gy * ww - gw * wy) / det        # the 2 x 2 normal equations
            a = (gg * wy - gw * gy) / det
            ssr = yy - b * gy - a * wy
            if best is None or ssr < best[0]:
                best = (ssr, b, a, float(tau), float(td))
    if best is None:
        return 1.0, 0.0, 0.01, 0.0
    return best[1:]


#: the drift (trim, a slow disturbance, the start value) is taken out over segments this long
DRIFT_SEGMENT_S = 5.0


def _segments(blocks, rate_hz: float):
    """[i0, i1) ranges of about :data:`DRIFT_SEGMENT_S` (at least 50 samples) covering each of
    ``blocks`` (index ranges) without crossing their ends."""
    seg = max(50, int(round(DRIFT_SEGMENT_S * rate_hz)))
    out = []
    for b0, b1 in blocks:
        k = max(1, (b1 - b0) // seg)
        edges = np.linspace(b0, b1, k + 1).astype(int)
        out += list(zip(edges[:-1], edges[1:]))
    return out


class Deflation:
    """Takes out of a signal, over each segment, its least-squares fit on 1, t, t^2 and t^3: what
    a start value, a constant torque (trim) and a slow drift add to the rate over a few seconds,
    and what detrending u removed. A fixed projection (the basis does not depend on the
    parameters), so the residual stays smooth in them."""

    def __init__(self, segs):
        self.segs = segs
        self.q = []
        for i0, i1 in segs:
            x = np.linspace(-1.0, 1.0, i1 - i0)
            q, _ = np.linalg.qr(np.column_stack([np.ones_like(x), x, x * x, x ** 3]))
            self.q.append(q)

    def __call__(self, e):
        """``e`` on the segments (concatenated), less its fit on each."""
        out = []
        for (i0, i1), q in zip(self.segs, self.q):
            x = e[i0:i1]
            out.append(x - q @ (q.T @ x))
        return np.concatenate(out)


def _jacobian(resid, p, r0, lo, hi):
    """Forward differences of the residuals at ``p``, each step taken into the bounds (the
    solver's own Jacobian has zero columns for parameters on a bound)."""
    scale = np.array([max(abs(p[0]), 1e-3), max(abs(p[1]), 1e-2), max(p[2], 1e-3),
                      max(p[3], 1e-3)])
    jac = np.empty((len(r0), len(p)))
    for i in range(len(p)):
        h = 1e-4 * scale[i]
        q = np.array(p, float)
        if q[i] + h > hi[i]:
            h = -h
        q[i] += h
        jac[:, i] = (resid(q) - r0) / h
    return jac


def _block_covariance(jac, res, block: int):
    """The least-squares covariance with the score summed over blocks of ``block`` samples
    (robust to residuals correlated within a block); returns (cov, number of blocks).

    A parameter the data do not determine (a direction of J^T J with an eigenvalue under 1e-10
    of the largest, after scaling each column to unit norm) gets an infinite variance rather
    than the zero a pseudo-inverse would give it."""
    n, p = jac.shape
    norms = np.linalg.norm(jac, axis=0)
    norms[norms == 0] = 1.0
    js = jac / norms
    w, v = np.linalg.eigh(js.T @ js)
    keep = w > 1e-10 * max(w.max(), 1e-300)
    inv_s = (v[:, keep] / w[keep]) @ v[:, keep].T
    k = max(2, n // block)
    edges = np.linspace(0, n, k + 1).astype(int)
    meat = np.zeros((p, p))
    for i0, i1 in zip(edges[:-1], edges[1:]):
        sc = js[i0:i1].T @ res[i0:i1]
        meat += np.outer(sc, sc)
    sandwich = (inv_s @ meat @ inv_s) * (k / max(1, k - p))
    # the plain s^2 (J^T J)^-1 where it is the larger: a sandwich over a few dozen blocks is
    # itself noisy, and can come out narrower than white residuals allow
    plain = inv_s * float(res @ res) / max(1, n - p)
    scale = np.sqrt(np.maximum(np.diag(plain), 1e-300) / np.maximum(np.diag(sandwich), 1e-300))
    scale = np.maximum(scale, 1.0)
    cov = sandwich * np.outer(scale, scale) / np.outer(norms, norms)
    lost = np.any(np.abs(v[:, ~keep]) ** 2 > 1e-3, axis=1) if (~keep).any() else np.zeros(p, bool)
    cov[lost, :] = np.inf
    cov[:, lost] = np.inf
    return cov, k


def blocks_of(n: int):
    """The training and held-out index ranges: ``n`` cut into :data:`N_BLOCKS` equal blocks,
    :data:`HELD_OUT_BLOCKS` held out, neighbouring training blocks joined.

    Parameters
    ----------
    n : int
        Samples in the stretch.

    Returns
    -------
    train, held : list of (int, int)
        [i0, i1) index ranges.
    """
    edges = np.linspace(0, n, N_BLOCKS + 1).astype(int)
    held = [(int(edges[i]), int(edges[i + 1])) for i in HELD_OUT_BLOCKS]
    train = []
    for i in range(N_BLOCKS):
        if i in HELD_OUT_BLOCKS:
            continue
        b0, b1 = int(edges[i]), int(edges[i + 1])
        if train and train[-1][1] == b0:
            train[-1] = (train[-1][0], b1)
        else:
            train.append((b0, b1))
    return train, held


def _take(x, ranges):
    return np.concatenate([x[i0:i1] for i0, i1 in ranges])


class _Response(NamedTuple):
    """What :func:`_excitation` measured: the band-pass (second-order sections), u and omega
    through it, and the frequency response H (frequencies Hz, coherence, H in rad/s per unit
    u) from the excitation, the log's u_a when ``use_ref`` else u."""

    sos: np.ndarray
    uf: np.ndarray
    wf: np.ndarray
    f_hz: np.ndarray
    coherence: np.ndarray
    h_meas: np.ndarray
    use_ref: bool


def fit_axis(axis: str, u, omega, rate_hz: float, t_s=None, u_ref=None) -> AxisFit:
    """Fit one axis (module docstring): the stretch here, then :func:`_excitation` (steps 2-3),
    :func:`_start` (4), :func:`_fit` (5-6), :func:`_held_out` (7) and :func:`_verdict`.

    Parameters
    ----------
    axis : str
        ``roll``, ``pitch`` or ``yaw`` (for the messages).
    u : array_like, shape (n,)
        Normalised torque demand on the uniform grid.
    omega : array_like, shape (n,)
        The axis's body rate, rad/s.
    rate_hz : float
        The grid's rate, Hz.
    t_s : array_like, optional
        Sample times, s (default k / rate_hz).
    u_ref : array_like, optional
        An added excitation (normalised): the instrument for the frequency response, and what
        marks the excited stretch.

    Returns
    -------
    AxisFit
    """
    u = np.asarray(u, float)
    omega = np.asarray(omega, float)
    t_s = np.arange(len(u)) / rate_hz if t_s is None else np.asarray(t_s, float)
    ref = None if u_ref is None else np.asarray(u_ref, float)
    if ref is not None and not np.std(ref) > 1e-4:
        ref = None
    reasons = []
    fit = AxisFit(axis=axis, reasons=reasons, rate_hz=float(rate_hz))
    if rate_hz < MIN_RATE_HZ:
        reasons.append(f"sample rate {rate_hz:.3g} Hz is below {MIN_RATE_HZ:g} Hz (Nyquist "
                       f"{rate_hz / 2:.3g} Hz): too low to resolve the actuator lag "
                       f"(multirotor motors have corners of 2-30 Hz)")
    i0, i1 = active_span(ref if ref is not None else u, rate_hz)
    u, omega, t_s = u[i0:i1], omega[i0:i1], t_s[i0:i1]
    ref = None if ref is None else ref[i0:i1]
    n = len(u)
    fit.n_samples = n
    if n:
        fit.stretch_s = (float(t_s[0]), float(t_s[-1]))
    if n < MIN_SAMPLES:
        reasons.append(f"only {n} samples in the stretch (at least {MIN_SAMPLES} needed)")
        return fit
    dt = 1.0 / rate_hz
    saturated = float(np.mean(np.abs(u) >= 0.999))
    u = signal.detrend(u)
    omega = signal.detrend(omega)
    train, held = blocks_of(n)
    r = _excitation(fit, u, omega, ref, rate_hz, saturated)
    deflate = Deflation(_segments(train, rate_hz))
    x0 = _start(u, omega, r, train, dt, deflate)
    _fit(fit, u, omega, x0, deflate, rate_hz)
    _held_out(fit, u, r, t_s, train, held, dt)
    _verdict(fit, rate_hz)
    return fit


def _excitation(fit: AxisFit, u, omega, ref, rate_hz: float, saturated: float) -> _Response:
    """Steps 2-3 of the module docstring on the detrended stretch (u normalised, omega rad/s,
    ref the log's u_a or None; ``saturated`` the fraction of u at its limit): sets
    ``fit.fit_band_hz`` and ``fit.excitation``, adds the excitation's reasons."""
    reasons = fit.reasons
    n = len(u)
    dt = 1.0 / rate_hz
    f_lo = max(0.1, 5.0 / (n * dt))
    f_top = 0.45 * rate_hz
    nper = _welch_seg(n, rate_hz)
    use_ref = False
    if ref is not None:
        ref = signal.detrend(ref)
        f, c_ru = signal.coherence(ref, u, fs=rate_hz, nperseg=nper)
        use_ref = log_median(f, c_ru, power_band(ref, rate_hz, f_lo, f_top)) >= MIN_COHERENCE
    exc = ref if use_ref else u
    band = power_band(exc, rate_hz, f_lo, f_top)
    f_hi = min(0.4 * rate_hz, max(2.0 * band[1], 5.0), 80.0)
    if f_hi <= 1.5 * f_lo:
        f_lo = f_hi / 3.0
    fit.fit_band_hz = (float(f_lo), float(f_hi))
    sos = signal.butter(2, [f_lo, f_hi], "bandpass", fs=rate_hz, output="sos")
    uf = signal.sosfiltfilt(sos, u)
    wf = signal.sosfiltfilt(sos, omega)
    f_c, coh = signal.coherence(exc, omega, fs=rate_hz, nperseg=nper)
    _, s_xy = signal.csd(exc, omega, fs=rate_hz, nperseg=nper)
    _, s_xu = (signal.csd(exc, u, fs=rate_hz, nperseg=nper) if use_ref
               else signal.welch(u, fs=rate_hz, nperseg=nper))
    with np.errstate(divide="ignore", invalid="ignore"):
        h_meas = s_xy / s_xu
    coh_med = log_median(f_c, coh, band)
    noise_band = white_noise_rms(omega) * math.sqrt(max(0.0, 2.0 * (f_hi - f_lo) / rate_hz))
    ex = Excitation(u_rms=float(np.std(uf)), band_hz=(float(band[0]), float(band[1])),
                    coherence=float(coh_med), source="reference" if use_ref else "u",
                    omega_rms_rad_s=float(np.std(wf)), omega_noise_rad_s=float(noise_band),
                    saturated_frac=saturated)
    fit.excitation = ex
    if ex.u_rms < MIN_U_RMS:
        reasons.append(f"torque demand too small: RMS {ex.u_rms:.3g} of the torque limit in "
                       f"{f_lo:.2g}-{f_hi:.3g} Hz, below {MIN_U_RMS:g}")
    if not ex.omega_rms_rad_s >= MIN_OMEGA_SNR * noise_band:
        reasons.append(f"rate response at the noise floor: RMS {ex.omega_rms_rad_s:.3g} rad/s "
                       f"against noise {noise_band:.3g} rad/s in {f_lo:.2g}-{f_hi:.3g} Hz "
                       f"(under {MIN_OMEGA_SNR:g} times)")
    if not coh_med >= MIN_COHERENCE:
        what = "the added excitation (u_a)" if use_ref else "the torque demand"
        reasons.append(f"coherence from {what} to the rate {coh_med:.2f} (median over "
                       f"{band[0]:.2g}-{band[1]:.3g} Hz), below {MIN_COHERENCE:g}")
    return _Response(sos, uf, wf, f_c, coh, h_meas, use_ref)


def _start(u, omega, r: _Response, train, dt: float, deflate: Deflation) -> list[float]:
    """Step 4 of the module docstring: equation error on the band-passed training blocks, then
    the splits of its tau + T (s) between lag and delay, b by linear least squares on the
    simulated rate; the best start (b, a 1/s, tau s, T s)."""
    uf, wf = r.uf, r.wf
    b0, a0, tau0, td0 = equation_error([(uf[b0_:b1_], wf[b0_:b1_]) for b0_, b1_ in train], dt)
    lag_sum = min(max(tau0 + td0, 2.0 * dt), 0.5 * (TAU_MAX_S + DELAY_MAX_S))
    a_start = min(-1e-3, max(A_MIN_1_S, a0))
    w_d = deflate(omega)
    best = None
    for scale in (0.7, 1.0, 1.4):
        for share in (0.0, 0.25, 0.5, 0.75, 1.0):
            tau_i = min(TAU_MAX_S - 1e-6, max(1e-5, share * scale * lag_sum))
            td_i = min(DELAY_MAX_S - 1e-6, max(1e-6, (1.0 - share) * scale * lag_sum))
            y1 = deflate(simulate(RateModel(1.0, a_start, tau_i, td_i), u, dt))
            yy = float(y1 @ y1)
            if not yy > 0:
                continue
            b_i = float(w_d @ y1) / yy
            ssr = float(np.sum((w_d - b_i * y1) ** 2))
            if best is None or ssr < best[0]:
                best = (ssr, [b_i, a_start, tau_i, td_i])
    return best[1] if best is not None else [b0 if b0 != 0 else 1.0, a_start, 0.01, 0.001]


def _fit(fit: AxisFit, u, omega, x0, deflate: Deflation, rate_hz: float) -> None:
    """Steps 5-6 of the module docstring from the start ``x0``, on the grid of ``rate_hz``
    (Hz): sets ``fit.b``, ``fit.a``, ``fit.tau_s`` and ``fit.delay_s`` (value, 95 % interval)."""
    dt = 1.0 / rate_hz
    lo = [-np.inf, A_MIN_1_S, 0.0, 0.0]
    hi = [np.inf, 0.0, TAU_MAX_S, DELAY_MAX_S]

    def resid(p):
        # output error on the unfiltered signals (module docstring, step 5)
        y = simulate(RateModel(p[0], p[1], p[2], p[3]), u, dt)
        return deflate(omega - y)

    sol = optimize.least_squares(resid, x0, bounds=(lo, hi), x_scale="jac", method="trf",
                                 diff_step=1e-4, max_nfev=400)
    p = sol.x
    jac = _jacobian(resid, p, sol.fun, lo, hi)
    cov, k = _block_covariance(jac, sol.fun, max(10, int(round(rate_hz))))
    tq = float(stats.t.ppf(0.975, max(1, k - 1)))
    with np.errstate(invalid="ignore"):
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    for i, name in enumerate(("b", "a", "tau_s", "delay_s")):
        lo_i, hi_i = p[i] - tq * se[i], p[i] + tq * se[i]
        if name in ("tau_s", "delay_s"):
            lo_i = max(0.0, lo_i)
        setattr(fit, name, Interval(float(p[i]), float(lo_i), float(hi_i)))


def _held_out(fit: AxisFit, u, r: _Response, t_s, train, held, dt: float) -> None:
    """Step 7 of the module docstring: the fitted model simulated from u, band-passed; sets
    the variance explained on the training and held-out blocks and ``fit.traces``."""
    w_sim = signal.sosfiltfilt(r.sos, simulate(fit.model, u, dt))
    fit.vaf_train = vaf(_take(r.wf, train), _take(w_sim, train))
    fit.vaf_heldout = vaf(_take(r.wf, held), _take(w_sim, held))
    fit.traces = AxisTraces(t_s=t_s, omega_meas_rad_s=r.wf, omega_model_rad_s=w_sim,
                            held_out=held, f_hz=r.f_hz, h_meas=r.h_meas,
                            coherence=r.coherence, has_reference=r.use_ref)


def _verdict(fit: AxisFit, rate_hz: float) -> None:
    """The refusals of the module docstring that judge the fit itself (the grid's rate
    ``rate_hz``, Hz): b's sign and interval, the held-out variance explained, Nyquist against
    the corner, a lag or delay on its bound."""
    reasons = fit.reasons
    nyq = 0.5 * rate_hz
    if not fit.b.value > 0:
        reasons.append(f"b = {fit.b.value:.3g} is not positive: the torque demand does not "
                       "accelerate the axis (wrong signals, or no control in the log)")
    elif fit.b.half_width_frac > MAX_B_HALF_WIDTH:
        reasons.append(f"b's 95 % interval is +-{100 * fit.b.half_width_frac:.0f} %, wider than "
                       f"+-{100 * MAX_B_HALF_WIDTH:.0f} %")
    if not fit.vaf_heldout >= MIN_HELDOUT_VAF:
        reasons.append(f"held-out variance explained {100 * fit.vaf_heldout:.0f} % (3 of 10 "
                       f"blocks), below {100 * MIN_HELDOUT_VAF:.0f} %")
    corner = fit.corner_hz
    if rate_hz >= MIN_RATE_HZ and math.isfinite(corner) and nyq < NYQUIST_OVER_CORNER * corner:
        reasons.append(f"Nyquist {nyq:.3g} Hz is under {NYQUIST_OVER_CORNER:g} times the fitted "
                       f"actuator corner {corner:.3g} Hz (lag {1e3 * fit.tau_s.value:.3g} ms): "
                       "the rate cannot resolve the lag")
    if fit.tau_s.value >= 0.99 * TAU_MAX_S or fit.delay_s.value >= 0.99 * DELAY_MAX_S:
        reasons.append("the lag or the delay ran to its search bound "
                       f"(tau {fit.tau_s.value:.3g} s, T {fit.delay_s.value:.3g} s)")
