"""The off law's kernel entry: no law step (u_a = 0), so the batch core flies the baseline and
the augmenter alone (mavaug/campaign/kernel.py, code 0). Registered with the law in
mavaug/laws/registry.py.
"""

from __future__ import annotations

import numpy as np

from mavaug.laws.off import OffLaw

#: the code of "no law step" in mavaug.campaign.kernel.fly
CODE = 0


def usable(law) -> str | None:
    """None for the off law's own step, else why not (one phrase).

    Parameters
    ----------
    law : Law
        The law the batch core would fly.

    Returns
    -------
    str or None
        None, or the reason (the law is not the plain OffLaw).
    """
    if not isinstance(law, OffLaw) or type(law).step is not OffLaw.step:
        return f"{type(law).__name__} is not OffLaw's step"
    return None


def estimate_names(law) -> tuple[str, ...]:
    """None recorded.

    Parameters
    ----------
    law : Law
        The law.

    Returns
    -------
    tuple of str
        The names.
    """
    return ()


def pack(law) -> tuple[np.ndarray, np.ndarray]:
    """Zeros of the L1 kernel's shapes (mavaug/laws/l1_kernel.py): nothing is read.

    Parameters
    ----------
    law : Law
        The law.

    Returns
    -------
    LP, LA : numpy.ndarray
        The per-estimate and per-axis parameters, and the scalars.
    """
    return np.zeros((6, 5, 3)), np.zeros(18)
