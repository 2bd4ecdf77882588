"""Pure adaptive-law math: projection, the actuator model G(s), L1 (Eqs. 29-37), MRAC, off.

No I/O, no clock, no logging, no pymavlink here (a test enforces it). One step function per law:
``state, out = law.step(state, LawInput(...), dt_s)``; ``law.initial_state()`` is the explicit reset.
"""

from __future__ import annotations

from mavaug.laws.l1 import ESTIMATES, L1Law, L1Params, L1State
from mavaug.laws.off import OffLaw
from mavaug.laws.types import LawInput, LawOutput, Vec3

__all__ = ["ESTIMATES", "L1Law", "L1Params", "L1State", "LawInput", "LawOutput", "OffLaw",
           "Vec3", "make_law", "l1_params"]


def l1_params(law, vehicle) -> L1Params:
    """Derive :class:`L1Params` from a ``LawConfig`` and a ``VehicleConfig``.

    The nominal inertia and damping default to the vehicle's; alpha3 starts at its nominal value
    -H0 (Eq. 14) with its bounds taken relative to it; every other estimate starts at 0 (lambda
    at 1), the values of a plant that matches its nominal model.
    """
    inertia = law.inertia_kg_m2 or vehicle.inertia_kg_m2
    damping = law.damping_nm_s_rad or vehicle.damping_nm_s_rad
    ixx, iyy, izz = inertia
    h0 = (izz - iyy, ixx - izz, iyy - ixx)
    a3_nom = tuple(-h for h in h0)
    b = law.bounds
    g = law.gamma

    def span(pair, centre=(0.0, 0.0, 0.0)):
        return tuple(c + pair[0] for c in centre), tuple(c + pair[1] for c in centre)

    bounds = [span(b.alpha1_nm_s_rad), span(b.alpha2), span(b.alpha3_kg_m2, a3_nom),
              span(b.lam), span(b.sigma_nm)]
    init = [(0.0,) * 3, (0.0,) * 3, a3_nom, (1.0,) * 3, (0.0,) * 3]
    # a start value outside a bound starts on the bound
    init = [tuple(min(max(v, lo), hi) for v, lo, hi in zip(iv, bd[0], bd[1]))
            for iv, bd in zip(init, bounds)]
    return L1Params(
        k0=tuple(1.0 / i for i in inertia), a0=tuple(damping),
        l_gain_1_s=law.l_gain_1_s, k_filter_1_s=law.k_filter_1_s, eps=law.eps,
        gamma=(g.alpha1, g.alpha2, g.alpha3, g.lam, g.sigma),
        lo=tuple(bd[0] for bd in bounds), hi=tuple(bd[1] for bd in bounds), init=tuple(init),
        actuator_lag_s=law.actuator_lag_s, actuator_delay_s=law.actuator_delay_s,
        u_limit_nm=tuple(vehicle.torque_limit_nm), direct=(law.kind == "mrac"))


def make_law(law, vehicle):
    """The law named by ``law.kind`` (l1 | mrac | off) for ``vehicle``."""
    if law.kind == "off":
        return OffLaw()
    return L1Law(l1_params(law, vehicle))
