"""Chirp flights of the bundled SITL: data with a known truth for :func:`mavaug.identify.identify`.

The vehicle (``sitl_plant.sim.Plant``, 3-DOF: ``mode = "attitude"``, ``frame = "x"``, its
baseline flying level, gyro noise on) gets a logarithmic chirp (``scipy.signal.chirp``) added to
u_b as u_a on one axis at a time, each axis for ``duration_s`` with a quiet gap between, as a
system-identification manoeuvre over MAVLink would fly it. The log carries the saturated command
u = sat(u_b + u_a) over the torque limit, the measured (noisy) gyro and the applied u_a: what
the vehicle's ``--csv`` and a tlog hold. The truth to compare with is the vehicle config:
b = torque_limit / inertia, a = damping / inertia, tau = motors.lag_s, T = input_delay_s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy import signal

from mavaug.config import VehicleConfig
from mavaug.flightlogs import FlightLog
from sitl_plant.sim import Plant

#: the SITL vehicle's --csv columns (sitl_plant.session.TICK_COLUMNS), as :attr:`ChirpFlight.rows`
from sitl_plant.session import TICK_COLUMNS  # noqa: E402

TAPER_S = 0.5


def chirp_excitation(t_s, f0_hz: float = 0.5, f1_hz: float = 15.0) -> np.ndarray:
    """A unit logarithmic chirp from ``f0_hz`` to ``f1_hz`` over ``t_s`` (from 0), faded in and
    out over :data:`TAPER_S` (a raised cosine) so that it starts and ends at zero.

    Parameters
    ----------
    t_s : array_like, shape (n,)
        Sample times, s (increasing).
    f0_hz, f1_hz : float
        The start and end frequency, Hz.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The chirp, in [-1, 1].
    """
    t = np.asarray(t_s, float)
    t = t - t[0]
    span = t[-1] if len(t) > 1 else 1.0
    x = signal.chirp(t, f0_hz, span, f1_hz, method="logarithmic", phi=-90.0)
    fade = np.clip(np.minimum(t, span - t) / TAPER_S, 0.0, 1.0)
    return x * 0.5 * (1.0 - np.cos(np.pi * fade))


def sysid_vehicle(vehicle: VehicleConfig, gyro_noise_rad_s: float = 0.005,
                  seed: int = 1) -> VehicleConfig:
    """``vehicle`` as the 3-DOF x-frame SITL with gyro noise (``mode``, ``frame``, sensors).

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle.
    gyro_noise_rad_s : float
        The gyro noise sigma, rad/s.
    seed : int
        The sensors' noise seed.

    Returns
    -------
    VehicleConfig
        The vehicle in ``mode = "attitude"``, ``frame = "x"``, with that noise.
    """
    return dataclasses.replace(vehicle, mode="attitude", frame="x",
                               sensors=dataclasses.replace(vehicle.sensors,
                                                           gyro_noise_rad_s=gyro_noise_rad_s,
                                                           seed=seed))


@dataclass
class ChirpFlight:
    """One chirp flight: the log to fit, the SITL's per-tick rows and the vehicle flown."""

    log: FlightLog
    rows: np.ndarray
    vehicle: VehicleConfig
    #: (axis, start s, end s) of each chirp
    chirps: list


def truth(vehicle: VehicleConfig) -> dict:
    """The vehicle's rate-loop model per axis: b, a, tau_s, delay_s, inertia, damping.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle flown.

    Returns
    -------
    dict
        Axis name -> ``b`` (rad/s^2), ``a`` (1/s), ``tau_s``, ``delay_s`` (s), ``inertia_kg_m2``
        and ``damping_nm_s_rad``.
    """
    out = {}
    for i, axis in enumerate(("roll", "pitch", "yaw")):
        inertia = vehicle.inertia_kg_m2[i]
        out[axis] = {"b": vehicle.torque_limit_nm[i] / inertia,
                     "a": vehicle.damping_nm_s_rad[i] / inertia,
                     "tau_s": vehicle.motors.lag_s, "delay_s": vehicle.input_delay_s,
                     "inertia_kg_m2": inertia, "damping_nm_s_rad": vehicle.damping_nm_s_rad[i]}
    return out


