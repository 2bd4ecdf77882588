"""The preflight check: is this law fit to fly on this vehicle at this tick, before it engages?

Two checks on the law's nominal model (the vehicle file the companion is given, with the torque
limits and the tick the vehicle reports):

1. **Discrete adaptation** (every law with estimates): the linearised loop of each estimate and
   its prediction error, as the law steps it, is stable at the tick period with a factor
   ``gain_margin`` (2) to spare on Gamma (:func:`mavaug.analysis.discrete.adaptation_stability`).
   A law built for a 500 Hz vehicle that ticks at 250 Hz, or whose bandwidths were written for
   another vehicle, fails here.
2. **The L1 certificate** (L1 only; :func:`mavaug.analysis.certificate.certify`) on every axis
   the vehicle flies: Eq. 28's exact check, G_d stable at every corner of the projection bounds
   with the actuator and the nominal baseline in the loop. Its small-gain numbers are reported,
   not required: the shipped law, like the paper's, meets the L1-norm condition with C(s) alone
   but not with the actuator in the loop (docs/LAWS.md).

Each failure is one line naming the law-file key, its value and the value that would pass
(:class:`Preflight`); ``mavaug connect`` refuses the law on any of them unless ``--force``.

The certificate needs the baseline's structure and gains, which a vehicle file may leave out (the
companion flies any baseline as a black box). A file without a ``[vehicle.baseline]`` table
carries the schema's defaults, gains of the 1.5 kg test-bed that mean nothing on another vehicle;
the certificate is then run on the baseline rule's pid for that vehicle
(sitl_plant/baseline_rules.py, docs/VEHICLES.md), and a note says so.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from mavaug.analysis.certificate import certify, loop_for
from mavaug.analysis.discrete import GAIN_MARGIN, DiscreteCheck, adaptation_stability
from mavaug.laws import L1Params, make_law
from mavaug.laws.l1 import with_filter_k

AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class Preflight:
    """What :func:`preflight` found: ``ok`` and one line per failure (``lines``), the discrete
    check, and the certificate per axis checked (L1; empty otherwise)."""

    law: str
    dt_s: float
    lines: tuple[str, ...]
    discrete: DiscreteCheck | None
    certificates: dict = field(default_factory=dict)
    #: what the check assumed, one line each (a baseline it had to stand in for)
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.lines

    def summary(self) -> str:
        """One line for a law that passes.

        Returns
        -------
        str
            The law, dt (ms), the spare factor on Gamma and each axis's Eq. 28 worst pole (1/s).
        """
        parts = [f"preflight: {self.law} at dt = {self.dt_s * 1e3:.4g} ms passes"]
        if self.discrete is not None and self.discrete.axes:
            worst = min(a.scale_limit for a in self.discrete.axes)
            parts.append(f"adaptation stable with {worst:.3g}x to spare on Gamma")
        for ax, c in self.certificates.items():
            parts.append(f"certificate on {ax}: Eq. 28 worst pole {c.eq28_max_real_1_s:.3g} 1/s")
        return "; ".join(parts)

    def as_dict(self) -> dict:
        """The preflight as plain types (``--json``).

        Returns
        -------
        dict
            law, dt_s (s), ok, the lines, the discrete check and the certificates by axis.
        """
        return {"law": self.law, "dt_s": self.dt_s, "ok": self.ok, "lines": list(self.lines),
                "discrete": None if self.discrete is None else self.discrete.as_dict(),
                "certificates": {ax: c.as_dict() for ax, c in self.certificates.items()}}


def _axes(vehicle) -> tuple[int, ...]:
    return (1,) if vehicle.mode == "pitch" else (0, 1, 2)


def _k_that_passes(law, vehicle, axis: int, k_1_s: float) -> float | None:
    """The largest K below ``k_1_s`` (1/s) at which Eq. 28 holds on ``axis``, by bisection on
    a log scale (None if even K / 1000 fails)."""
    lo, hi = k_1_s / 1000.0, k_1_s
    if not certify(law, vehicle, lo, axis).eq28_holds:
        return None
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if certify(law, vehicle, mid, axis).eq28_holds:
            lo = mid
        else:
            hi = mid
    return lo


def preflight(law_file, vehicle, dt_s: float | None = None, *,
              gain_margin: float = GAIN_MARGIN) -> Preflight:
    """Check the law of ``law_file`` on ``vehicle`` at the tick period ``dt_s`` (module
    docstring).

    Parameters
    ----------
    law_file : mavaug.config.LawFile
        The law and its augmenter.
    vehicle : mavaug.config.VehicleConfig
        The law's nominal vehicle (with the torque limits and rate the vehicle reports).
    dt_s : float, optional
        The measured tick period, s; default the vehicle's nominal one. The law's gains stay
        those it was built with for the nominal period.
    gain_margin : float
        The factor on Gamma the discrete check keeps to its limit.

    Returns
    -------
    Preflight
    """
    dt = vehicle.control_dt_s if dt_s is None else float(dt_s)
    law = make_law(law_file.law, vehicle)
    kind = law_file.law.kind
    p = getattr(law, "p", None)
    lines: list[str] = []
    check = None
    if p is not None and hasattr(p, "gamma"):
        check = adaptation_stability(p, dt, gain_margin=gain_margin, axes=_axes(vehicle),
                                     nominal_dt_s=vehicle.control_dt_s)
        lines += [f"preflight: {m}" for m in check.messages()]
    certs = {}
    notes = []
    if isinstance(p, L1Params) and not p.direct:
        vehicle, note = _described_baseline(vehicle)
        notes += [note] if note else []
        seen = {}                 # axes with the same loop and bounds share one certificate
        for i in _axes(vehicle):
            key = (loop_for(p, vehicle, i), p.lo[0][i], p.hi[0][i], p.lo[1][i], p.hi[1][i],
                   p.lo[3][i], p.hi[3][i])
            if key not in seen:
                seen[key] = certify(law_file.law, vehicle, axis=i)
            c = certs[AXES[i]] = seen[key]
            if not c.eq28_holds:
                lines.append(_certificate_line(law_file.law, vehicle, i, c))
    return Preflight(law=kind, dt_s=dt, lines=tuple(lines), discrete=check, certificates=certs,
                     notes=tuple(notes))


def _described_baseline(vehicle):
    """``vehicle``, or, when its file describes no baseline (the schema's defaults), the same
    vehicle with the baseline rule's pid, and a note."""
    from mavaug.config import BaselineConfig
    if vehicle.baseline != BaselineConfig():
        return vehicle, None
    from sitl_plant.baseline_rules import vehicle_with_baseline
    return vehicle_with_baseline(vehicle, "pid"), (
        "preflight: the vehicle file describes no [vehicle.baseline]: the certificate assumed "
        "the baseline rule's pid for this vehicle (docs/VEHICLES.md); describe yours for a "
        "certificate of your loop")


def _certificate_line(settings, vehicle, axis: int, c) -> str:
    k_ok = _k_that_passes(settings, vehicle, axis, c.k_filter_1_s)
    tau = with_filter_k(settings, vehicle, 1.0).k_filter_x_act       # tau_act, s
    fix = ("no K passes: narrow law.bounds (alpha1_1_s, alpha2, lam)" if k_ok is None else
           f"law.k_filter_x_act <= {k_ok * tau:.4g} (K = {k_ok:.4g} 1/s) passes")
    corner = ", ".join(f"{v:.3g}" for v in c.eq28_worst_corner)
    return (f"preflight: law.k_filter_x_act = {settings.k_filter_x_act:g} (K = "
            f"{c.k_filter_1_s:.4g} 1/s): the L1 certificate does not hold on {AXES[axis]} "
            f"(Eq. 28: a pole at {c.eq28_max_real_1_s:+.3g} 1/s at alpha1, alpha2, lambda = "
            f"{corner}); {fix}")


def with_bandwidths_scaled(law_file, factor: float):
    """``law_file`` with every adaptation bandwidth times ``factor`` (the tuner's knob and a
    test's way to make a law too fast).

    Parameters
    ----------
    law_file : LawFile
        The law and augmenter settings.
    factor : float
        The factor on every ``adaptation*`` bandwidth, -.

    Returns
    -------
    LawFile
        The same file with the bandwidths scaled.
    """
    law = law_file.law
    for f in dataclasses.fields(law):
        if f.name.startswith("adaptation"):
            table = getattr(law, f.name)
            scaled = {k: v * factor for k, v in dataclasses.asdict(table).items()}
            law = dataclasses.replace(law, **{f.name: dataclasses.replace(table, **scaled)})
    return dataclasses.replace(law_file, law=law)
