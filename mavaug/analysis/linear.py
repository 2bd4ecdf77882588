"""Linear pitch-loop analysis of the baseline, and the paper's "minimum phase-margin case".

Loop broken at the plant input, per axis (rad, N m, s):

=========  =============================================================  ==========
symbol     meaning                                                        unit
=========  =============================================================  ==========
P(s)       1 / (I s^2 - A s): torque to angle                             rad/(N m)
G(s)       e^{-s (t_d + T/2)} / (tau s + 1): motor lag, delay, ZOH (T/2)  -
C(s)       (k_p + k_i / s)(k_att + s) + k_d s^2: attitude P -> rate PID   N m/rad
           (any baseline kind: :func:`baseline_gains`)
L(s)       C(s) G(s) P(s)                                                 -
=========  =============================================================  ==========

The phase margin is 180 deg + arg L at the gain crossover |L(j w_c)| = 1: python-control's
``stability_margins`` on L(s) with the delay as its Pade approximant (order 6, exact to far
below 1e-6 at the crossover), which solves |L(j w)| = 1 on the polynomials.
The paper reports the L1 delay margin also for the case in which the phase margin phi_m is
minimised; it does not say over what set. Ours is the grid UNCERTAINTY_GRID (inertia scaled by
0.9..1.1, motor lag by 1..1.5: the test-bed's plausible spread); the case is the vehicle of that
grid whose baseline loop has the smallest phase margin.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavaug.config import VehicleConfig

#: order of the Pade approximant of the delay
PADE = 6


def pade(delay_s: float, order: int = PADE) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the [order/order] Pade approximant of e^{-s delay_s}, highest power first.

    Parameters
    ----------
    delay_s : float
        The delay, s (<= 0: no delay, 1 / 1).
    order : int
        Degree of both polynomials.

    Returns
    -------
    num, den : numpy.ndarray
        python-control's ``control.pade(delay_s, order)``, den[0] = 1.
    """
    if delay_s <= 0.0:
        return np.array([1.0]), np.array([1.0])
    num, den = _control_pade()(delay_s, order)
    return np.asarray(num, dtype=float), np.asarray(den, dtype=float)


@functools.cache
def _control_pade():
    """python-control's ``pade``, from its own module ``control/delay.py`` loaded alone.

    That module imports nothing; the package's ``__init__`` imports all of python-control,
    scipy.signal and matplotlib's setup, about 0.8 s here, and the preflight of every
    ``mavaug connect`` needs only this function. Falls back to ``import control`` where the
    module is not a file of its own."""
    spec = importlib.util.find_spec("control")
    where = spec.submodule_search_locations if spec else None
    path = Path(where[0]) / "delay.py" if where else None
    if path is None or not path.is_file():
        import control

        return control.pade
    one = importlib.util.spec_from_file_location("mavaug_control_delay", path)
    mod = importlib.util.module_from_spec(one)
    one.loader.exec_module(mod)
    return mod.pade


UNCERTAINTY_GRID = {"inertia_scale": (0.9, 1.0, 1.1), "motor_lag_scale": (1.0, 1.25, 1.5)}


@dataclass(frozen=True)
class BaselineGains:
    """One axis of the baseline, linearised about a set point, in the rate domain: u_b =
    -R_PID(s) omega for omega_r = 0 with R_PID(s) = (kp + ki / s)(1 + katt / s) + kd s /
    (tf_s s + 1). Units: kp N m s/rad, ki N m/rad, katt 1/s, kd N m s^2/rad, tf_s s."""

    kp: float
    ki: float
    katt: float
    kd: float
    tf_s: float


def baseline_gains(baseline, axis: int = 1) -> BaselineGains:
    """:class:`BaselineGains` of ``axis`` for a BaselineConfig of any ``kind``
    (sitl_plant/baseline.py, sitl_plant/baseline_geometric.py):

    - ``pid``: the cascade attitude P -> rate PID as configured;
    - ``pd``: the same with ki = 0 (its ``rate_i_nm_rad`` is not flown);
    - ``geometric``: u_b = -k_R e_R - k_Omega Omega (+ Omega x J Omega, second order at a set
      point), e_R = the attitude error: R_PID = k_Omega + k_R / s, i.e. kp = k_Omega,
      ki = k_R, katt = kd = 0.

    Parameters
    ----------
    baseline : BaselineConfig
        The vehicle's ``baseline`` table (its ``kind``; "pid" when it has none).
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    BaselineGains
        kp (N m s/rad), ki (N m/rad), katt (1/s), kd (N m s^2/rad) and tf_s (s) of ``axis``.
    """
    kind = getattr(baseline, "kind", "pid")
    if kind == "geometric":
        return BaselineGains(kp=baseline.geometric_komega_nm_s_rad[axis],
                             ki=baseline.geometric_kr_nm_rad[axis], katt=0.0, kd=0.0,
                             tf_s=baseline.d_filter_s)
    return BaselineGains(kp=baseline.rate_p_nm_s_rad[axis],
                         ki=0.0 if kind == "pd" else baseline.rate_i_nm_rad[axis],
                         katt=baseline.attitude_p_1_s[axis], kd=baseline.rate_d_nm_s2_rad[axis],
                         tf_s=baseline.d_filter_s)


