"""The L1 loop's frequency response and margins, broken at the plant input, with python-control.

Per axis, in the certificate's model (mavaug/analysis/certificate.py, its symbols and units;
the law's nominal model K0, A0 and actuator model, the delay as ``control.pade``):

=========  ==============================================================  ==========
symbol     meaning                                                         unit
=========  ==============================================================  ==========
P(s)       K0 / (s - K0 A0): torque to body rate                           rad/(N m s)
G(s)       the actuator model, 1 / (tau s + 1) e^{-s (t_d + T/2)}          -
R_PID(s)   the baseline in the rate domain (u_b = -R_PID omega)            N m s/rad
C(s)       the law's filter at lam = 1 (order 1, 2 or the lead)            -
L_b(s)     G R_PID P: the baseline loop                                    -
L_1(s)     G (R_PID P + C) / (1 - G C): the loop with L1                   -
=========  ==============================================================  ==========

L_1 is the loop of the law's reference system: the estimates settled (adaptation much faster
than the loop, alpha = 0, lam = 1) with the predictor fed G u as the law feeds it. Cut the
loop where the actuator meets the plant and inject w there. The predictor then explains
what it sees by sigma = w - G u, and the filter answers with u_a = -C sigma. u_b = -R_PID P w
gives u = u_b + u_a = -(R_PID P + C) w / (1 - G C), and what comes back to the cut is
G u = -L_1 w. With C = 0 it is L_b. The adaptation's own dynamics (finite Gamma) are not in it.

Margins are python-control's ``stability_margins`` (its polynomial method, on the loops written
as one numerator over one denominator): the gain margin (dB) at the phase crossover, the phase
margin (deg) at the gain crossover, both the ones python-control picks as the smallest, and
every crossover it finds. The small-gain functions G3 max|alpha1| and G2 max|alpha2|
(certificate.g2_g3, actuator in the loop, lam = 1) are drawn beside the loops. The peaks of
their magnitudes are lower bounds of the L1 norms the certificate adds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavaug.analysis import certificate as cert

#: the plot's frequencies, rad/s
OMEGA_RAD_S = np.logspace(-1, 3, 2000)
#: w t_d up to which the Pade [6/6] follows the delay's phase to within 1 deg (360 rad/s at
#: t_d = 21.5 ms); crossovers above it are the approximant's, not the loop's, and not listed
PADE_VALID_W_TD = 7.7


@dataclass(frozen=True)
class Margins:
    """One loop's margins: gain margin (a factor, and dB) at the phase crossover w_pc (rad/s),
    phase margin (deg) at the gain crossover w_gc (rad/s), python-control's picks; every
    crossover as (w rad/s, margin) pairs, gain margins as factors."""

    gain_margin: float
    phase_margin_deg: float
    phase_crossover_rad_s: float
    gain_crossover_rad_s: float
    gain_crossovers: tuple          # ((w_gc rad/s, phase margin deg), ...)
    phase_crossovers: tuple         # ((w_pc rad/s, gain margin), ...)

    @property
    def gain_margin_db(self) -> float:
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0.0 else -math.inf

    def as_dict(self) -> dict:
        """The numbers, inf and nan as None (JSON has neither).

        Returns
        -------
        dict
            The margins (gain as a factor and dB, phase deg), the crossovers (rad/s) and the lists
            of (rad/s, margin) pairs.
        """
        def f(x):
            return float(x) if math.isfinite(x) else None
        return {"gain_margin": f(self.gain_margin), "gain_margin_db": f(self.gain_margin_db),
                "phase_crossover_rad_s": f(self.phase_crossover_rad_s),
                "phase_margin_deg": f(self.phase_margin_deg),
                "gain_crossover_rad_s": f(self.gain_crossover_rad_s),
                "gain_crossovers": [[f(w), f(m)] for w, m in self.gain_crossovers],
                "phase_crossovers": [[f(w), f(m)] for w, m in self.phase_crossovers]}


def _rate_loop(lp: cert.Loop):
    """(num, den) of R_PID P and of G, highest power first."""
    rn = np.polyadd(np.polymul(np.polymul([lp.kp, lp.ki], [1.0, lp.katt]), [lp.tf_s, 1.0]),
                    [lp.kd, 0.0, 0.0, 0.0])
    rd = np.polymul([1.0, 0.0, 0.0], [lp.tf_s, 1.0])
    rn, rd = cert.cancel_origin(rn, rd)
    pn, pd = cert.pade(lp.delay_s)
    return (lp.k0 * rn, np.polymul(rd, [1.0, -lp.k0 * lp.a0])), (pn, np.polymul([lp.lag_s, 1.0],
                                                                               pd))


def loops(law, vehicle, k_1_s: float | None = None, axis: int = 1) -> dict:
    """The baseline loop L_b and the loop with L1, L_1 (module docstring), as python-control
    transfer functions.

    Parameters
    ----------
    law : L1 settings or mavaug.laws.L1Params
        The law (its nominal model, actuator model, K and filter:
        certificate.filter_of).
    vehicle : VehicleConfig
        The vehicle whose baseline closes the loop (certify passes the scenario's nominal one).
    k_1_s : float, optional
        The filter gain K, 1/s, instead of the law's.
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    dict
        ``{"baseline": L_b, "l1": L_1}``, each a SISO ``control.TransferFunction``.
    """
    import control

    p = cert.l1_params_of(law, vehicle)
    lp = cert.loop_for(p, vehicle, axis)
    k = p.k_filter_1_s if k_1_s is None else k_1_s
    (rpn, rpd), (gn, gd) = _rate_loop(lp)
    cn, cd = cert.c_filter(k, 1.0, cert.filter_of(p))     # order 1, 2 or the lead
    # L_1 = gn (rpn cd + cn rpd) / (rpd (gd cd - gn cn)): G's denominator and C's cancel
    num = np.polymul(gn, np.polyadd(np.polymul(rpn, cd), np.polymul(cn, rpd)))
    den = np.polymul(rpd, np.polysub(np.polymul(gd, cd), np.polymul(gn, cn)))
    return {"baseline": control.tf(np.polymul(gn, rpn), np.polymul(gd, rpd)),
            "l1": control.tf(num, den)}


def valid_below_rad_s(law, vehicle, axis: int = 1) -> float:
    """The frequency (rad/s) below which the loops' Pade delay is the delay (PADE_VALID_W_TD /
    t_d, t_d the loop's delay with the ZOH's half sample; the same arguments as :func:`loops`).

    Parameters
    ----------
    law : L1Settings or L1Params
        The L1 law.
    vehicle : VehicleConfig
        The vehicle whose baseline and control rate close the loop.
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    float
        The frequency, rad/s (inf without a delay).
    """
    lp = cert.loop_for(cert.l1_params_of(law, vehicle), vehicle, axis)
    return PADE_VALID_W_TD / lp.delay_s if lp.delay_s > 0.0 else math.inf


def margins(loop, w_max_rad_s: float = math.inf) -> Margins:
    """The :class:`Margins` of one loop (python-control's ``stability_margins``).

    Parameters
    ----------
    loop : control.TransferFunction
        The loop transfer function, negative feedback.
    w_max_rad_s : float
        Crossovers above this frequency (rad/s) are left out of the lists
        (:func:`valid_below_rad_s`); the picks are python-control's.

    Returns
    -------
    Margins
        The gain margin (a factor) and phase margin (deg) with their crossovers (rad/s), and
        every crossover below ``w_max_rad_s`` with its margin.
    """
    import control

    gm, pm, _, wpc, wgc, _ = control.stability_margins(loop)
    gms, pms, _, wpcs, wgcs, _ = control.stability_margins(loop, returnall=True)

    def below(ws, ms):
        return tuple((float(w), float(m)) for w, m in zip(ws, ms) if w <= w_max_rad_s)

    return Margins(gain_margin=float(gm), phase_margin_deg=float(pm),
                   phase_crossover_rad_s=float(wpc), gain_crossover_rad_s=float(wgc),
                   gain_crossovers=below(wgcs, pms), phase_crossovers=below(wpcs, gms))


def small_gain_functions(law, vehicle, c, axis: int = 1) -> dict:
    """G3 max|alpha1| and G2 max|alpha2| (certificate.g2_g3, the actuator in the loop,
    lam = 1), dimensionless, as python-control transfer functions.

    Parameters
    ----------
    law, vehicle, axis
        As for :func:`loops`.
    c : mavaug.analysis.certificate.Certificate
        The certificate whose K and bounds max|alpha1| (N m s/rad), max|alpha2| they use.

    Returns
    -------
    dict
        ``{"G3 max|alpha1|": ..., "G2 max|alpha2|": ...}``, each a ``control.TransferFunction``.
    """
    import control

    p = cert.l1_params_of(law, vehicle)
    (g2n, g2d), (g3n, g3d) = cert.g2_g3(cert.loop_for(p, vehicle, axis), c.k_filter_1_s, 1.0,
                                        actuator=True, order=cert.filter_of(p))
    return {"G3 max|alpha1|": control.tf(g3n * c.alpha1_max, g3d),
            "G2 max|alpha2|": control.tf(g2n * c.alpha2_max, g2d)}


def phase_deg(loop, omega_rad_s, m: Margins) -> np.ndarray:
    """arg L(j w), deg, unwrapped along ``omega_rad_s`` and shifted by whole turns so that at
    the gain crossover it is -180 + the phase margin (where the margins are read).

    Parameters
    ----------
    loop : control.TransferFunction
        The loop L(s).
    omega_rad_s : numpy.ndarray
        The frequencies, rad/s, increasing.
    m : Margins
        The loop's margins (:func:`margins`).

    Returns
    -------
    numpy.ndarray
        The phase at each frequency, deg.
    """
    import control

    ph = np.degrees(np.unwrap(np.angle(control.frequency_response(loop, omega_rad_s).complex)))
    if not math.isfinite(m.gain_crossover_rad_s):
        return ph
    at = np.interp(math.log(m.gain_crossover_rad_s), np.log(omega_rad_s), ph)
    return ph - 360.0 * round((at - (-180.0 + m.phase_margin_deg)) / 360.0)


def plot(path, title: str, systems: dict, found: dict, extra: dict | None = None) -> None:
    """Write the Bode plot of ``systems`` (label -> loop) with each loop's margins ``found``
    (label -> :class:`Margins`) marked, and ``extra`` (label -> system, dimensionless) as
    magnitudes on a third panel, to ``path`` (matplotlib's Agg backend; its extension names
    the format). Magnitude in dB, phase in deg, against rad/s.

    Parameters
    ----------
    path : str or Path
        The figure to write.
    title : str
        Its title.
    systems : dict
        Label -> loop (``control.TransferFunction``).
    found : dict
        Label -> its :class:`Margins`.
    extra : dict, optional
        Label -> a dimensionless system for the third panel.
    """
    import matplotlib
    matplotlib.use("Agg")
    import control
    import matplotlib.pyplot as plt

    rows = 3 if extra else 2
    fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(8.0, 3.0 * rows + 1.0),
                             squeeze=False)
    ax_m, ax_p = axes[0, 0], axes[1, 0]
    for (name, sys), color in zip(systems.items(), ("C0", "C1", "C2")):
        r = control.frequency_response(sys, OMEGA_RAD_S)
        ax_m.semilogx(r.omega, 20.0 * np.log10(r.magnitude), color=color,
                      label=_label(name, found[name]))
        ax_p.semilogx(r.omega, phase_deg(sys, OMEGA_RAD_S, found[name]), color=color)
        _mark(ax_m, ax_p, found[name], color)
    ax_m.axhline(0.0, color="k", lw=0.6)
    ax_p.axhline(-180.0, color="k", lw=0.6)
    ax_m.set_ylabel("|L(j w)|, dB")
    ax_p.set_ylabel("arg L(j w), deg")
    ax_m.legend(fontsize=8, loc="lower left")
    ax_m.set_title(title, fontsize=10)
    if extra:
        ax_s = axes[2, 0]
        for name, sys in extra.items():
            r = control.frequency_response(sys, OMEGA_RAD_S)
            ax_s.semilogx(r.omega, 20.0 * np.log10(r.magnitude), label=name)
        ax_s.axhline(0.0, color="k", lw=0.6)
        ax_s.set_ylabel("small-gain terms, dB")
        ax_s.set_title("the certificate's G3, G2 times their bounds (actuator in the loop, "
                       "lambda = 1)", fontsize=9)
        ax_s.legend(fontsize=8)
    axes[-1, 0].set_xlabel("w, rad/s")
    for ax in axes[:, 0]:
        ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _mark(ax_m, ax_p, m: Margins, color: str) -> None:
    """The phase margin at w_gc on the phase panel, the gain margin at w_pc on the magnitude
    panel, as vertical bars from the reference line (-180 deg, 0 dB) to the curve."""
    if math.isfinite(m.gain_crossover_rad_s):
        ax_p.vlines(m.gain_crossover_rad_s, -180.0, -180.0 + m.phase_margin_deg, colors=color,
                    lw=2.5)
    if math.isfinite(m.phase_crossover_rad_s) and m.gain_margin > 0.0:
        ax_m.vlines(m.phase_crossover_rad_s, -m.gain_margin_db, 0.0, colors=color, lw=2.5)


def _label(name: str, m: Margins) -> str:
    """The legend's line: the loop's name and its margins."""
    gm = (f"GM {m.gain_margin_db:.1f} dB at {m.phase_crossover_rad_s:.3g} rad/s"
          if math.isfinite(m.phase_crossover_rad_s) else "GM inf")
    pm = (f"PM {m.phase_margin_deg:.1f} deg at {m.gain_crossover_rad_s:.3g} rad/s"
          if math.isfinite(m.gain_crossover_rad_s) else "no gain crossover")
    return f"{name}: {gm}, {pm}"
