"""One figure of alpha1, alpha2, lambda and sigma converging in the pinned-law cases.

Usage: ``python benchmarks/plot_pinned_laws.py OUT.png``

The cases are those of tests/unit/test_law_pinned.py, run on the exact plant of
tests/support/pinned.py: a damping offset dA = -0.1 N m s/rad (alpha1 -> -0.1), a motor gain
b = 0.7 with a probe on u_a (alpha2 -> -0.3, lambda -> 0.7), and a constant torque of
0.5 N m from t = 1 s (sigma -> 0.5 N m). Prints each estimate's final value and the time from
which it stays within its test's band.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support
from support import pinned  # noqa: E402

PITCH = 1
ALPHAS = (2000.0, 2000.0, 0.0, 2000.0, 0.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="figure path (PNG)")
    a = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    damping = pinned.run(pinned.l1(gamma=ALPHAS),
                         pinned.Plant(damping_nm_s_rad=(-0.02, -0.12, -0.02)), 6.0)
    gain = pinned.run(pinned.l1(gamma=ALPHAS),
                      pinned.Plant(b_b=(1.0, 0.7, 1.0), b_a=(1.0, 0.7, 1.0),
                                   probe=((), ((0.3, 11.0), (0.2, 2.3)), ())), 8.0)
    torque = pinned.run(pinned.l1(), pinned.Plant(d_nm=(0.0, 0.5, 0.0), d_on_s=1.0), 4.0)
    panels = [("alpha1 [N m s/rad]: damping offset -0.1", damping, "alpha1", -0.1, 0.01),
              ("alpha2 [-]: motor gain 0.7", gain, "alpha2", -0.3, 0.02),
              ("lambda [-]: motor gain 0.7", gain, "lam", 0.7, 0.02),
              ("sigma [N m]: 0.5 N m from 1 s", torque, "sigma", 0.5, 0.01)]
    fig, axs = plt.subplots(4, 1, figsize=(8, 9))
    for ax, (title, h, name, target, tol) in zip(axs, panels):
        ax.plot(h.t_s, h.est[name][:, PITCH], "r", lw=1, label=f"{name} estimate")
        ax.axhline(target, color="k", ls=":", lw=1, label="true value")
        ax.axhspan(target - tol, target + tol, color="0.85")
        ax.set_title(title, fontsize=9)
        ax.legend(loc="lower right", fontsize=8)
        t_in = h.settle_s(name, PITCH, target, tol)
        print(f"{name:7s} true {target:+.3f}  final {h.est[name][-1, PITCH]:+.4f}  "
              f"within +-{tol} from {t_in:.3f} s")
    axs[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
