"""One answered tick as the companion logs it: the tick CSV's columns and rows, in memory too.

:func:`csv_columns` names the columns of ``mavaug connect --csv`` (the scheme of
:mod:`mavaug.columns`, docs/LOGS.md), :class:`TickLog` is one answered tick and its row,
:class:`Recorder` keeps the ticks in memory (the demo, the pipe, tests).
"""

from __future__ import annotations

from dataclasses import dataclass

from mavaug.columns import companion_columns

def csv_columns(estimate_names, n_motors_esc: int | None) -> list:
    """The columns of the tick CSV: :meth:`TickLog.csv_row` fills them in this order.

    The scheme is :mod:`mavaug.columns` (docs/LOGS.md): ``omega_<axis>_rad_s``,
    ``u_b_<axis>_nm``, ``u_a_<axis>_nm``, each estimate as ``<name>_<axis>[_<unit>]``.

    Parameters
    ----------
    estimate_names : iterable of str
        The law's estimates (one vector of 3 each).
    n_motors_esc : int, optional
        Motors of the DroneCAN ESC listener, or None without one.

    Returns
    -------
    list of str
    """
    return companion_columns(estimate_names, n_motors_esc)


@dataclass(slots=True)
class TickLog:
    """One answered tick: what the runner logs (vectors are roll / pitch / yaw tuples)."""

    time_usec: int
    omega_rad_s: tuple
    u_b_nm: tuple
    u_a_nm: tuple
    euler_rad: tuple
    engaged: bool
    gain: float
    stale: bool
    fault: bool
    stale_events: int
    estimates: dict          # name -> 3 floats, the law's estimates after the step
    esc: dict | None         # the ESC listener's status(), or None without one

    def csv_row(self, latency_us: float) -> list:
        """The values of :func:`csv_columns`, with the receive-to-send ``latency_us``.

        Parameters
        ----------
        latency_us : float
            Receive-to-send latency, us.

        Returns
        -------
        list
            One value per column (times us and s, rates rad/s, torques N m, angles rad).
        """
        t_us = self.time_usec
        row = [t_us, t_us * 1e-6, latency_us, *self.omega_rad_s, *self.u_b_nm, *self.u_a_nm,
               *self.euler_rad, 1 if self.engaged else 0, self.gain, 1 if self.stale else 0,
               1 if self.fault else 0, self.stale_events]
        for v in self.estimates.values():
            row += v
        es = self.esc
        if es is not None:
            row += [*es["d_hat_pct"], es["faulty_motor"] or 0]
        return row


class Recorder:
    """Per-tick records kept in memory (for the demo and tests): lists of floats / tuples."""

    def __init__(self):
        self.time_usec, self.omega, self.u_b, self.u_a, self.euler = [], [], [], [], []
        self.gain, self.estimates = [], {}

    def add(self, tick: TickLog) -> None:
        """Append one tick.

        Parameters
        ----------
        tick : TickLog
            The tick's record.
        """
        self.time_usec.append(tick.time_usec)
        self.omega.append(tick.omega_rad_s)
        self.u_b.append(tick.u_b_nm)
        self.u_a.append(tick.u_a_nm)
        self.euler.append(tick.euler_rad)
        self.gain.append(tick.gain)
        for k, v in tick.estimates.items():
            self.estimates.setdefault(k, []).append(v)
