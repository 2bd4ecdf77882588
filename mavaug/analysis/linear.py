"""Linear pitch-loop analysis of the baseline, and the paper's "minimum phase-margin case".

Loop broken at the plant input, per axis (rad, N m, s):

=========  =============================================================  ==========
symbol     meaning                                                        unit
=========  =============================================================  ==========
P(s)       1 / (I s^2 - A s): torque to angle                             rad/(N m)
G(s)       e^{-s (t_d + T/2)} / (tau s + 1): motor lag, delay, ZOH (T/2)  -
C(s)       (k_p + k_i / s)(k_att + s) + k_d s^2: attitude P -> rate PID   N m/rad
L(s)       C(s) G(s) P(s)                                                 -
=========  =============================================================  ==========

The phase margin is 180 deg + arg L at the gain crossover |L(j w_c)| = 1, found on a log grid.
The paper reports the L1 delay margin also for the case in which the phase margin phi_m is
minimised; it does not say over what set. Ours is the grid UNCERTAINTY_GRID (inertia scaled by
0.9..1.1, motor lag by 1..1.5: the test-bed's plausible spread); the case is the vehicle of that
grid whose baseline loop has the smallest phase margin.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from mavaug.config import VehicleConfig

UNCERTAINTY_GRID = {"inertia_scale": (0.9, 1.0, 1.1), "motor_lag_scale": (1.0, 1.25, 1.5)}


def phase_margin(vehicle: VehicleConfig, axis: int = 1) -> tuple[float, float]:
    """Baseline phase margin (deg) and gain-crossover frequency (rad/s) on ``axis``."""
    b = vehicle.baseline
    w = np.logspace(-2, 3, 20000)
    s = 1j * w
    i = vehicle.inertia_kg_m2[axis]
    a = vehicle.damping_nm_s_rad[axis]
    tau = vehicle.motors.lag_s
    td = vehicle.input_delay_s + 0.5 / vehicle.control_rate_hz
    p = 1.0 / (i * s * s - a * s)
    g = np.exp(-s * td) / (tau * s + 1.0)
    c = ((b.rate_p_nm_s_rad[axis] + b.rate_i_nm_rad[axis] / s) * (b.attitude_p_1_s[axis] + s)
         + b.rate_d_nm_s2_rad[axis] * s * s)
    loop = c * g * p
    mag = np.abs(loop)
    k = int(np.argmax(mag < 1.0))      # first crossing below unity gain
    ph = np.degrees(np.angle(loop[k]))
    pm = 180.0 + ph
    pm = (pm + 180.0) % 360.0 - 180.0
    return float(pm), float(w[k])


def linear_delay_margin_s(vehicle: VehicleConfig, axis: int = 1,
                          extra_inertia_kg_m2: float = 0.0) -> float:
    """The baseline's extra input delay at which the linear loop loses its phase margin, s:
    phi_m (rad) / w_c, with ``extra_inertia_kg_m2`` added on ``axis`` (a load's, for the loop
    after the load event)."""
    if extra_inertia_kg_m2:
        inertia = list(vehicle.inertia_kg_m2)
        inertia[axis] += extra_inertia_kg_m2
        vehicle = dataclasses.replace(vehicle, inertia_kg_m2=tuple(inertia))
    pm, wc = phase_margin(vehicle, axis)
    return float(np.radians(pm) / wc)


def final_load_inertia_kg_m2(scenario) -> float:
    """Pitch inertia the scenario's load events leave on the test-bed at the end of the run,
    kg m^2: sum m_i x_i^2 over the arms (a ``clear`` event removes every load; the same
    geometry as the plant's, sitl_plant/faults.py)."""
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
    """The vehicle of UNCERTAINTY_GRID whose baseline loop has the smallest phase margin."""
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
