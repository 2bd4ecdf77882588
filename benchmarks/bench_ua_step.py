"""The laws' own largest per-tick change of u_a, over the vehicle family and its faults.

For every vehicle of configs/vehicles/, baseline kind, law (l1, mrac) and fault (none, load,
thrust-loss) of :mod:`mavaug.family` (and the paper-load scenario), one in-process run
(:func:`mavaug.engine.run`, the family's scenario and step reference); the figure is
max_k max_i |u_a,i[k] - u_a,i[k-1]| / T_i, the largest change of u_a in one tick as a fraction
of the torque limit T_i. The vehicle's tracking bound (sitl_plant/ua_guard.py,
``ua_track_frac_per_s`` in sitl_plant/session.py) must sit above the largest of these
(docs/MAVLINK.md, "A bound on u_a, even unsigned").

    .venv/bin/python benchmarks/bench_ua_step.py
"""

from __future__ import annotations

import numpy as np

from mavaug import engine, family
from mavaug.config.vehicle import BASELINE_KINDS


def max_step_frac(vehicle_file, baseline: str, law: str, fault: str) -> float:
    """max over ticks and axes of |Delta u_a| / T (fraction of the torque limit per tick)."""
    path = family.vehicle_path(vehicle_file)
    v = family.family_vehicle(path, baseline)
    sc = family.family_scenario(path, v, fault)
    r = engine.run(sc, family.law_file_for(law), reference=family.REFERENCE)
    d = np.abs(np.diff(r.u_a_nm, axis=0)) / np.asarray(v.torque_limit_nm)[None, :]
    return float(d.max())


def main() -> None:
    worst: dict = {}
    print(f"{'vehicle':<12} {'baseline':<10} {'law':<5} {'fault':<12} max|du_a|/T per tick")
    for path in family.vehicle_files():
        for baseline in BASELINE_KINDS:
            for law in ("l1", "mrac"):
                for fault in family.FAULTS:
                    x = max_step_frac(path, baseline, law, fault)
                    key = (law, fault)
                    worst[key] = max(worst.get(key, 0.0), x)
                    print(f"{path.stem:<12} {baseline:<10} {law:<5} {fault:<12} {100 * x:7.3f} %",
                          flush=True)
    print("\nworst over the family (vehicles x baselines), % of the torque limit per tick")
    for (law, fault), x in sorted(worst.items()):
        print(f"{law:<5} {fault:<12} {100 * x:7.3f} %")
    from mavaug.config import law_for, load_scenario
    sc = load_scenario("paper-load")
    print("\npaper-load (its vehicle, its 0.5 kg load step), % of the torque limit per tick")
    for law in ("l1", "mrac"):
        r = engine.run(sc, law_for(law, sc))
        d = np.abs(np.diff(r.u_a_nm, axis=0)) / np.asarray(sc.vehicle.torque_limit_nm)[None, :]
        print(f"{law:<5} {100 * float(d.max()):7.3f} %")


if __name__ == "__main__":
    main()
