"""What ``mavaug identify`` prints and writes: the table, the vehicle file, the figure.

- :func:`text_table`: the model with its 95 % intervals, the fit quality and excitation, and one
  verdict line per axis (``MODEL``, or ``REFUSED:`` and the reasons);
- :func:`vehicle_toml`: a vehicle file in the schema of :mod:`mavaug.config.vehicle` (the
  identified inertia, damping, motor lag, delay, torque limit and control rate over a template's
  other keys; ``mode = "attitude"``, ``frame = "x"``), headed by a comment block with the fit;
- :func:`plot`: per axis the band-passed rate of the held-out blocks, measured against the model
  simulated from the input alone, and, where the log has a chirp (an added u_a), the Bode
  magnitude and phase of the measured H(f) against the model's, with the coherence.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mavaug.config import VehicleConfig
from mavaug.identify.fit import HELD_OUT_BLOCKS, MIN_COHERENCE, N_BLOCKS, AxisFit
from mavaug.identify.result import Identification


def _g(x, nd=4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{nd}g}"


def _iv(v, scale=1.0, nd=4) -> str:
    if v is None:
        return "-"
    return f"{_g(v.value * scale, nd)} [{_g(v.lo * scale, nd)}, {_g(v.hi * scale, nd)}]"


def _pct(x) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{100 * x:.1f} %" if abs(x) < 10 else f"{100 * x:.0f} %"


def header_lines(ident: Identification) -> list:
    """The report's head: the log, its grid and torque limit, the streams, the notes.

    Parameters
    ----------
    ident : Identification
        The fit.

    Returns
    -------
    list of str
        One line each (rates Hz, durations s, torque limits N m).
    """
    lg = ident.log
    lim = ("torque limit " + ", ".join(f"{x:g}" for x in lg.torque_limit_nm) + " N m"
           if lg.torque_limit_nm else "torque limit unknown")
    st = lg.streams
    lines = [f"mavaug identify: {lg.source} ({lg.kind}), {lg.rate_hz:.4g} Hz grid, "
             f"{lg.duration_s:.1f} s, {lim}"]
    if "torque" in st or "rate" in st:
        rates = ""
        if "torque_rate_hz" in st:
            rates = (f" (logged at {st['torque_rate_hz']:.4g} Hz and "
                     f"{st['rate_rate_hz']:.4g} Hz)")
        lines.append(f"  torque demand: {st.get('torque', '?')}; body rate: "
                     f"{st.get('rate', '?')}{rates}")
    for note in ident.notes:
        lines.append(f"  note: {note}")
    return lines


def text_table(ident: Identification) -> str:
    """The human-readable result (module docstring).

    Parameters
    ----------
    ident : Identification
        The fit.

    Returns
    -------
    str
        The head, the model with its 95 % intervals and the fit and excitation table.
    """
    out = header_lines(ident)
    out.append("")
    out.append("model, 95 % intervals  (b per unit normalised torque; I = L / b, A = a I)")
    cols = ("axis", "b rad/s^2", "a 1/s", "tau ms", "T ms", "I kg m^2", "A N m s/rad")
    rows = []
    for i, f in enumerate(ident.axes):
        rows.append((f.axis, _iv(f.b), _iv(f.a, nd=3), _iv(f.tau_s, 1e3, 3),
                     _iv(f.delay_s, 1e3, 3), _iv(ident.inertia_kg_m2(i), nd=4),
                     _iv(ident.damping_nm_s_rad(i), nd=3)))
    out += _columns(cols, rows)
    out.append("")
    out.append("fit and excitation  (VAF: variance explained, band-passed; held out: blocks "
               + ", ".join(str(b + 1) for b in HELD_OUT_BLOCKS) + f" of {N_BLOCKS})")
    cols = ("axis", "held-out VAF", "train VAF", "stretch s", "fit band Hz", "u RMS",
            "excited Hz", "coherence", "rate RMS / noise rad/s", "saturated")
    rows = []
    for f in ident.axes:
        e = f.excitation
        rows.append((
            f.axis, _pct(f.vaf_heldout), _pct(f.vaf_train),
            f"{_g(f.stretch_s[0], 5)}-{_g(f.stretch_s[1], 5)}",
            f"{_g(f.fit_band_hz[0], 2)}-{_g(f.fit_band_hz[1], 3)}",
            _g(e.u_rms, 3) if e else "-",
            f"{_g(e.band_hz[0], 2)}-{_g(e.band_hz[1], 3)}" if e else "-",
            f"{e.coherence:.2f} ({'u_a' if e.source == 'reference' else 'u'})" if e else "-",
            f"{_g(e.omega_rms_rad_s, 3)} / {_g(e.omega_noise_rad_s, 2)}" if e else "-",
            _pct(e.saturated_frac) if e else "-"))
    out += _columns(cols, rows)
    out.append("")
    out.append("verdict")
    for f in ident.axes:
        out.append(f"  {f.axis:5s}  " + ("MODEL" if f.ok else "REFUSED: " + "; ".join(f.reasons)))
    return "\n".join(out)


def _columns(cols, rows) -> list:
    widths = [max(len(str(c)), *(len(str(r[i])) for r in rows)) for i, c in enumerate(cols)]
    fmt = "  " + "  ".join(f"{{:{w}s}}" for w in widths)
    return [fmt.format(*cols).rstrip()] + [fmt.format(*map(str, r)).rstrip() for r in rows]


# -- the vehicle file ---------------------------------------------------------------------------

def _weighted(values, intervals):
    """Inverse-variance mean of per-axis estimates (equal weights where an interval is 0)."""
    w = []
    for v in intervals:
        half = 0.5 * (v.hi - v.lo)
        w.append(1.0 / half ** 2 if half > 0 else 0.0)
    if sum(w) <= 0:
        return float(np.mean(values))
    return float(np.dot(w, values) / sum(w))


def fitted_vehicle(ident: Identification, template: VehicleConfig,
                   torque_limit_nm=None) -> VehicleConfig:
    """``template`` with the identified rate-loop model: inertia, damping, one motor lag and one
    delay (inverse-variance means over the axes), the torque limit and the control rate.

    Parameters
    ----------
    ident : Identification
        The fit.
    template : VehicleConfig
        The vehicle whose other keys (mass, arm, motors but the lag, baseline, sensors) are kept.
    torque_limit_nm : sequence of 3 float, optional
        The torque limit, N m, when the log does not give it.

    Returns
    -------
    VehicleConfig
        The template with the identified inertia (kg m^2), damping (N m s/rad), motor lag and
        input delay (s).

    Raises
    ------
    ValueError
        No torque limit (the log's or ``torque_limit_nm``), or an axis with no b > 0.
    """
    lim = tuple(torque_limit_nm) if torque_limit_nm is not None else ident.torque_limit_nm
    if lim is None:
        raise ValueError("the log does not give the torque limit in N m: pass "
                         "--torque-limit-nm R,P,Y to write a vehicle file")
    inertia, damping = [], []
    for i, f in enumerate(ident.axes):
        if f.b is None or not f.b.value > 0:
            raise ValueError(f"{f.axis}: no positive b was fitted; no vehicle file can be "
                             "written")
        inertia.append(lim[i] / f.b.value)
        damping.append(min(0.0, f.a.value * inertia[-1]))
    lag = _weighted([f.tau_s.value for f in ident.axes], [f.tau_s for f in ident.axes])
    delay = _weighted([f.delay_s.value for f in ident.axes], [f.delay_s for f in ident.axes])
    rate = float(ident.log.rate_hz)
    ratio = max(1, int(round(template.physics_rate_hz / template.control_rate_hz)))
    return dataclasses.replace(
        template, mode="attitude", frame="x", inertia_kg_m2=tuple(inertia),
        damping_nm_s_rad=tuple(damping), torque_limit_nm=tuple(float(x) for x in lim),
        control_rate_hz=rate, physics_rate_hz=rate * ratio, input_delay_s=max(0.0, delay),
        motors=dataclasses.replace(template.motors, lag_s=max(0.0, lag)))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _toml_table(name: str, obj) -> list:
    lines = [f"[{name}]"]
    subs = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            subs.append((f"{name}.{f.name}", v))
        else:
            lines.append(f"{f.name} = {_toml_value(v)}")
    for sub_name, sub in subs:
        lines += [""] + _toml_table(sub_name, sub)
    return lines


def vehicle_toml(ident: Identification, vehicle: VehicleConfig, template_name: str,
                 forced: bool = False) -> str:
    """The vehicle file: the comment block with the fit, then ``[vehicle]`` and its tables.

    Parameters
    ----------
    ident : Identification
        The fit.
    vehicle : VehicleConfig
        From :func:`fitted_vehicle`.
    template_name : str
        The template's file, named in the comment.
    forced : bool
        Written with ``--force`` although an axis was refused (the comment says so).

    Returns
    -------
    str
        The TOML text.
    """
    lg = ident.log
    c = ["# Identified by `mavaug identify` (docs/IDENTIFY.md) from",
         f"#   {lg.source} ({lg.kind}, {lg.rate_hz:.4g} Hz, {lg.duration_s:.1f} s)",
         f"# over the template {template_name}: mass, arm, the motors but lag_s, the baseline "
         "and the sensors",
         "# are the template's, not identified.",
         "#",
         "# Model per axis: d omega/dt = b g + a omega, g = e^(-s T) / (tau s + 1) u, u the "
         "torque demand over",
         "# torque_limit_nm; inertia I = torque_limit / b, damping A = a I. Fit, 95 % intervals:"]
    for i, f in enumerate(ident.axes):
        verdict = "MODEL" if f.ok else "REFUSED: " + "; ".join(f.reasons)
        coh = f"{f.excitation.coherence:.2f}" if f.excitation else "-"
        c.append(f"#   {f.axis:5s} I {_iv(ident.inertia_kg_m2(i))} kg m^2, "
                 f"A {_iv(ident.damping_nm_s_rad(i), nd=3)} N m s/rad")
        c.append(f"#         tau {_iv(f.tau_s, 1e3, 3)} ms, T {_iv(f.delay_s, 1e3, 3)} ms, "
                 f"b {_iv(f.b)} rad/s^2")
        c.append(f"#         held-out variance explained {_pct(f.vaf_heldout)}, coherence {coh}: "
                 f"{verdict}")
    c.append("# motors.lag_s and input_delay_s are the inverse-variance means over the axes; "
             "the delay is on top")
    c.append(f"# of the zero-order hold at control_rate_hz = {vehicle.control_rate_hz:g} Hz, as "
             "in the SITL.")
    if forced:
        c.append("# WRITTEN WITH --force although an axis was refused (above): check it before "
                 "flying on it.")
    return "\n".join(c + [""] + _toml_table("vehicle", vehicle)) + "\n"


# -- the figure ---------------------------------------------------------------------------------

def plot(ident: Identification, path) -> None:
    """Write the figure (module docstring) to ``path`` with matplotlib's Agg backend.

    Parameters
    ----------
    ident : Identification
        The fit.
    path : str or Path
        The figure to write (a PNG).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chirp = any(f.traces is not None and f.traces.has_reference for f in ident.axes)
    ncol = 4 if chirp else 1
    fig, axs = plt.subplots(3, ncol, figsize=(4.2 * ncol + 2.5 * (ncol == 1), 9.0),
                            squeeze=False)
    for i, f in enumerate(ident.axes):
        verdict = "model" if f.ok else "refused"
        _trace(axs[i, 0], f, verdict)
        if chirp:
            _bode(axs[i, 1], axs[i, 2], axs[i, 3], f)
    fig.suptitle(f"mavaug identify: {ident.log.source}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _trace(ax, f: AxisFit, verdict: str) -> None:
    tr = f.traces
    ax.set_title(f"{f.axis}: held-out rate ({verdict})", fontsize=9)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{f.axis} rate, band-passed [rad/s]")
    if tr is None:
        ax.text(0.5, 0.5, "no fit: " + "; ".join(f.reasons)[:80], ha="center", va="center",
                transform=ax.transAxes, fontsize=7, wrap=True)
        return
    i0, i1 = tr.held_out[len(tr.held_out) // 2]    # the middle held-out block
    t = tr.t_s[i0:i1]
    ax.plot(t, tr.omega_meas_rad_s[i0:i1], lw=0.8, label="measured")
    ax.plot(t, tr.omega_model_rad_s[i0:i1], lw=0.8, ls="--",
            label=f"model from u alone (VAF {_pct(f.vaf_heldout)})")
    ax.legend(fontsize=7, loc="upper right")


def _bode(ax_m, ax_p, ax_c, f: AxisFit) -> None:
    tr = f.traces
    for ax, yl in ((ax_m, "|H| [dB re 1 rad/s per unit u]"), (ax_p, "phase H [deg]"),
                   (ax_c, "coherence [-]")):
        ax.set_xscale("log")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(yl)
    ax_m.set_title(f"{f.axis}: H(f) = omega / u", fontsize=9)
    if tr is None or f.excitation is None:
        return
    b0, b1 = f.excitation.band_hz
    lo, hi = max(f.fit_band_hz[0], 0.5 * b0), min(f.fit_band_hz[1], 1.5 * b1)
    m = (tr.f_hz >= max(lo, 1e-6)) & (tr.f_hz <= hi)
    fm = tr.f_hz[m]
    src = "S_ra omega / S_ra u" if tr.has_reference else "S_u omega / S_uu"
    ph = np.degrees(np.unwrap(np.angle(tr.h_meas[m])))
    model = f.model
    if model is not None and len(fm):
        fg = np.geomspace(fm[0], fm[-1], 300)
        hm = model.frequency_response(fg)
        ph_m = np.degrees(np.unwrap(np.angle(hm)))
        # the measured phase is known modulo 360 deg: put it on the model's branch in the band
        k = int(np.argmin(np.abs(fm - math.sqrt(b0 * b1))))
        ph += 360.0 * np.round((np.interp(fm[k], fg, ph_m) - ph[k]) / 360.0)
        ax_m.plot(fg, 20 * np.log10(np.abs(hm)), lw=1.0, label="model", zorder=3)
        ax_p.plot(fg, ph_m, lw=1.0, label="model", zorder=3)
    ax_m.plot(fm, 20 * np.log10(np.abs(tr.h_meas[m])), ".", ms=2, label=f"measured {src}")
    ax_p.plot(fm, ph, ".", ms=2, label="measured")
    ax_c.plot(fm, tr.coherence[m], ".", ms=2)
    ax_c.axhline(MIN_COHERENCE, color="grey", lw=0.8, ls=":")
    ax_c.set_ylim(0.0, 1.05)
    for ax in (ax_m, ax_p, ax_c):
        ax.axvspan(b0, b1, color="0.9", zorder=0)
    ax_m.legend(fontsize=7)
    ax_c.set_title(f"coherence, median {f.excitation.coherence:.2f} over {b0:.2g}-{b1:.3g} Hz",
                   fontsize=8)
