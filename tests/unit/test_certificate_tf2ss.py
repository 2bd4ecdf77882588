"""certificate.tf2ss gives scipy.signal.tf2ss's arrays bit for bit (the L1 norms, and so
``mavaug reproduce --json``'s certificate figures, do not move), on random proper systems of
order 1 to 7, with leading zeros in the numerator and badly scaled coefficients."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import signal

from mavaug.analysis.certificate import tf2ss

pytestmark = pytest.mark.unit


def test_tf2ss_is_scipys_bit_for_bit():
    rng = np.random.default_rng(7)
    for _ in range(500):
        k = int(rng.integers(2, 9))
        den = rng.normal(size=k) * 10.0 ** rng.integers(-3, 4)
        num = rng.normal(size=int(rng.integers(1, k + 1))) * 10.0 ** rng.integers(-3, 4)
        if rng.random() < 0.2:
            num[0] = 0.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")           # scipy's BadCoefficients on num[0] = 0
            want = signal.tf2ss(num, den)
        got = tf2ss(num, den)
        for w, g in zip(want, got):
            assert w.shape == g.shape and np.array_equal(w, g), (num, den)


def test_tf2ss_refuses_an_improper_system_in_one_line():
    with pytest.raises(ValueError, match="len\\(num\\) <= len\\(den\\)"):
        tf2ss([1.0, 2.0, 3.0], [1.0, 1.0])
