"""The figures of ``mavaug campaign report DIR`` (:func:`figures`), drawn from a campaign's
table with matplotlib (Agg), apart from the numbers of :mod:`mavaug.campaign.report`:

- ``cdf_avg_error.png``: the CDF of the average error per law;
- ``loss_vs_fault.png``: the loss-of-control rate against the fault size (the summed abs(d) of
  the thrust losses, %, and the loads' moment about the pivot, N m, or over vehicles of many
  sizes its share of each vehicle's torque limit), per bin of equal counts,
  with its 95 % Wilson interval, each law with its own marker, line style and a small offset
  along x so that equal rates stay apart;
- ``worst_episodes.png``: the worst episodes' peak and average error per law.

Angles in deg; ``cols`` is the table's columns (:func:`mavaug.campaign.report.load`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: each law's marker and line style in the figures
STYLES = (("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."), ("v", (0, (5, 1, 1, 1))))


def figures(cols: dict, laws: list[str], worst: list[int], out_dir: Path) -> list[Path]:
    """Draw the three figures into ``out_dir``; return their paths.

    Parameters
    ----------
    cols : dict
        The table's columns (:func:`mavaug.campaign.report.load`).
    laws : list of str
        The campaign's laws, in its order.
    worst : list of int
        The episodes to mark (:func:`mavaug.campaign.report.worst_episodes`).
    out_dir : Path
        The campaign's directory.

    Returns
    -------
    list of Path
        The PNGs written.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    paths = [out_dir / "cdf_avg_error.png", out_dir / "loss_vs_fault.png",
             out_dir / "worst_episodes.png"]
    for draw, path in zip((_cdf_figure, _loss_figure, _worst_figure), paths):
        fig = draw(plt, cols, laws, worst)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return paths


def _cdf_figure(plt, cols: dict, laws: list[str], worst: list[int]):
    """The CDF of the average error (deg) per law; the figure."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for k in laws:
        x = np.sort(cols["avg_error_deg"][cols["law"] == k])
        ax.step(x, np.arange(1, len(x) + 1) / max(1, len(x)), where="post", label=k)
    ax.set_xlabel("average error after the first fault, deg")
    ax.set_ylabel("share of episodes")
    ax.set_title("CDF of the average error")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def _loss_rates(lost, idx, n_bins: int):
    """The loss-of-control rate per bin (``idx`` each episode's bin, ``lost`` whether it lost
    control) and its 95 % Wilson interval: (rate, lo, hi), NaN in an empty bin."""
    from scipy.stats import binomtest

    rate, lo, hi = (np.full(n_bins, np.nan) for _ in range(3))
    for b in range(n_bins):
        nb = int(np.sum(idx == b))
        if nb:
            kb = int(np.sum(lost[idx == b]))
            ci = binomtest(kb, nb).proportion_ci(0.95, method="wilson")
            rate[b], lo[b], hi[b] = kb / nb, ci.low, ci.high
    return rate, lo, hi


def _loss_figure(plt, cols: dict, laws: list[str], worst: list[int]):
    """Loss of control (% of episodes) per law against the thrust losses (%) and the loads'
    moment (N m; over vehicles of many sizes, a share of each one's torque limit), in bins of
    equal counts; the figure."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    moment = (("load_moment_share", "moment of the loads / the vehicle's roll-pitch torque limit")
              if "load_moment_share" in cols else ("load_moment_nm", "moment of the loads, N m"))
    for ax, col, label in ((axes[0], "thrust_loss_pct", "summed abs(d) of the thrust losses, %"),
                           (axes[1], *moment)):
        x = cols[col]
        edges = np.unique(np.quantile(x, np.linspace(0, 1, 9)))
        if len(edges) < 2:
            edges = np.array([x.min(), x.min() + 1.0])
        mid = 0.5 * (edges[:-1] + edges[1:])
        shift = 0.012 * (edges[-1] - edges[0] or 1.0)
        for j, k in enumerate(laws):
            m = cols["law"] == k
            idx = np.clip(np.searchsorted(edges, x[m], side="right") - 1, 0, len(edges) - 2)
            lost = cols["lost_control"][m].astype(bool)
            rate, lo, hi = _loss_rates(lost, idx, len(mid))
            marker, ls = STYLES[j % len(STYLES)]
            xs = mid + (j - (len(laws) - 1) / 2) * shift
            ax.errorbar(xs, 100 * rate, yerr=[100 * (rate - lo), 100 * (hi - rate)],
                        marker=marker, linestyle=ls, capsize=3, markersize=5,
                        markerfacecolor="none" if j % 2 else None, label=k)
        ax.set_xlabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("loss of control, % of episodes")
    axes[0].legend(title="law")
    fig.suptitle("Loss of control against fault size (bars: 95 % Wilson interval per bin)")
    return fig


def _worst_figure(plt, cols: dict, laws: list[str], worst: list[int]):
    """The peak and the average error (deg) of each law on the ``worst`` episodes; the
    figure."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    w = 0.8 / max(1, len(laws))
    xs = np.arange(len(worst))
    for j, k in enumerate(laws):
        m = cols["law"] == k
        by = dict(zip(cols["episode"][m].tolist(), range(int(m.sum()))))
        for ax, col in ((axes[0], "max_error_deg"), (axes[1], "avg_error_deg")):
            v = cols[col][m]
            ax.bar(xs + (j - (len(laws) - 1) / 2) * w,
                   [min(float(v[by[e]]), 180.0) for e in worst], w, label=k)
    axes[0].set_ylabel("peak abs(theta - theta_desired), deg")
    axes[1].set_ylabel("average error after the fault, deg")
    axes[1].set_xticks(xs, [str(e) for e in worst], rotation=45)
    axes[1].set_xlabel("episode")
    axes[0].legend()
    axes[0].set_title(f"The {len(worst)} worst episodes")
    return fig
