"""The columns of mavaug's CSV logs: one naming scheme, written down once (docs/LOGS.md).

A per-axis quantity is named ``<quantity>_<axis>_<unit>``, axis ``roll``, ``pitch`` or
``yaw`` (body x, y, z), unit a suffix of :data:`UNITS` (``omega_pitch_rad_s``,
``u_b_roll_nm``); an attitude angle is ``<axis>_rad`` and its reference ``ref_<axis>_rad``; a
dimensionless quantity has no unit suffix (``alpha2_pitch``). The same quantity has the same
name in every CSV:

- the vehicle's (``sitl-plant --csv``): :data:`VEHICLE_COLUMNS`;
- the companion's (``mavaug connect --csv``, ``mavaug sysid --log``): :func:`companion_columns`;
- ``mavaug simulate --log``: :func:`simulate_columns`.

A law's estimate ``name`` becomes the columns :func:`estimate_columns`: its unit from
:data:`ESTIMATE_UNITS` (the laws' symbol tables, mavaug/laws/l1.py and mrac_observer.py), or
from a unit suffix the name already ends in (``exc_nm`` -> ``exc_pitch_nm``), else none.
:func:`upgrade_header` maps the names of logs written before this scheme to it.
Pure: names only, no I/O, no imports from the rest of mavaug.
"""

from __future__ import annotations

#: the axes, in the order every vector is logged
AXES = ("roll", "pitch", "yaw")
#: the axis suffixes of the logs written before this scheme (body x, y, z)
OLD_AXES = ("x", "y", "z")

#: unit suffix -> the unit it names (figure labels, docs/LOGS.md); "" = dimensionless
UNITS = {"rad": "rad", "rad_s": "rad/s", "nm": "N m", "nm_s_rad": "N m s/rad", "kg_m2": "kg m^2",
         "hz": "Hz", "s": "s", "us": "us", "pct": "%", "": "-"}

#: estimate name -> unit suffix, from the laws' symbol tables (L1: alpha1..sigma, omega_hat, e;
#: the MRAC observer: theta_*; both in SI units, per axis)
ESTIMATE_UNITS = {"alpha1": "nm_s_rad", "alpha2": "", "alpha3": "kg_m2", "lam": "",
                  "sigma": "nm", "omega_hat": "rad_s", "e": "rad_s",
                  "theta_omega": "nm_s_rad", "theta_ub": "", "theta_f": "kg_m2",
                  "theta_sigma": "nm"}


def per_axis(quantity: str, unit: str = "") -> tuple[str, str, str]:
    """``<quantity>_<axis>_<unit>`` for roll, pitch and yaw (no ``_<unit>`` when ``unit`` is
    "", a dimensionless quantity).

    Parameters
    ----------
    quantity : str
        The quantity's name (``omega``, ``u_b`` ...).
    unit : str
        Its unit suffix (``rad_s``, ``nm`` ...), or "".

    Returns
    -------
    tuple of 3 str
        The roll, pitch and yaw column names.
    """
    tail = f"_{unit}" if unit else ""
    return tuple(f"{quantity}_{a}{tail}" for a in AXES)


EULER = tuple(f"{a}_rad" for a in AXES)          # attitude roll, pitch, yaw, rad
REF_EULER = tuple(f"ref_{a}_rad" for a in AXES)  # its reference, rad
OMEGA = per_axis("omega", "rad_s")               # body rate (the gyro), rad/s
U_B = per_axis("u_b", "nm")                      # the baseline's torque, N m
U_A = per_axis("u_a", "nm")                      # the augmentation, N m
U_CMD = per_axis("u_cmd", "nm")                  # sat(u_b + u_a), what the mixer got, N m

#: the vehicle's per-tick row (``sitl-plant --csv``; sitl_plant.session.TICK_COLUMNS)
VEHICLE_COLUMNS = ("tick", "t_s", *EULER, *REF_EULER, *OMEGA, *U_B, *U_A, *U_CMD, "u_a_valid",
                   "u_a_echo_s")
#: the companion's per-tick row before the estimates (mavaug.companion.ticklog.csv_columns)
COMPANION_FIXED = ("time_usec", "t_s", "latency_us", *OMEGA, *U_B, *U_A, *EULER, "engaged",
                   "gain", "stale", "fault", "stale_events")
#: ``mavaug simulate --log`` before the estimates (mavaug.report.write_csv)
SIMULATE_FIXED = ("t_s", *EULER, *REF_EULER, *OMEGA, *U_B, *U_A, *U_CMD)


