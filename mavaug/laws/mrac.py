"""Observer-based MRAC: direct augmentation with the L1 predictor (Lavretsky and Wise).

The predictor (Eq. 29) and the projected adaptive laws (Eqs. 33-37) are those of
:mod:`mavaug.laws.l1`, shared code and the same numbers; only the control law differs. Where L1
passes the cancelling torque u* through the low-pass C(s) (filter gain K, Eq. 32), MRAC applies
it directly: the estimated uncertainty is cancelled in the same step, with no filter.

==============  ==========================================================  ============
symbol          meaning                                                     unit
==============  ==========================================================  ============
lam             estimated input gain lambda                                 -
u*              -(alpha1 omega + alpha2 g_b + sigma + alpha3 f) / lam: the  N m
                torque that cancels the estimated uncertainty
u_a             augmentation torque, u_a = u* (clamped to the torque        N m
                limit, NaN replaced by 0)
==============  ==========================================================  ============

The other symbols (omega, g_b, f, alpha1..3, sigma, the gains Gamma) are those of the table in
:mod:`mavaug.laws.l1`.
"""

from __future__ import annotations

import dataclasses

from mavaug.laws.l1 import L1Law, L1Params


class MracLaw(L1Law):
    """Observer-based MRAC augmentation law: u_a = u* directly (see the module docstring).

    ``MracLaw.from_config(law_config, vehicle)`` (inherited) derives the parameters with
    :func:`mavaug.laws.l1.l1_params`, as for L1; the filter gain K is not used.

    Parameters
    ----------
    params : L1Params
        The derived parameters; ``direct`` is set whatever it holds.
    """

    def __init__(self, params: L1Params):
        super().__init__(dataclasses.replace(params, direct=True))