def loop_tf(vehicle: VehicleConfig, axis: int = 1):
    """L(s) = C(s) G(s) P(s) of the module docstring on ``axis``, the delay as its Pade
    approximant (:func:`pade`, order PADE = 6).

    Parameters
    ----------
    vehicle : VehicleConfig
        Inertia (kg m^2), damping (N m s/rad), motor lag and input delay (s), control rate (Hz)
        and the baseline (any kind, :func:`baseline_gains`).
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    control.TransferFunction
        The loop broken at the plant input (dimensionless).
    """
    import control


    bg = baseline_gains(vehicle.baseline, axis)
    s = control.tf("s")
    td = vehicle.input_delay_s + 0.5 / vehicle.control_rate_hz
    c = (bg.kp + bg.ki / s) * (bg.katt + s) + bg.kd * s * s
    g = control.tf(*pade(td)) / (vehicle.motors.lag_s * s + 1.0)
    p = 1.0 / (vehicle.inertia_kg_m2[axis] * s * s - vehicle.damping_nm_s_rad[axis] * s)
    return c * g * p


def phase_margin(vehicle: VehicleConfig, axis: int = 1) -> tuple[float, float]:
    """Baseline phase margin (deg) and gain-crossover frequency (rad/s) on ``axis``.

    python-control's ``stability_margins`` on :func:`loop_tf` (|L(j w)| = 1 solved on the
    polynomials); of several gain crossovers, the first (lowest) one.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle and its baseline (any kind, :func:`baseline_gains`).
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    phase_margin_deg : float
        The phase margin at the first gain crossover, deg.
    crossover_rad_s : float
        That crossover's frequency, rad/s.

    Raises
    ------
    ValueError
        The loop has no gain crossover.
    """
    import control

    _, pm, _, _, wc, _ = control.stability_margins(loop_tf(vehicle, axis), returnall=True)
    if not np.size(wc):      # the crossovers come in rising order
        raise ValueError(f"axis {axis}: the baseline loop has no gain crossover")
    return float(pm[0]), float(wc[0])


def linear_delay_margin_s(vehicle: VehicleConfig, axis: int = 1,
                          extra_inertia_kg_m2: float = 0.0) -> float:
    """The baseline's extra input delay at which the linear loop loses its phase margin, s:
    phi_m (rad) / w_c, with ``extra_inertia_kg_m2`` added on ``axis`` (a load's, for the loop
    after the load event).

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle and its baseline.
    axis : int
        0, 1, 2: roll, pitch, yaw.
    extra_inertia_kg_m2 : float
        Inertia added on ``axis``, kg m^2.

    Returns
    -------
    float
        The margin, s.

    Raises
    ------
    ValueError
        The loop has no gain crossover.
    """
    if extra_inertia_kg_m2:
        inertia = list(vehicle.inertia_kg_m2)
        inertia[axis] += extra_inertia_kg_m2
        vehicle = dataclasses.replace(vehicle, inertia_kg_m2=tuple(inertia))
    pm, wc = phase_margin(vehicle, axis)
    return float(np.radians(pm) / wc)


def final_load_inertia_kg_m2(scenario) -> float:
    """Pitch inertia the scenario's load events leave on the test-bed at the end of the run,
    kg m^2: sum m_i x_i^2 over the arms (a ``clear`` event removes every load; the same
    geometry as the plant's, sitl_plant/faults.py).

    Parameters
    ----------
    scenario : Scenario
        The scenario (its vehicle's frame and arm, its events).

    Returns
    -------
    float
        The loads' pitch inertia, kg m^2.
    """
    from sitl_plant.faults import pitch_load_inertia_kg_m2
    from sitl_plant.mixer import frame_geometry

    v = scenario.vehicle
    arms, _ = frame_geometry(v.frame, v.arm_length_m)
    load = [0.0] * len(arms)
    for e in sorted(scenario.config.events, key=lambda e: e.t_s):
        if e.kind == "load" and 1 <= e.arm <= len(arms):
            load[e.arm - 1] += e.mass_kg
        elif e.kind == "clear":
            load = [0.0] * len(arms)
    return pitch_load_inertia_kg_m2(arms, load, v.com_offset_m)


def min_phase_margin_vehicle(vehicle: VehicleConfig, axis: int = 1) -> VehicleConfig:
    """The vehicle of UNCERTAINTY_GRID whose baseline loop has the smallest phase margin.

    Parameters
    ----------
    vehicle : VehicleConfig
        The nominal vehicle; its inertia and motor lag are scaled over the grid.
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    VehicleConfig
        The grid's vehicle of least phase margin.

    Raises
    ------
    ValueError
        A grid vehicle's loop has no gain crossover.
    """
    best = None
    for si, sl in itertools.product(UNCERTAINTY_GRID["inertia_scale"],
                                    UNCERTAINTY_GRID["motor_lag_scale"]):
        v = dataclasses.replace(
            vehicle, inertia_kg_m2=tuple(x * si for x in vehicle.inertia_kg_m2),
            motors=dataclasses.replace(vehicle.motors, lag_s=vehicle.motors.lag_s * sl))
        pm, _ = phase_margin(v, axis)
        if best is None or pm < best[0]:
            best = (pm, v)
    return best[1]