def estimate_unit(name: str) -> tuple[str, str]:
    """``(quantity, unit suffix)`` of a law's estimate ``name``: :data:`ESTIMATE_UNITS`, else a
    unit suffix the name ends in, else ``(name, "")``.

    Parameters
    ----------
    name : str
        The estimate's name as the law reports it.

    Returns
    -------
    quantity, unit : str
        The name without its unit suffix, and the suffix ("" when dimensionless).
    """
    if name in ESTIMATE_UNITS:
        return name, ESTIMATE_UNITS[name]
    for unit in sorted(UNITS, key=len, reverse=True):
        if unit and name.endswith("_" + unit) and len(name) > len(unit) + 1:
            return name[:-len(unit) - 1], unit
    return name, ""


def estimate_columns(name: str) -> tuple[str, str, str]:
    """The three columns of the estimate ``name`` (``sigma`` -> ``sigma_roll_nm`` ...).

    Parameters
    ----------
    name : str
        The estimate's name as the law reports it.

    Returns
    -------
    tuple of 3 str
        ``<quantity>_<axis>[_<unit>]`` for roll, pitch and yaw.
    """
    return per_axis(*estimate_unit(name))


def esc_columns(n_motors: int) -> tuple[str, ...]:
    """The DroneCAN ESC listener's columns: ``d_hat_<i>_pct`` per motor (i from 1), %, and
    ``faulty_motor`` (its number, 0: none).

    Parameters
    ----------
    n_motors : int
        The motors the listener hears.

    Returns
    -------
    tuple of str
        ``n_motors + 1`` names.
    """
    return (*(f"d_hat_{i + 1}_pct" for i in range(n_motors)), "faulty_motor")


def companion_columns(estimate_names, n_motors_esc: int | None = None) -> list[str]:
    """The companion's tick CSV: :data:`COMPANION_FIXED`, each estimate's three columns, then
    the ESC columns with a listener of ``n_motors_esc`` motors (None: none).

    Parameters
    ----------
    estimate_names : iterable of str
        The law's estimates (one vector of 3 each).
    n_motors_esc : int, optional
        Motors of the DroneCAN ESC listener, or None without one.

    Returns
    -------
    list of str
        The column names, in the order the CSV holds them.
    """
    cols = list(COMPANION_FIXED)
    for name in estimate_names:
        cols += estimate_columns(name)
    if n_motors_esc is not None:
        cols += esc_columns(n_motors_esc)
    return cols


def simulate_columns(estimate_names) -> list[str]:
    """``mavaug simulate --log``: :data:`SIMULATE_FIXED` and each estimate's three columns.

    Parameters
    ----------
    estimate_names : iterable of str
        The law's estimates (one vector of 3 each).

    Returns
    -------
    list of str
        The column names, in the order the CSV holds them.
    """
    cols = list(SIMULATE_FIXED)
    for name in estimate_names:
        cols += estimate_columns(name)
    return cols


#: the names of the logs written before this scheme -> theirs now: the companion's
#: ``omega_x``, ``u_b_x_nm``, ``u_a_x_nm``; the vehicle's gyro ``p/q/r_rad_s``; simulate's
#: ``u_roll_nm``. An estimate ``<name>_x/y/z`` maps by :func:`estimate_columns`.
LEGACY = {
    **{f"omega_{o}": n for o, n in zip(OLD_AXES, OMEGA)},
    **{f"u_b_{o}_nm": n for o, n in zip(OLD_AXES, U_B)},
    **{f"u_a_{o}_nm": n for o, n in zip(OLD_AXES, U_A)},
    **dict(zip(("p_rad_s", "q_rad_s", "r_rad_s"), OMEGA)),
    **{f"u_{a}_nm": n for a, n in zip(AXES, U_CMD)},
}


def upgrade_header(header) -> list[str]:
    """A CSV header with the names of :data:`LEGACY` and the old estimate columns
    (``sigma_y``) replaced by this scheme's; names already in it are kept.

    Parameters
    ----------
    header : iterable of str
        A CSV header's column names.

    Returns
    -------
    list of str
        The same columns, in the same order, named as this scheme names them.
    """
    out = []
    for name in header:
        if name in LEGACY:
            name = LEGACY[name]
        elif len(name) > 2 and name[-2] == "_" and name[-1] in OLD_AXES:
            name = estimate_columns(name[:-2])[OLD_AXES.index(name[-1])]
        out.append(name)
    return out
