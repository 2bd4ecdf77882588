"""Mixer: body torque + collective thrust <-> per-motor thrust <-> per-motor throttle.

Geometry, FRD body frame (x forward, y right, z down); a rotor at (x_i, y_i, 0) pushing with thrust
F_i along -z gives the moment ``(-y_i F_i, x_i F_i, s_i (k_Q / k_T) F_i)``. The 4 x 4 map
``B F = [F_total, tau_roll, tau_pitch, tau_yaw]`` has orthogonal rows for the plus and x frames, so
its inverse is ``B^T diag(1 / |row|^2)`` and the mixer is an exact inversion (no allocation).
Thrust goes to throttle by the exact inverse of the nominal throttle map: ``Omega = sqrt(F / k_T)``,
``T = (Omega - q) / m``, clipped to the throttle limits. So the nominal plant is linear in the
torque command; only d, saturation, motor lag and delay make it differ.

Numbering (docs/CONTRACTS.md):

- ``plus``: 1 right (+y), 2 front (+x), 3 rear (-x), 4 left (-y); spin sign s = +1 for 1, 4,
  -1 for 2, 3.
- ``x``: 1 front-right, 2 rear-left, 3 front-left, 4 rear-right (PX4); s = +1 for 1, 2 (CCW),
  -1 for 3, 4.

| symbol | name here        | meaning                              | unit        |
|--------|------------------|--------------------------------------|-------------|
| L      | arm_length_m     | arm length                           | m           |
| x_i,y_i| arm_xy_m         | arm tip positions                    | m           |
| s_i    | spin_sign        | yaw moment sign of rotor i           | -           |
| F_i    | thrust_n         | rotor thrust                         | N           |
| tau    | tau_nm           | body moment (roll, pitch, yaw)       | N m         |
"""

from __future__ import annotations

import math

from sitl_plant.motors import MotorParams

_SQRT1_2 = math.sqrt(0.5)


def frame_geometry(frame: str, arm_length_m: float):
    """Arm tip positions and spin signs of a quad frame.

    Parameters
    ----------
    frame : {"plus", "x"}
        Frame layout.
    arm_length_m : float
        Arm length.

    Returns
    -------
    (list of (float, float), list of float)
        ``(x_i, y_i)`` per arm/motor (1-based order) and the yaw spin sign per motor.
    """
    L = arm_length_m
    if frame == "plus":
        return [(0.0, L), (L, 0.0), (-L, 0.0), (0.0, -L)], [1.0, -1.0, -1.0, 1.0]
    if frame == "x":
        a = L * _SQRT1_2
        return [(a, a), (-a, -a), (a, -a), (-a, a)], [1.0, 1.0, -1.0, -1.0]
    raise ValueError(f"unknown frame {frame!r}; allowed: 'plus', 'x'")


class Mixer:
    """Exact inverse mixer of a quad frame.

    Parameters
    ----------
    frame : {"plus", "x"}
        Frame layout.
    arm_length_m : float
        Arm length.
    motor : MotorParams
        Motor constants (k_T, k_Q, throttle map and limits).
    pitch_only : bool
        Test-bed mode: only the pitch moment is mixed (roll and yaw commands ignored).
    """

    def __init__(self, frame: str, arm_length_m: float, motor: MotorParams,
                 pitch_only: bool = False):
        self.arm_xy_m, self.spin_sign = frame_geometry(frame, arm_length_m)
        self.motor = motor
        self.pitch_only = pitch_only
        self.n = len(self.arm_xy_m)
        c = motor.k_drag_nm_s2 / motor.k_thrust_n_s2
        rows = [[1.0] * self.n,
                [-y for _, y in self.arm_xy_m],
                [x for x, _ in self.arm_xy_m],
                [c * s for s in self.spin_sign]]
        for i in range(4):
            for j in range(i + 1, 4):
                dot = sum(a * b for a, b in zip(rows[i], rows[j]))
                if abs(dot) > 1e-12:
                    raise ValueError("mixer rows are not orthogonal")  # not a supported frame
        self.rows = rows
        # inverse columns: F_i = sum_j rows[j][i] / |rows[j]|^2 * v_j
        inv = []
        for j in range(4):
            n2 = sum(a * a for a in rows[j])
            inv.append([a / n2 if n2 > 0.0 else 0.0 for a in rows[j]])
        self.inv_thrust, self.inv_roll, self.inv_pitch, self.inv_yaw = inv
        self._k_t_inv = 1.0 / motor.k_thrust_n_s2

    @property
    def k_thrust_inv(self) -> float:
        """1 / k_T, s^2 / N: a motor's thrust F (N) is k_T Omega^2 (Omega rad/s)."""
        return self._k_t_inv

    def thrusts_n(self, tau_nm, thrust_total_n: float) -> list[float]:
        """Per-motor thrusts that realise ``tau_nm`` and ``thrust_total_n`` (not clipped).

        Parameters
        ----------
        tau_nm : sequence of 3 float
            Body moment command (roll, pitch, yaw).
        thrust_total_n : float
            Collective thrust (hover: m g).

        Returns
        -------
        list of float
            Thrust per motor, N (may be negative if the command is infeasible).
        """
        r, p, y = (0.0, tau_nm[1], 0.0) if self.pitch_only else tau_nm
        a, b, c, d = self.inv_thrust, self.inv_roll, self.inv_pitch, self.inv_yaw
        return [thrust_total_n * a[i] + r * b[i] + p * c[i] + y * d[i] for i in range(self.n)]

    def moment_nm(self, thrust_n) -> tuple[float, float, float]:
        """Body moment (roll, pitch, yaw) of per-motor thrusts (forward map B).

        Parameters
        ----------
        thrust_n : sequence of float
            Thrust per motor, N.

        Returns
        -------
        tuple of 3 float
            (roll, pitch, yaw), N m.
        """
        _, r, p, y = ([sum(a * f for a, f in zip(row, thrust_n)) for row in self.rows])
        return (r, p, y)

    def throttle_pct(self, tau_nm, thrust_total_n: float) -> list[float]:
        """Per-motor throttle for a moment and collective thrust, via the exact inverse map.

        Parameters
        ----------
        tau_nm : sequence of 3 float
            Body moment command (roll, pitch, yaw).
        thrust_total_n : float
            Collective thrust.

        Returns
        -------
        list of float
            Throttle per motor, clipped to [throttle_min_pct, throttle_max_pct].
        """
        mp = self.motor
        k_inv, q, m_inv = self._k_t_inv, mp.offset_rad_s, 1.0 / mp.slope_rad_s_pct
        lo, hi = mp.throttle_min_pct, mp.throttle_max_pct
        sqrt = math.sqrt
        r, p, y = (0.0, tau_nm[1], 0.0) if self.pitch_only else tau_nm
        a, b, c, d = self.inv_thrust, self.inv_roll, self.inv_pitch, self.inv_yaw
        out = []
        for i in range(self.n):   # thrusts_n, inline: the same sums in the same order
            f = thrust_total_n * a[i] + r * b[i] + p * c[i] + y * d[i]
            t = (sqrt(f * k_inv) - q) * m_inv if f > 0.0 else lo
            out.append(lo if t < lo else (hi if t > hi else t))
        return out
