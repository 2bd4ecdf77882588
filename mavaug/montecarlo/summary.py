"""The Monte Carlo summary: per law the invariants, loss of control and the average error, the
paired comparison with the baseline alone, the printed text and the pass criteria.

Errors in deg, shares in [0, 1], torques in N m.
"""

from __future__ import annotations

import math

import numpy as np

from mavaug.laws import OFF_LAW
from mavaug.montecarlo.episodes import DEFAULT_SPEC, MonteCarloSpec
from mavaug.montecarlo.runner import MonteCarloResult

PERCENTILES = (5, 25, 50, 75, 95)


def _dist(x: np.ndarray) -> dict:
    x = np.asarray(x, float)
    d = {f"p{p}": float(np.percentile(x, p)) for p in PERCENTILES}
    d["mean"] = float(np.mean(x))
    return d


def summarise(res: MonteCarloResult) -> dict:
    """Per law: the invariants (counts and shares), loss of control, the average-error distribution
    and, for the adaptive laws, the paired comparison with "off" on the same episodes."""
    out: dict = {"episodes": len(res.episodes), "seed": res.seed, "wall_s": res.wall_s,
                 "workers": res.workers, "u_a_limit_nm": list(res.u_a_limit_nm), "laws": {}}
    off = res.outcomes[OFF_LAW]
    off_avg = np.array([o.avg_error_deg for o in off])
    off_lost = np.array([o.lost_control for o in off])
    for kind in res.laws:
        oc = res.outcomes[kind]
        ticks = sum(o.ticks for o in oc)
        avg = np.array([o.avg_error_deg for o in oc])
        lost = np.array([o.lost_control for o in oc])
        row = {
            "runs": len(oc), "samples": ticks,
            "bounds_ok_share": sum(o.bound_ok_ticks for o in oc) / ticks,
            "limit_ok_share": sum(o.limit_ok_ticks for o in oc) / ticks,
            "cmd_ok_share": sum(o.cmd_ok_ticks for o in oc) / ticks,
            "nonfinite_values": sum(o.nonfinite_values for o in oc),
            "faults_latched": sum(o.fault_latched for o in oc),
            "worst_bound_excess": max(o.worst_bound_excess for o in oc),
            "at_bound_share": sum(o.at_bound_ticks for o in oc) / ticks,
            "at_limit_share": sum(o.at_limit_ticks for o in oc) / ticks,
            "max_abs_u_a_nm": max(o.max_abs_u_a_nm for o in oc),
            "lost_control": int(lost.sum()), "lost_control_share": float(lost.mean()),
            "avg_error_deg": _dist(avg),
            "avg_error_ref_deg": _dist([o.avg_error_ref_deg for o in oc]),
        }
        if kind != OFF_LAW:
            row["better_than_off_share"] = float(np.mean(avg < off_avg))
            row["diff_vs_off_deg"] = _dist(avg - off_avg)
            both = ~lost & ~off_lost
            row["ratio_vs_off_median"] = float(np.median(avg[both] / off_avg[both])) \
                if both.any() else math.nan
            row["lost_only_with_law"] = int(np.sum(lost & ~off_lost))
            row["lost_only_with_off"] = int(np.sum(off_lost & ~lost))
            #: episodes where the two disagree: (episode, max |theta - theta_ref| law, off), deg
            row["disagree"] = [(o.episode, o.max_error_ref_deg, f.max_error_ref_deg)
                               for o, f in zip(oc, off) if o.lost_control != f.lost_control]
        out["laws"][kind] = row
    kinds = {}
    for ep in res.episodes:
        first = ep.order.split(">")[0]
        kinds[first] = kinds.get(first, 0) + 1
    out["first_event_kind"] = kinds
    out["orders"] = len({ep.order for ep in res.episodes})
    out["n_thrust_losses_mean"] = float(np.mean([sum(e.kind == "thrust_loss" for e in ep.events)
                                                 for ep in res.episodes]))
    out["n_loads_mean"] = float(np.mean([sum(e.kind == "load" for e in ep.events)
                                         for ep in res.episodes]))
    return out


