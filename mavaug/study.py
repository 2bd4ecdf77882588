"""The paper's studies in one process: Tables 1-3, the two experiments and the K sweep.

Each function returns plain dicts (the JSON schema of docs/DESIGN.md §6) built from
:mod:`mavaug.engine` runs and :mod:`mavaug.metrics`; printing and plotting live in
:mod:`mavaug.report`.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from mavaug import engine, metrics, oracle
from mavaug.analysis.delay_margin import delay_margin
from mavaug.analysis.linear import min_phase_margin_vehicle
from mavaug.config import LawFile, Scenario, ScenarioSource, law_for, load_scenario
from mavaug.config import scenario_source as _source
from mavaug.laws import OFF_LAW
from mavaug.laws.l1 import with_filter_k

PAPER_NOMINAL = metrics.Row(1.07, 4.61, 2.80)
PAPER_MRAC = metrics.Row(0.32, 0.91, 0.25)
PAPER_L1 = metrics.Row(0.35, 0.93, 0.37)
PAPER_SUP_E = {"mrac": 0.12, "l1": 0.04}
#: law -> the paper's adaptive row it is compared with (Table 1 MRAC, Table 2 L1)
PAPER_ROWS = {"mrac": PAPER_MRAC, "l1": PAPER_L1}
PAPER_TABLE3 = {"l1_nominal_case_s": 0.03, "l1_min_phase_margin_case_s": 0.02, "baseline_s": 0.03}
PAPER_EXP = {"exp_hover_thrust_loss": {"mse_ratio": 0.8, "energy_adaptive": 3.42,
                                       "energy_nominal": 3.49},
             "exp_pulse_thrust_loss": {"mse_adaptive": 19.43, "mse_nominal": 23.77,
                                       "energy_adaptive": 4.08, "energy_nominal": 3.90,
                                       "reaction_gain": 0.25}}
#: scenario name -> its key in PAPER_EXP and in the reproduce JSON
EXPERIMENT_KEYS = {"paper-hover-thrust-loss": "exp_hover_thrust_loss",
                   "paper-pulse-thrust-loss": "exp_pulse_thrust_loss"}
#: the start-up transient excluded from sup e, s
STARTUP_S = 0.5


@dataclass
class Comparison:
    """An adaptive run against the nominal (off) run, the desired response and the oracle (the
    floor: :mod:`mavaug.oracle`; None when not flown)."""

    scenario: Scenario
    desired: engine.RunResult
    nominal: engine.RunResult
    adaptive: engine.RunResult
    oracle: engine.RunResult | None = None

    def _row(self, r: engine.RunResult) -> metrics.Row:
        c = self.scenario.config
        return metrics.indicators(r.t_s, r.theta_rad, self.desired.theta_rad, c.disturbance_t_s,
                                  c.window_s)

    def rows(self) -> tuple[metrics.Row, metrics.Row]:
        """The indicators of the adaptive run and of the nominal run against the desired one.

        Returns
        -------
        adaptive, nominal : metrics.Row
            Reaction time (s), maximum and average error (deg) after t0.
        """
        return self._row(self.adaptive), self._row(self.nominal)

    def oracle_row(self) -> metrics.Row:
        """The oracle's indicators: the floor of this comparison.

        Returns
        -------
        metrics.Row
            Reaction time (s), maximum and average error (deg) after t0.
        """
        return self._row(self.oracle)

    def sup_e(self) -> float:
        """sup |e| of the adaptive run after start-up (STARTUP_S), its prediction error.

        Returns
        -------
        float
            sup |omega_hat - omega| on the scenario's axis, rad/s; 0 for a law without ``e``.
        """
        r = self.adaptive
        if "e" not in r.estimates:
            return 0.0
        return metrics.sup_abs(r.t_s, r.column("e"), STARTUP_S)


def compare(scenario: Scenario, kind: str, law_file: LawFile | None = None,
            progress=None, with_oracle: bool = False) -> Comparison:
    """Run desired (no events, off), nominal (off) and adaptive (``kind``) on ``scenario``, and
    with ``with_oracle`` the oracle too.

    ``progress`` is called with tick counts (3 or 4 runs of ``ticks(scenario)`` ticks in all).

    Parameters
    ----------
    scenario : Scenario
        The loaded scenario (its events disturb the nominal and adaptive runs).
    kind : str
        The registered law of the adaptive run.
    law_file : LawFile, optional
        The adaptive run's law file instead of the scenario's for ``kind``
        (:func:`mavaug.config.law_for`).
    progress : callable, optional
        Called with the number of ticks done, every 1000 ticks of each run.
    with_oracle : bool
        Fly the oracle too (the floor, :mod:`mavaug.oracle`).

    Returns
    -------
    Comparison
        The desired, nominal and adaptive runs, and the oracle's or None.
    """
    off = law_for(OFF_LAW, scenario)
    lf = law_file or law_for(kind, scenario)
    return Comparison(scenario=scenario,
                      desired=engine.run(scenario, off, events=False, progress=progress),
                      nominal=engine.run(scenario, off, progress=progress),
                      adaptive=engine.run(scenario, lf, progress=progress),
                      oracle=(oracle.run(scenario, off, progress=progress) if with_oracle
                              else None))


def over_floor(row: metrics.Row | dict, floor: metrics.Row | dict) -> dict:
    """``row``'s indicators as multiples of the oracle's (the floor): reaction, peak, average.

    Parameters
    ----------
    row, floor : metrics.Row or dict
        The indicators and the oracle's (reaction_s, max_error_deg, avg_error_deg).

    Returns
    -------
    dict
        Each indicator's ratio (inf where the floor's is 0).
    """
    r = row if isinstance(row, dict) else row.as_dict()
    f = floor if isinstance(floor, dict) else floor.as_dict()
    return {k: (r[k] / f[k] if f[k] > 0.0 else float("inf"))
            for k in ("reaction_s", "max_error_deg", "avg_error_deg")}


def ticks(scenario: Scenario) -> int:
    """Control ticks in one run of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The loaded scenario.

    Returns
    -------
    int
        duration_s times the vehicle's control rate, rounded.
    """
    return int(round(scenario.config.duration_s * scenario.vehicle.control_rate_hz))


def paper_row(law: str) -> metrics.Row:
    """The paper's adaptive row for ``law``: Table 1 for MRAC, Table 2 (L1) for any other law.

    Parameters
    ----------
    law : str
        A registered law name.

    Returns
    -------
    metrics.Row
        Reaction time (s), maximum and average error (deg).
    """
    return PAPER_ROWS.get(law, PAPER_L1)


def paper_sup_e(law: str) -> float:
    """The paper's sup |e| (rad/s) for ``law``: MRAC's, or L1's for any other law.

    Parameters
    ----------
    law : str
        A registered law name.

    Returns
    -------
    float
        sup |e|, rad/s.
    """
    return PAPER_SUP_E.get(law, PAPER_SUP_E["l1"])


def estimate_summary(cmp: Comparison) -> dict:
    """Each adaptive estimate on the scenario's axis (not the observer state or its error):
    its value just before t0, at the end of the window and its range from t0 to the end.

    Parameters
    ----------
    cmp : Comparison
        The flown comparison.

    Returns
    -------
    dict
        Estimate name -> ``before_t0``, ``end_of_window``, ``min_after_t0``, ``max_after_t0``,
        in the estimate's SI unit.
    """
    r, c = cmp.adaptive, cmp.scenario.config
    t0, t1 = c.disturbance_t_s, c.disturbance_t_s + c.window_s
    k0 = max(0, int(np.searchsorted(r.t_s, t0)) - 1)
    k1 = min(len(r.t_s) - 1, int(np.searchsorted(r.t_s, t1)))
    out = {}
    for name in r.estimates:
        if name in ("omega_hat", "e"):
            continue
        x = r.column(name)
        out[name] = {"before_t0": float(x[k0]), "end_of_window": float(x[k1]),
                     "min_after_t0": float(x[k0:].min()), "max_after_t0": float(x[k0:].max())}
    return out


def table_load(cmp: Comparison, paper_adaptive: metrics.Row) -> dict:
    """Table 1 or 2: indicators adaptive against nominal, beside the paper's, and with the
    oracle flown its row and each row as multiples of it.

    Parameters
    ----------
    cmp : Comparison
        The flown comparison.
    paper_adaptive : metrics.Row
        The paper's adaptive row.

    Returns
    -------
    dict
        The table's JSON object (docs/DESIGN.md §6): rows (s, deg), sup e (rad/s), the estimates,
        and with the oracle its row and the ratios.
    """
    a, n = cmp.rows()
    out = {"adaptive": a.as_dict(), "nominal": n.as_dict(),
           "paper_adaptive": paper_adaptive.as_dict(), "paper_nominal": PAPER_NOMINAL.as_dict(),
           "sup_e_rad_s": cmp.sup_e(), "paper_sup_e_rad_s": paper_sup_e(cmp.adaptive.law),
           "estimates": estimate_summary(cmp)}
    if cmp.oracle is not None:
        o = cmp.oracle_row()
        out.update(oracle=o.as_dict(), adaptive_over_oracle=over_floor(a, o),
                   nominal_over_oracle=over_floor(n, o))
    return out


def experiment(cmp: Comparison) -> dict:
    """Sec. 6 indicators: MSE ratios, control energy, reaction gain.

    Parameters
    ----------
    cmp : Comparison
        The flown comparison.

    Returns
    -------
    dict
        The experiment's JSON object: MSEs (deg^2) and their ratios, control energies
        (N m s^(1/2)), the reaction gain (-), the rows, and with the oracle its row and the ratios.
    """
    a, n, d = cmp.adaptive, cmp.nominal, cmp.desired
    ax = a.axis
    mse_a = metrics.mse_deg2(a.theta_rad, a.theta_ref_rad)
    mse_n = metrics.mse_deg2(n.theta_rad, n.theta_ref_rad)
    mse_da = metrics.mse_deg2(a.theta_rad, d.theta_rad)
    mse_dn = metrics.mse_deg2(n.theta_rad, d.theta_rad)
    ra, rn = cmp.rows()
    floor = {}
    if cmp.oracle is not None:
        o = cmp.oracle_row()
        mse_do = metrics.mse_deg2(cmp.oracle.theta_rad, d.theta_rad)
        floor = {"oracle": o.as_dict(), "mse_vs_desired_oracle_deg2": mse_do,
                 "adaptive_over_oracle": over_floor(ra, o),
                 "nominal_over_oracle": over_floor(rn, o)}
    return {**floor, "mse_ratio": mse_a / mse_n, "mse_vs_desired_ratio": mse_da / mse_dn,
            "mse_adaptive_deg2": mse_a, "mse_nominal_deg2": mse_n,
            "mse_vs_desired_adaptive_deg2": mse_da, "mse_vs_desired_nominal_deg2": mse_dn,
            "energy_adaptive": metrics.energy(a.t_s, a.u_cmd_nm[:, ax]),
            "energy_nominal": metrics.energy(n.t_s, n.u_cmd_nm[:, ax]),
            "reaction_gain": 1.0 - ra.reaction_s / rn.reaction_s if rn.reaction_s > 0 else 0.0,
            "adaptive": ra.as_dict(), "nominal": rn.as_dict()}


def with_k(law_file: LawFile, k: float, vehicle) -> LawFile:
    """``law_file`` with the L1 filter gain K = ``k`` (1/s) on ``vehicle`` (its nominal model).

    Parameters
    ----------
    law_file : LawFile
        An L1 law file.
    k : float
        K, 1/s.
    vehicle : VehicleConfig
        The nominal vehicle (its actuator time converts K).

    Returns
    -------
    LawFile
        The same file with ``k_filter_x_act`` = K tau_act.
    """
    return dataclasses.replace(law_file, law=with_filter_k(law_file.law, vehicle, k))


def _margin_job(args):
    name, kind, k, min_pm = args
    sc = load_scenario(name)
    lf = law_for(kind, sc)
    if k is not None:
        lf = with_k(lf, k, sc.nominal)
    veh = min_phase_margin_vehicle(sc.vehicle) if min_pm else None
    return delay_margin(sc, lf, vehicle=veh).as_dict()


def _sweep_job(args):
    """One row of the K sweep: indicators, the delay margin and the L1 certificate at K."""
    name, k = args
    sc = load_scenario(name)
    lf = with_k(law_for("l1", sc), k, sc.nominal)
    off = law_for(OFF_LAW, sc)
    des = engine.run(sc, off, events=False, record=False)
    r = engine.run(sc, lf, record=False)
    c = sc.config
    row = metrics.indicators(r.t_s, r.theta_rad, des.theta_rad, c.disturbance_t_s, c.window_s)
    dm = delay_margin(sc, lf)
    # imported here: scipy.signal costs about 0.9 s, and every mavaug command imports this module
    from mavaug.analysis.certificate import certify
    cert = certify(lf.law, sc.nominal, k).as_dict()     # the law's nominal model
    return {"k_filter_1_s": k, "delay_margin_s": dm.margin_s,
            "delay_stable_s": dm.stable_s, **row.as_dict(),
            **{f"cert_{key}": v for key, v in cert.items() if key != "k_filter_1_s"}}


def _pool_map(fn, jobs, workers, progress=None):
    if workers <= 1:
        out = []
        for j in jobs:
            out.append(fn(j))
            if progress:
                progress(1)
        return out
    with ProcessPoolExecutor(workers) as ex:
        out = []
        for r in ex.map(fn, jobs):
            out.append(r)
            if progress:
                progress(1)
        return out


def delay_margins(name: str | ScenarioSource, workers: int = 2, progress=None) -> dict:
    """Table 3, plus MRAC's margin beside it, on the scenario ``name`` (a name, a path, or a
    :class:`~mavaug.config.ScenarioSource` the workers reload: its vehicle and law files).

    Parameters
    ----------
    name : str or ScenarioSource
        The scenario.
    workers : int
        Processes that bisect the five margins.
    progress : callable, optional
        Called with 1 as each margin is done.

    Returns
    -------
    dict
        Table 3's JSON object: the margins (s) of L1, the baseline and MRAC, nominal and at the
        least phase margin, the paper's, and L1's over the baseline's.
    """
    jobs = [(name, "l1", None, False), (name, "l1", None, True), (name, OFF_LAW, None, False),
            (name, "mrac", None, False), (name, OFF_LAW, None, True)]
    l1, l1_min, base, mrac, base_min = _pool_map(_margin_job, jobs, workers, progress)
    return {"l1_nominal_case_s": l1["margin_s"], "l1_min_phase_margin_case_s": l1_min["margin_s"],
            "baseline_s": base["margin_s"], "mrac_nominal_case_s": mrac["margin_s"],
            "baseline_min_phase_margin_case_s": base_min["margin_s"],
            "paper": PAPER_TABLE3,
            "l1_over_baseline": l1["margin_s"] / base["margin_s"]}


def k_sweep(name: str | ScenarioSource, ks=(2.0, 5.0, 10.0, 20.0, 40.0, 80.0),
            workers: int = 2, progress=None) -> list[dict]:
    """K against delay margin, peak error, average error and the L1 certificate (the paper's
    knob): one row per K (:func:`_sweep_job`) on ``name`` (a scenario name or path, or a
    :class:`~mavaug.config.ScenarioSource`: each worker reloads it, its vehicle and law files).

    Parameters
    ----------
    name : str or ScenarioSource
        The scenario.
    ks : sequence of float
        The filter gains K, 1/s.
    workers : int
        Processes, one K each at a time.
    progress : callable, optional
        Called with 1 as each K is done.

    Returns
    -------
    list of dict
        One row per K, in ``ks``'s order: K (1/s), delay margin (s), reaction (s), errors (deg),
        and the certificate's numbers.
    """
    return _pool_map(_sweep_job, [(name, k) for k in ks], workers, progress)


DEFAULT_KS = (2.0, 5.0, 10.0, 20.0, 40.0, 80.0)


def reproduce(plots_dir: str | None = None, sweep: bool = True, progress=None,
              comparisons: dict | None = None, vehicle=None, law_file=None) -> dict:
    """Everything ``mavaug reproduce`` prints, as the JSON object of docs/DESIGN.md §6.

    ``comparisons``, when given, receives each table's and experiment's :class:`Comparison` by
    its JSON key (the text table's flags, :mod:`mavaug.flags`, are judged on them).
    ``vehicle`` and ``law_file`` (paths), when given, replace the vehicle file and the law file
    of its kind in each of the paper's scenarios (:func:`mavaug.config.scenario_source`); the
    object then has an ``inputs`` key naming them. Every scenario is loaded before the first
    run, so a file that does not fit one of them is refused at once (ConfigError).

    Parameters
    ----------
    plots_dir : str, optional
        A directory to write each comparison's figure to (PNG, one per JSON key).
    sweep : bool
        Run the K sweep (the ``k_sweep`` key) too.
    progress : callable, optional
        Called with 1 after each table, experiment, delay margin and K.
    comparisons : dict, optional
        Filled with each table's and experiment's :class:`Comparison` by its JSON key.
    vehicle, law_file : str, optional
        Paths of a vehicle file and a law file that replace the scenarios' (see above).

    Returns
    -------
    dict
        The JSON object of docs/DESIGN.md §6: Tables 1-3, the experiments and the K sweep
        (times s, angles deg, multiples of the oracle's figures).

    Raises
    ------
    ConfigError
        ``vehicle`` or ``law_file`` does not load, or does not fit one of the scenarios.
    """
    from pathlib import Path

    from mavaug import report

    def tick(n=1):
        if progress:
            progress(n)

    scs = {n: load_scenario(_source(n, vehicle, law_file))
           for n in ("paper-load", *EXPERIMENT_KEYS)}
    load = scs["paper-load"]
    out = {}
    if load.source.replaced:
        out["inputs"] = load.source.inputs()
    cmps = {}
    for key, kind, paper in (("table1_mrac_load", "mrac", PAPER_MRAC),
                             ("table2_l1_load", "l1", PAPER_L1)):
        cmps[key] = compare(load, kind, with_oracle=True)
        out[key] = table_load(cmps[key], paper)
        tick()
    t3 = delay_margins(load.source, progress=tick)
    t3["mrac_over_baseline"] = t3["mrac_nominal_case_s"] / t3["baseline_s"]
    out["table3_l1_delay_margin"] = t3
    for name, key in EXPERIMENT_KEYS.items():
        cmps[key] = compare(scs[name], "l1", with_oracle=True)
        out[key] = experiment(cmps[key])
        tick()
    if sweep:
        floor = out["table2_l1_load"]["oracle"]
        out["k_sweep"] = [{**r, **{f"{k}_over_oracle": v for k, v in over_floor(r, floor).items()}}
                          for r in k_sweep(load.source, DEFAULT_KS, progress=tick)]
    if comparisons is not None:
        comparisons.update(cmps)
    if plots_dir:
        d = Path(plots_dir)
        d.mkdir(parents=True, exist_ok=True)
        for key, c in cmps.items():
            report.plot_comparison(d / f"{key}.png", c.adaptive, c.nominal, c.desired,
                                   f"{c.scenario.config.name}: {c.adaptive.law} "
                                   "against adaptive disabled", c.scenario.config.events)
    return out
