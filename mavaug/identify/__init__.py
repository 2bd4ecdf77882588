"""``mavaug identify``: the rate-loop model of a multirotor fitted from a flight log.

    d omega / dt = b g + a omega,    g = e^{-s T} / (tau s + 1) u     (per axis)

- :mod:`~mavaug.identify.model`: the model, simulated exactly on a uniform grid;
- :mod:`~mavaug.identify.fit`: one axis fitted (output error, ``scipy.optimize.least_squares``),
  its intervals, its excitation and frequency response (``scipy.signal``) and the refusal rules;
- :mod:`~mavaug.identify.result`: :func:`identify` over the three axes, the inertia and damping;
- :mod:`~mavaug.identify.output`: the table, the vehicle file and the figure;
- :mod:`~mavaug.identify.synthetic`: chirp flights of the bundled SITL, the known truth the
  method is checked against.

The logs are read by :mod:`mavaug.flightlogs`. docs/IDENTIFY.md describes the method.
"""

from __future__ import annotations

from mavaug.identify.fit import AXES, AxisFit, Excitation, Interval, fit_axis
from mavaug.identify.model import RateModel, simulate
from mavaug.identify.result import Identification, identify

__all__ = ["AXES", "AxisFit", "Excitation", "Identification", "Interval", "RateModel",
           "fit_axis", "identify", "simulate"]