def format_summary(s: dict, spec: MonteCarloSpec = DEFAULT_SPEC) -> str:
    """The summary as the text the benchmark prints."""
    L = []
    w0, w1 = spec.event_window_s
    L.append(f"Monte Carlo: {s['episodes']} episodes, seed {s['seed']}, "
             f"laws {', '.join(s['laws'])}")
    L.append(f"  vehicle {spec.scenario} (pitch test-bed), {spec.duration_s:g} s at 500 Hz; "
             f"reference pulse {spec.reference.amplitude_deg:g} deg, "
             f"period {spec.reference.period_s:g} s, "
             f"from {spec.reference.start_s:g} s")
    L.append(f"  per episode: {spec.thrust_losses[0]}-{spec.thrust_losses[1]} thrust losses "
             f"(d in [{spec.d_pct[0]:g}, {spec.d_pct[1]:g}] % on motors {spec.motors}), "
             f"{spec.loads[0]}-{spec.loads[1]} loads "
             f"([{spec.mass_kg[0]:g}, {spec.mass_kg[1]:g}] kg "
             f"on arms {spec.arms}), extra delay [{spec.extra_delay_s[0]*1e3:g}, "
             f"{spec.extra_delay_s[1]*1e3:g}] ms, each at a uniform time in [{w0:g}, {w1:g}] s; "
             f"gyro noise [0, {spec.gyro_noise_rad_s[1]:g}] rad/s and attitude noise "
             f"[0, {spec.attitude_noise_rad[1]:g}] rad from t = 0, a noise seed per episode")
    L.append(f"  drawn: {s['n_thrust_losses_mean']:.2f} thrust losses and {s['n_loads_mean']:.2f} "
             f"loads per episode on average; {s['orders']} distinct event orders; first event "
             + ", ".join(f"{k} {v}" for k, v in sorted(s["first_event_kind"].items())))
    L.append("")
    L.append("Invariants, every control tick of every run (a sample = one tick: 15 estimates, "
             "3 axes of u_a and u):")
    L.append("  bounds: lo <= estimate <= hi exactly; u_a limit = "
             "u_a_limit_frac * torque_limit_nm"
             f" = {s.get('u_a_limit_nm')} N m; u: |u_b + u_a| after saturation <= torque limit")
    L.append(f"  {'law':<5} {'runs':>5} {'samples':>9} {'bounds ok':>10} {'|u_a|<=lim':>10} "
             f"{'|u|<=lim':>9} {'non-finite':>10} {'latched':>7} {'max|u_a|':>9} "
             f"{'on bound':>9} {'at limit':>9}")
    for k, r in s["laws"].items():
        b = "n/a" if k == OFF_LAW else f"{100 * r['bounds_ok_share']:.3f}%"
        ob = "n/a" if k == OFF_LAW else f"{100 * r['at_bound_share']:.2f}%"
        L.append(f"  {k:<5} {r['runs']:>5} {r['samples']:>9} {b:>10} "
                 f"{100 * r['limit_ok_share']:>9.3f}% {100 * r['cmd_ok_share']:>8.3f}% "
                 f"{r['nonfinite_values']:>10} {r['faults_latched']:>7} "
                 f"{r['max_abs_u_a_nm']:>7.3f}Nm {ob:>9} {100 * r['at_limit_share']:>8.2f}%")
    L.append("  (on bound / at limit: share of samples with an estimate exactly on its bound / "
             "|u_a| exactly at the limit)")
    L.append("")
    L.append(f"Loss of control (|theta - theta_ref| > {spec.loss_error_deg:g} deg at any tick, or "
             "non-finite theta):")
    for k, r in s["laws"].items():
        extra = ""
        if k != OFF_LAW:
            extra = (f"   (lost only with {k}: {r['lost_only_with_law']}, "
                     f"only with off: {r['lost_only_with_off']})")
        L.append(f"  {k:<5} {r['lost_control']:>5} / {r['runs']}  = "
                 f"{100 * r['lost_control_share']:.2f} %{extra}")
        if r.get("disagree"):
            L.append("        where they disagree (episode: peak |theta - theta_ref| with "
                     f"{k} / off, deg): " + ", ".join(f"{e}: {a:.1f} / {b:.1f}"
                                                     for e, a, b in r["disagree"]))
    L.append("")
    L.append("Average error after the first fault, deg: mean |theta - theta_desired| over "
             "[t_first_fault, end]")
    L.append("  (theta_desired = the same reference flown by the baseline alone on the nominal "
             "vehicle, no faults/noise/delay)")
    hdr = "".join(f"{'p' + str(p):>8}" for p in PERCENTILES)
    L.append(f"  {'law':<5}{hdr}{'mean':>8}  better than off  median ratio to off")
    for k, r in s["laws"].items():
        d = r["avg_error_deg"]
        vals = "".join(f"{d['p' + str(p)]:>8.3f}" for p in PERCENTILES)
        extra = ""
        if k != OFF_LAW:
            extra = (f"  {100 * r['better_than_off_share']:>13.1f} %  "
                     f"{r['ratio_vs_off_median']:>10.3f}")
        L.append(f"  {k:<5}{vals}{d['mean']:>8.3f}{extra}")
    for k, r in s["laws"].items():
        if k == OFF_LAW:
            continue
        d = r["diff_vs_off_deg"]
        vals = "".join(f"{d['p' + str(p)]:>8.3f}" for p in PERCENTILES)
        L.append(f"  {'diff':<5}{vals}{d['mean']:>8.3f}  {k} - off, paired on the same episode")
    L.append("")
    L.append("The same mean against the raw reference, mean |theta - theta_ref| after the first "
             "fault, deg:")
    for k, r in s["laws"].items():
        d = r["avg_error_ref_deg"]
        vals = "".join(f"{d['p' + str(p)]:>8.3f}" for p in PERCENTILES)
        L.append(f"  {k:<5}{vals}{d['mean']:>8.3f}")
    return "\n".join(L)


def criteria(s: dict) -> list[tuple[str, bool]]:
    """The Monte Carlo pass criteria on a :func:`summarise` dict, as (statement, holds)."""
    laws = s["laws"]
    off = laws[OFF_LAW]
    out = []
    for k, r in laws.items():
        if k != OFF_LAW:
            out.append((f"{k}: every estimate inside its projection bound in 100 % of samples",
                        r["bounds_ok_share"] == 1.0))
        out.append((f"{k}: |u_a| <= limit in 100 % of samples", r["limit_ok_share"] == 1.0))
        out.append((f"{k}: 0 non-finite values", r["nonfinite_values"] == 0))
    for k, r in laws.items():
        if k == OFF_LAW:
            continue
        out.append((f"{k}: loss-of-control share {100 * r['lost_control_share']:.2f} % <= off "
                    f"{100 * off['lost_control_share']:.2f} %",
                    r["lost_control_share"] <= off["lost_control_share"]))
        out.append((f"{k}: median average error {r['avg_error_deg']['p50']:.3f} deg < off "
                    f"{off['avg_error_deg']['p50']:.3f} deg",
                    r["avg_error_deg"]["p50"] < off["avg_error_deg"]["p50"]))
    return out
