"""The comparison figure (mavaug/report.py) as a control engineer reads it: the scenario's
events marked, a unit on every axis, one estimates panel per unit, the law's trace over the
other and the legends outside the data."""

from __future__ import annotations

import numpy as np
import pytest

from mavaug.config.scenario import EventConfig
from mavaug.engine import RunResult
from mavaug.report import comparison_figure, estimate_panels, event_label, plot_comparison

pytestmark = pytest.mark.unit

L1 = ("alpha1", "alpha2", "alpha3", "lam", "sigma", "omega_hat", "e")
MRAC = ("theta_omega", "theta_ub", "theta_f", "theta_sigma", "omega_hat", "e")
EVENTS = (EventConfig(t_s=0.4, kind="load", arm=3, mass_kg=0.5),
          EventConfig(t_s=0.6, kind="thrust_loss", motor=2, d_pct=-12.0),
          EventConfig(t_s=0.8, kind="clear"))


def test_the_estimates_are_split_by_the_units_of_the_laws():
    assert estimate_panels(L1) == {"N m s/rad": ["alpha1"], "-": ["alpha2", "lam"],
                                   "N m": ["sigma"], "rad/s": ["e"]}
    assert estimate_panels(MRAC) == {"N m s/rad": ["theta_omega"], "-": ["theta_ub"],
                                     "N m": ["theta_sigma"], "rad/s": ["e"]}
    assert estimate_panels(()) == {}


def test_events_are_labelled_with_what_happened():
    assert [event_label(e) for e in EVENTS] == ["load 0.5 kg, arm 3", "d = -12 %, motor 2",
                                                "clear"]
    assert event_label(EventConfig(kind="thrust_loss", motor=1, thrust_loss_pct=30.0)) == \
        "thrust loss 30 %, motor 1"
    assert event_label(EventConfig(kind="delay", delay_s=0.02)) == "delay +20 ms"


def _run(law: str, names, scale: float) -> RunResult:
    n = 500
    t = np.arange(n) * 0.002
    v = np.column_stack([np.zeros(n), scale * np.sin(t), np.zeros(n)])
    return RunResult("s", law, 0.002, 1, t, v, v, v, v, 0.5 * v, v,
                     {k: v for k in names})


def test_the_figure_marks_events_labels_units_and_keeps_legends_off_the_data(tmp_path):
    import matplotlib.pyplot as plt
    ad, nom, des = _run("l1", L1, 1.0), _run("off", (), 1.1), _run("off", (), 0.9)
    fig = comparison_figure(ad, nom, des, "t", EVENTS)
    try:
        axs = fig.axes
        fig.canvas.draw()                             # lays the figure out: the extents below
        assert len(axs) == 2 + 4                      # theta, torque, 4 estimate units
        for ax in axs:
            label = ax.get_ylabel()
            assert label.endswith("]") and "[" in label, label
            xs = sorted(float(ln.get_xdata()[0]) for ln in ax.get_lines()
                        if ln.get_linestyle() == "--" and len(ln.get_xdata()) == 2
                        and ln.get_xdata()[0] == ln.get_xdata()[1])
            assert xs == [0.4, 0.6, 0.8]             # every event on every panel
            leg = ax.get_legend()
            assert leg.get_window_extent().x0 > ax.get_window_extent().x1  # right of the data
        assert [a.get_ylabel() for a in axs[2:]] == [
            "estimates [N m s/rad]", "estimates [-]", "estimates [N m]", "estimates [rad/s]"]
        texts = [t.get_text() for t in axs[0].texts]
        assert texts == ["load 0.5 kg, arm 3", "d = -12 %, motor 2", "clear"]
        theta = {ln.get_label(): ln for ln in axs[0].get_lines()}
        law, off = theta["l1 enabled"], theta["adaptive disabled"]
        assert law.get_zorder() > off.get_zorder() and law.get_linewidth() < off.get_linewidth()
        assert axs[-1].get_xlabel() == "t [s]"
    finally:
        plt.close(fig)
    plot_comparison(tmp_path / "f.png", ad, nom, des, "t", EVENTS)
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
