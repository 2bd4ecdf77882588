"""``identify(log)``: every axis of a flight log fitted (:mod:`mavaug.identify.fit`), with the
physical reading of the fit where the log gives the torque limit.

With the torque limit L (N m) the demand was normalised by:

    inertia  I = L / b          (kg m^2; the 95 % interval L / b_hi .. L / b_lo)
    damping  A = a I            (N m s/rad; the interval a_lo I .. a_hi I, at the fitted I)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from mavaug.flightlogs import FlightLog
from mavaug.identify.fit import AXES, AxisFit, Interval, fit_axis


@dataclass
class Identification:
    """The three axes of one log.

    Attributes
    ----------
    log : FlightLog
        What was fitted (its source, rate, torque limit and streams).
    axes : list of AxisFit
        Roll, pitch, yaw.
    notes : list of str
        The reader's notes, and what the fit had to assume.
    """

    log: FlightLog
    axes: list
    notes: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Every axis has a model."""
        return all(a.ok for a in self.axes)

    @property
    def torque_limit_nm(self):
        return self.log.torque_limit_nm

    def inertia_kg_m2(self, i: int) -> Interval | None:
        """Axis ``i``'s inertia L / b with its interval (None without a limit or a b > 0).

        Parameters
        ----------
        i : int
            The axis: 0, 1, 2 for roll, pitch, yaw.

        Returns
        -------
        Interval or None
            I (kg m^2) with its 95 % interval L / b_hi .. L / b_lo.
        """
        fit = self.axes[i]
        lim = self.torque_limit_nm
        if lim is None or fit.b is None or not fit.b.value > 0:
            return None
        b = fit.b
        lo = lim[i] / b.hi if b.hi > 0 else math.nan
        hi = lim[i] / b.lo if b.lo > 0 else math.inf
        return Interval(lim[i] / b.value, lo, hi)

    def damping_nm_s_rad(self, i: int) -> Interval | None:
        """Axis ``i``'s damping a I with its interval (at the fitted inertia).

        Parameters
        ----------
        i : int
            The axis: 0, 1, 2 for roll, pitch, yaw.

        Returns
        -------
        Interval or None
            A (N m s/rad) with its interval a_lo I .. a_hi I; None without an inertia
            (:meth:`inertia_kg_m2`) or a fitted a.
        """
        inertia = self.inertia_kg_m2(i)
        a = self.axes[i].a
        if inertia is None or a is None:
            return None
        return Interval(a.value * inertia.value, a.lo * inertia.value, a.hi * inertia.value)

    def as_dict(self) -> dict:
        """Everything but the traces, as plain types (the ``--json`` output).

        Returns
        -------
        dict
            The log (source, kind, rate Hz, duration s, torque limit N m, streams), the notes,
            ``ok``, and per axis the verdict, the reasons, the fit's numbers and intervals.
        """
        lg = self.log
        out = {"source": lg.source, "kind": lg.kind, "rate_hz": lg.rate_hz,
               "duration_s": lg.duration_s, "torque_limit_nm": lg.torque_limit_nm,
               "streams": {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in lg.streams.items()},
               "notes": list(self.notes), "ok": self.ok, "axes": {}}
        for i, fit in enumerate(self.axes):
            d = {"verdict": "model" if fit.ok else "refused", "reasons": list(fit.reasons),
                 "stretch_s": list(fit.stretch_s), "n_samples": fit.n_samples,
                 "fit_band_hz": list(fit.fit_band_hz), "vaf_heldout": fit.vaf_heldout,
                 "vaf_train": fit.vaf_train,
                 "excitation": fit.excitation.as_dict() if fit.excitation else None}
            for name in ("b", "a", "tau_s", "delay_s"):
                v = getattr(fit, name)
                d[name] = v.as_dict() if v is not None else None
            inertia = self.inertia_kg_m2(i)
            damping = self.damping_nm_s_rad(i)
            d["inertia_kg_m2"] = inertia.as_dict() if inertia else None
            d["damping_nm_s_rad"] = damping.as_dict() if damping else None
            out["axes"][fit.axis] = d
        return _plain(out)


def _plain(x):
    """numpy scalars to floats, NaN / inf to None (JSON has neither)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def identify(log: FlightLog) -> Identification:
    """Fit the rate-loop model on each axis of ``log`` (:func:`mavaug.identify.fit.fit_axis`).

    Parameters
    ----------
    log : FlightLog
        From :func:`mavaug.flightlogs.read_flight_log`.

    Returns
    -------
    Identification
    """
    fits: list[AxisFit] = []
    for i, axis in enumerate(AXES):
        ref = None if log.u_ref_norm is None else log.u_ref_norm[:, i]
        fits.append(fit_axis(axis, log.u_norm[:, i], log.omega_rad_s[:, i], log.rate_hz,
                             log.t_s, ref))
    notes = list(log.notes)
    if log.torque_limit_nm is None:
        notes.append("the log does not give the torque limit in N m: b is per unit normalised "
                     "torque; the inertia and damping need --torque-limit-nm R,P,Y")
    return Identification(log=log, axes=fits, notes=notes)
