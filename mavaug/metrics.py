"""The paper's indicators (Sec. 5 and 6), on sampled signals.

Definitions (docs/DESIGN.md §6):

- reaction time: from t0 to the peak of |theta - theta_desired| in [t0, t0 + window], s
- maximum error: that peak, deg
- average error: mean |theta - theta_desired| over [t0, t0 + window], deg
- sup e: sup |omega_hat - omega| over the run after start-up, rad/s
- MSE: mean (theta - theta_ref)^2 over the run, deg^2 (the paper's Sec. 6 numbers are deg^2)
- control energy: ||M||_2 = sqrt(integral M^2 dt), N m s^(1/2)

All inputs are numpy arrays sampled at the control ticks; angles in rad, converted here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

RAD2DEG = 180.0 / np.pi


@dataclass(frozen=True)
class Row:
    """One row of the paper's Tables 1-2."""

    reaction_s: float
    max_error_deg: float
    avg_error_deg: float

    def as_dict(self) -> dict:
        """The row as plain types.

        Returns
        -------
        dict
            ``reaction_s`` (s), ``max_error_deg`` and ``avg_error_deg`` (deg).
        """
        return asdict(self)


def indicators(t_s: np.ndarray, theta_rad: np.ndarray, theta_desired_rad: np.ndarray,
               t0_s: float, window_s: float = 3.0) -> Row:
    """Reaction time, maximum error and average error after a disturbance at ``t0_s``.

    Parameters
    ----------
    t_s : array
        Sample times, s.
    theta_rad, theta_desired_rad : array
        The run's attitude and the desired response (same scenario, no disturbance, no
        adaptation), rad, same length as ``t_s``.
    t0_s : float
        Disturbance time t0, s.
    window_s : float
        Length of the window after t0, s.

    Returns
    -------
    Row
        The reaction time (s), the maximum error and the average error (deg).

    Raises
    ------
    ValueError
        No sample lies in [t0_s, t0_s + window_s].
    """
    mask = (t_s >= t0_s) & (t_s <= t0_s + window_s)
    if not mask.any():
        raise ValueError(f"indicator window [{t0_s}, {t0_s + window_s}] s holds no samples")
    err = np.abs(theta_rad[mask] - theta_desired_rad[mask]) * RAD2DEG
    k = int(np.argmax(err))
    return Row(reaction_s=float(t_s[mask][k] - t0_s), max_error_deg=float(err[k]),
               avg_error_deg=float(err.mean()))


def sup_abs(t_s: np.ndarray, x: np.ndarray, after_s: float) -> float:
    """sup |x| over t >= after_s (x may be 1-D or (n, 3)).

    Parameters
    ----------
    t_s : array, shape (n,)
        Sample times, s.
    x : array, shape (n,) or (n, 3)
        The signal, any unit.
    after_s : float
        Start of the span, s.

    Returns
    -------
    float
        sup |x| in x's unit; 0 when no sample lies at or after ``after_s``.
    """
    m = t_s >= after_s
    return float(np.max(np.abs(x[m]))) if m.any() else 0.0


def mse_deg2(theta_rad: np.ndarray, ref_rad: np.ndarray) -> float:
    """Mean squared error of theta against ref, deg^2.

    Parameters
    ----------
    theta_rad, ref_rad : array
        The attitude and its reference, rad, same shape.

    Returns
    -------
    float
        mean (theta - ref)^2, deg^2.
    """
    d = (theta_rad - ref_rad) * RAD2DEG
    return float(np.mean(d * d))


def energy(t_s: np.ndarray, m_nm: np.ndarray) -> float:
    """||M||_2 = sqrt(integral M^2 dt) with the rectangle rule on the control ticks.

    Parameters
    ----------
    t_s : array, shape (n,)
        The control ticks, s (each sample held until the next; the last for the one before).
    m_nm : array, shape (n,)
        The torque M, N m.

    Returns
    -------
    float
        ||M||_2, N m s^(1/2).
    """
    dt = np.diff(t_s, append=t_s[-1] + (t_s[-1] - t_s[-2] if len(t_s) > 1 else 0.0))
    return float(np.sqrt(np.sum(m_nm * m_nm * dt)))