def fly_chirps(vehicle: VehicleConfig, axes=(0, 1, 2), duration_s: float = 60.0,
               amplitude_frac: float = 0.15, f0_hz: float = 0.5, f1_hz: float = 15.0,
               gap_s: float = 2.0, source: str = "sitl chirp") -> ChirpFlight:
    """Fly a chirp on each of ``axes`` in turn, in-process (no wire).

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle as flown (pass it through :func:`sysid_vehicle` for the 3-DOF frame and the
        noise).
    axes : sequence of int
        0 roll, 1 pitch, 2 yaw, in the order flown.
    duration_s : float
        Each chirp's length, s.
    amplitude_frac : float
        The chirp's amplitude as a fraction of the axis's torque limit.
    f0_hz, f1_hz : float
        The chirp's start and end frequency, Hz.
    gap_s : float
        Quiet time before the first chirp, between chirps and after the last, s.
    source : str
        The log's :attr:`FlightLog.source`.

    Returns
    -------
    ChirpFlight
        The log to fit, the SITL's per-tick rows, the vehicle and each chirp's (axis, start s,
        end s).
    """
    plant = Plant(vehicle)
    dt = plant.dt_s
    lim = np.asarray(vehicle.torque_limit_nm, float)
    n_gap = int(round(gap_s / dt))
    n_chirp = int(round(duration_s / dt))
    ua = np.zeros((n_gap + len(axes) * (n_chirp + n_gap), 3))
    chirps = []
    k0 = n_gap
    unit = chirp_excitation(np.arange(n_chirp) * dt, f0_hz, f1_hz)
    for ax in axes:
        ua[k0:k0 + n_chirp, ax] = amplitude_frac * lim[ax] * unit
        chirps.append((int(ax), k0 * dt, (k0 + n_chirp) * dt))
        k0 += n_chirp + n_gap
    n = len(ua)
    rows = np.empty((n, len(TICK_COLUMNS)))
    for k in range(n):
        tel = plant.sense()
        tr = plant.truth
        a = ua[k]
        info = plant.advance((a[0], a[1], a[2]))
        rows[k] = (tel.tick, tel.time_s, *tr.euler_rad, *tel.ref_euler_rad, *tel.omega_rad_s,
                   *tel.u_b_nm, *info.u_a_applied_nm, *info.u_cmd_nm, 1.0, tel.time_s)
    col = {c: i for i, c in enumerate(TICK_COLUMNS)}

    def cols(*names):
        return np.column_stack([rows[:, col[c]] for c in names])

    t = rows[:, col["t_s"]]
    log = FlightLog(t_s=t, u_norm=cols("u_cmd_roll_nm", "u_cmd_pitch_nm", "u_cmd_yaw_nm") / lim,
                    omega_rad_s=cols("omega_roll_rad_s", "omega_pitch_rad_s", "omega_yaw_rad_s"),
                    rate_hz=vehicle.control_rate_hz, source=source, kind="sitl",
                    torque_limit_nm=tuple(float(x) for x in lim),
                    u_ref_norm=cols("u_a_roll_nm", "u_a_pitch_nm", "u_a_yaw_nm") / lim,
                    streams={"torque": "u_cmd (saturated u_b + u_a) / torque limit",
                             "rate": "the SITL's gyro (noisy)"})
    return ChirpFlight(log=log, rows=rows, vehicle=vehicle, chirps=chirps)


def validation_table(paths, duration_s: float = 60.0, amplitude_frac: float = 0.15,
                     gyro_noise_rad_s: float = 0.005) -> str:
    """Fly :func:`fly_chirps` on each vehicle file and tabulate truth against identified
    (``python -m mavaug.identify.synthetic [VEHICLE.toml ...]`` prints it; docs/IDENTIFY.md).

    Parameters
    ----------
    paths : iterable of str
        Vehicle files.
    duration_s : float
        Each chirp's length, s.
    amplitude_frac : float
        The chirp's amplitude as a fraction of the torque limit.
    gyro_noise_rad_s : float
        The gyro noise sigma, rad/s.

    Returns
    -------
    str
        The markdown table, one row per vehicle and axis.
    """
    from mavaug.config import load_vehicle
    from mavaug.identify.result import identify

    head = (f"chirp 0.5-15 Hz, {100 * amplitude_frac:g} % of the torque limit, {duration_s:g} s "
            f"per axis; gyro noise {gyro_noise_rad_s:g} rad/s; 3-DOF x-frame SITL")
    lines = [head, "| vehicle | axis | inertia kg m^2: truth / identified [95 %] | error | "
             "lag ms: truth / identified [95 %] | error | delay ms: truth / identified | "
             "a 1/s: truth / identified | held-out VAF | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for path in paths:
        vehicle = sysid_vehicle(load_vehicle(path), gyro_noise_rad_s=gyro_noise_rad_s)
        flight = fly_chirps(vehicle, duration_s=duration_s, amplitude_frac=amplitude_frac)
        ident = identify(flight.log)
        tr = truth(vehicle)
        for i, fit in enumerate(ident.axes):
            t = tr[fit.axis]
            inertia = ident.inertia_kg_m2(i)
            if inertia is None:
                lines.append(f"| {path} | {fit.axis} | no fit: {'; '.join(fit.reasons)} |")
                continue
            lag, td = fit.tau_s, fit.delay_s
            lines.append(
                f"| {path} | {fit.axis} | {t['inertia_kg_m2']:.4g} / {inertia.value:.4g} "
                f"[{inertia.lo:.4g}, {inertia.hi:.4g}] | "
                f"{100 * (inertia.value / t['inertia_kg_m2'] - 1):+.2f} % | "
                f"{1e3 * t['tau_s']:.3g} / {1e3 * lag.value:.2f} [{1e3 * lag.lo:.2f}, "
                f"{1e3 * lag.hi:.2f}] | {100 * (lag.value / t['tau_s'] - 1):+.1f} % | "
                f"{1e3 * t['delay_s']:.3g} / {1e3 * td.value:.2f} | {t['a']:.3g} / "
                f"{fit.a.value:.3g} | {100 * fit.vaf_heldout:.1f} % | "
                f"{'model' if fit.ok else 'refused'} |")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - a command for the docs' table
    import sys

    print(validation_table(sys.argv[1:] or ["configs/vehicle.toml"]))
