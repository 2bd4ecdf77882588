"""What every flight-log reader returns, and the stretch-and-resample step they share.

:class:`FlightLog` is the one shape :mod:`mavaug.identify` fits: uniform arrays ``t_s``,
``u_norm`` (the torque demand over the torque limit, roll / pitch / yaw) and ``omega_rad_s``
(the body rates), with where they came from. :func:`assemble` picks the densest stretch of the
two streams, puts both on one uniform grid at the slower stream's rate (``numpy.interp``) and
records the rates it found.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: fewest samples of a stretch worth keeping
MIN_STRETCH_SAMPLES = 20
#: time stamps above this (s) are Unix time, not time since boot
UNIX_TIME_S = 1.0e8


class FlightLogError(ValueError):
    """A flight log that cannot be read; ``str()`` is one line naming the file and the reason."""


@dataclass(frozen=True)
class FlightLog:
    """One flight log on a uniform grid.

    Attributes
    ----------
    t_s : numpy.ndarray, shape (n,)
        Sample times, s (uniform, ``1 / rate_hz`` apart).
    u_norm : numpy.ndarray, shape (n, 3)
        Commanded torque over the torque limit (roll, pitch, yaw), in [-1, 1].
    omega_rad_s : numpy.ndarray, shape (n, 3)
        Body rates p, q, r, rad/s.
    rate_hz : float
        The grid's rate: the slower of the torque and rate streams in the stretch, Hz.
    source : str
        The file.
    kind : str
        Its format (``mavaug-companion-csv``, ``mavaug-plant-csv``, ``tlog``, ``ulog``,
        ``dataflash``).
    torque_limit_nm : tuple of 3 float or None
        The torque limit the demand was normalised by, N m; None where the log does not say
        (PX4, ArduPilot): then the inertia is not known, only b.
    u_ref_norm : numpy.ndarray or None, shape (n, 3)
        An excitation added to the vehicle's own demand (mavaug's u_a, normalised), when the log
        has one: the instrument for the frequency response in closed loop.
    streams : dict
        What fed u and omega: ``torque``, ``rate`` (topic / message and fields),
        ``torque_rate_hz``, ``rate_rate_hz`` (in the stretch), ``log_duration_s`` (the whole
        log), ``stretch_s`` (start and end of the stretch, s).
    notes : tuple of str
        What the reader had to decide (a stretch chosen, a saturation applied, ...).
    """

    t_s: np.ndarray
    u_norm: np.ndarray
    omega_rad_s: np.ndarray
    rate_hz: float
    source: str
    kind: str
    torque_limit_nm: tuple | None = None
    u_ref_norm: np.ndarray | None = None
    streams: dict = field(default_factory=dict)
    notes: tuple = ()

    @property
    def duration_s(self) -> float:
        """Length of the grid, s."""
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) > 1 else 0.0


def stream_rate_hz(t_s) -> float:
    """A stream's rate: its samples less one over its span, Hz (0 for < 2 samples). The mean, not
    the median interval: a stream logged in bursts counts at the rate it delivers.

    Parameters
    ----------
    t_s : array_like, shape (n,)
        The stream's sample times, s (increasing).

    Returns
    -------
    float
        The rate, Hz.
    """
    t = np.asarray(t_s, float)
    if len(t) < 2 or t[-1] <= t[0]:
        return 0.0
    return float((len(t) - 1) / (t[-1] - t[0]))


def dense_stretches(t_s, min_samples: int = MIN_STRETCH_SAMPLES):
    """Runs of a stream's samples without a gap: split where an interval exceeds eight times the
    stream's 10th-percentile interval (a log that drops from 400 Hz to 10 Hz splits there).

    Parameters
    ----------
    t_s : array_like, shape (n,)
        The stream's sample times, s (increasing).
    min_samples : int
        The shortest run kept.

    Returns
    -------
    list of (int, int)
        Index ranges [i0, i1) of the runs with at least ``min_samples`` samples.
    """
    t = np.asarray(t_s, float)
    if len(t) < 2:
        return []
    d = np.diff(t)
    pos = d[d > 0]
    if len(pos) == 0:
        return []
    gap = 8.0 * float(np.percentile(pos, 10))
    cuts = np.flatnonzero(d > gap) + 1
    edges = np.concatenate([[0], cuts, [len(t)]])
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b - a >= min_samples]


def _in(t, t0, t1):
    return (t >= t0) & (t <= t1)


def assemble(source: str, kind: str, t_u, u, t_w, w, *, torque_limit_nm=None, t_ref=None,
             ref=None, streams: dict | None = None, notes=()) -> FlightLog:
    """Pick the stretch, resample both streams onto one uniform grid, and build the log.

    The stretch is the dense run of the torque stream (:func:`dense_stretches`) with the highest
    rate (the slower of the torque and rate streams inside it); among runs within 10 % of that
    rate, the one with the most excitation (variance of u times duration).

    Parameters
    ----------
    source, kind : str
        The file and its format.
    t_u : array_like, shape (m,)
        Times of the torque samples, s (increasing).
    u : array_like, shape (m, 3)
        Normalised torque demand.
    t_w : array_like, shape (p,)
        Times of the rate samples, s.
    w : array_like, shape (p, 3)
        Body rates, rad/s.
    torque_limit_nm : tuple, optional
        What u was normalised by, N m.
    t_ref, ref : array_like, optional
        An added excitation (normalised) and its times.
    streams : dict, optional
        Names of the topics / fields, kept in :attr:`FlightLog.streams`.
    notes : iterable of str
        Kept in :attr:`FlightLog.notes`.

    Returns
    -------
    FlightLog
        The stretch on a uniform grid at ``rate_hz``: times (s), u normalised, rates (rad/s).

    Raises
    ------
    FlightLogError
        No stretch where both streams have samples.
    """
    t_u, u = _sorted(t_u, u)
    t_w, w = _sorted(t_w, w)
    notes = list(notes)
    streams = dict(streams or {})
    if len(t_u) and len(t_w) and min(t_u[0], t_w[0]) > UNIX_TIME_S:
        t_u, t_w, t_ref = _from_first_sample(t_u, t_w, t_ref, streams, notes)
    if len(t_u) < MIN_STRETCH_SAMPLES or len(t_w) < MIN_STRETCH_SAMPLES:
        raise FlightLogError(f"{source}: too few samples to identify anything (torque demand "
                             f"{len(t_u)}, body rate {len(t_w)}; at least {MIN_STRETCH_SAMPLES} "
                             "of each needed)")
    runs = dense_stretches(t_u) or [(0, len(t_u))]
    rate, i0, i1, t0, t1 = _best_run(source, runs, t_u, u, t_w)
    whole = float(max(t_u[-1], t_w[-1]) - min(t_u[0], t_w[0]))
    if len(runs) > 1 or (t1 - t0) < 0.9 * whole:
        notes.append(f"stretch {t0:.2f}..{t1:.2f} s ({t1 - t0:.1f} s of a {whole:.1f} s log) "
                     f"chosen: the densest run of the torque demand")
    wi = _in(t_w, t0, t1)
    streams.update(torque_rate_hz=stream_rate_hz(t_u[i0:i1]), rate_rate_hz=stream_rate_hz(t_w[wi]),
                   torque_rate_whole_log_hz=(len(t_u) - 1) / max(1e-9, t_u[-1] - t_u[0]),
                   log_duration_s=whole, stretch_s=(float(t0), float(t1)))
    n = int(np.floor((t1 - t0) * rate + 1e-9)) + 1
    grid = np.minimum(t0 + np.arange(n) / rate, t1)   # the last point not past t1 by rounding
    ug = np.column_stack([np.interp(grid, t_u, u[:, k]) for k in range(3)])
    wg = np.column_stack([np.interp(grid, t_w, w[:, k]) for k in range(3)])
    rg = None
    if ref is not None:
        t_r, r = _sorted(t_ref, ref)
        rg = np.column_stack([np.interp(grid, t_r, r[:, k], left=0.0, right=0.0)
                              for k in range(3)])
    return FlightLog(t_s=grid, u_norm=ug, omega_rad_s=wg, rate_hz=float(rate), source=source,
                     kind=kind, torque_limit_nm=None if torque_limit_nm is None
                     else tuple(float(x) for x in torque_limit_nm),
                     u_ref_norm=rg, streams=streams, notes=tuple(notes))


def _from_first_sample(t_u, t_w, t_ref, streams: dict, notes: list):
    """Stamps in Unix time (a SITL's): the times (s) counted from the log's first sample
    instead, the origin kept in ``streams`` and said in ``notes``. Returns (t_u, t_w, t_ref)."""
    t0_abs = float(min(t_u[0], t_w[0]))
    t_u, t_w = t_u - t0_abs, t_w - t0_abs
    t_ref = None if t_ref is None else np.asarray(t_ref, float) - t0_abs
    streams["time_origin_unix_s"] = t0_abs
    notes.append(f"times counted from the first sample (the log stamps Unix time, "
                 f"{t0_abs:.0f} s)")
    return t_u, t_w, t_ref


def _best_run(source: str, runs, t_u, u, t_w):
    """The stretch of :func:`assemble`: among the torque stream's dense ``runs`` ([i0, i1)
    index ranges), the one of the highest rate (the slower stream's inside it, Hz), or within
    10 % of it with more excitation. Returns (rate Hz, i0, i1, t0 s, t1 s); FlightLogError
    when none overlaps the rate stream (times ``t_w``, s) in enough samples."""
    best = None
    for i0, i1 in runs:
        t0, t1 = t_u[i0], t_u[i1 - 1]
        wi = _in(t_w, t0, t1)
        if wi.sum() < MIN_STRETCH_SAMPLES or t1 <= t0:
            continue
        rate = min(stream_rate_hz(t_u[i0:i1]), stream_rate_hz(t_w[wi]))
        score = float(np.sum(np.var(u[i0:i1], axis=0)) * (t1 - t0))
        cand = (rate, score, i0, i1, t0, t1)
        if best is None or rate > 1.1 * best[0] or (rate > best[0] / 1.1 and score > best[1]):
            best = cand
    if best is None:
        raise FlightLogError(f"{source}: the torque demand and the body rate never overlap in "
                             "a stretch of at least "
                             f"{MIN_STRETCH_SAMPLES} samples")
    rate, _, i0, i1, t0, t1 = best
    rate = float(f"{rate:.9g}")      # 500 Hz, not 499.99999999999994 from float time stamps
    return rate, i0, i1, t0, t1


def _sorted(t, x):
    t = np.asarray(t, float)
    x = np.asarray(x, float).reshape(len(t), -1)
    ok = np.isfinite(t) & np.all(np.isfinite(x), axis=1)
    t, x = t[ok], x[ok]
    order = np.argsort(t, kind="stable")
    t, x = t[order], x[order]
    keep = np.concatenate([[True], np.diff(t) > 0]) if len(t) else np.zeros(0, bool)
    return t[keep], x[keep]
