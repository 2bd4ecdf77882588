"""Benchmark of the in-process plant loop: prints microseconds per control tick and ticks/s.

Runs ``sense() + advance()`` of :class:`sitl_plant.sim.Plant` with the default vehicle
(500 Hz control, 2000 Hz physics) in pitch and attitude mode, with sensor noise on and a
pulse-wave reference, plus the same loop with a stand-in law of about 5 us per tick.
Not a timed test: it prints figures.

Usage: ``.venv/bin/python benchmarks/bench_plant.py [seconds_of_sim]``
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from mavaug.config import EventConfig, ReferenceConfig, ScenarioConfig, SensorConfig, VehicleConfig
from sitl_plant.sim import Plant

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support
from support.calibration import calibration_ns  # noqa: E402


def _fake_law_us(target_us: float):
    """A pure-Python callable that burns about ``target_us`` per call (stand-in for a law step)."""
    n = [50]

    def law(omega, u_b):
        acc = 0.0
        for _ in range(n[0]):
            acc = acc * 0.999 + omega[1] * 1e-9
        return (0.0, acc, 0.0)

    t0 = time.perf_counter()
    for _ in range(2000):
        law((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    per = (time.perf_counter() - t0) / 2000 / n[0]
    n[0] = max(1, int(target_us * 1e-6 / per))
    t0 = time.perf_counter()
    for _ in range(2000):
        law((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return law, (time.perf_counter() - t0) / 2000 * 1e6


def run(mode: str, ticks: int, law=None) -> float:
    """Microseconds per control tick of ``ticks`` ticks in ``mode``."""
    vehicle = dataclasses.replace(VehicleConfig(), mode=mode,
                                  sensors=SensorConfig(gyro_noise_rad_s=0.01,
                                                       attitude_noise_rad=0.002))
    scen = ScenarioConfig(duration_s=3600.0,
                          reference=ReferenceConfig(kind="pulse", amplitude_deg=30.0, start_s=1.0,
                                                    period_s=10.0),
                          events=(EventConfig(t_s=7.0, kind="load", arm=3, mass_kg=0.5),))
    plant = Plant(vehicle, scen)
    u_a = (0.0, 0.0, 0.0)
    t0 = time.perf_counter()
    if law is None:
        for _ in range(ticks):
            plant.sense()
            plant.advance(u_a)
    else:
        for _ in range(ticks):
            tel = plant.sense()
            u_a = law(tel.omega_rad_s, tel.u_b_nm)
            plant.advance(u_a)
    return (time.perf_counter() - t0) / ticks * 1e6


def main() -> None:
    sim_s = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    ticks = int(sim_s * VehicleConfig().control_rate_hz)
    law, law_us = _fake_law_us(5.0)
    print(f"calibration: {calibration_ns():.1f} ns per plain-float loop iteration")
    print(f"{ticks} control ticks (500 Hz control, 2000 Hz physics, noise on, pulse reference)")
    for mode in ("pitch", "attitude"):
        us = run(mode, ticks)
        us_law = run(mode, ticks, law)
        print(f"{mode:9s} plant sense+advance: {us:6.1f} us/tick  {1e6 / us:8.0f} ticks/s | "
              f"with a {law_us:.1f} us law: {us_law:6.1f} us/tick  {1e6 / us_law:8.0f} ticks/s")


if __name__ == "__main__":
    main()
