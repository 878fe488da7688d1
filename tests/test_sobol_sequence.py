"""probability.sobol_sequence: scipy's scrambled Sobol' points, bit for bit, without
importing scipy.stats (the import is most of a Sobol' study's design time)."""
from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
from scipy.stats import qmc

from spart_uq.probability import sobol_sequence


def scipys(d, n, seed):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # n not a power of 2
        return qmc.Sobol(d=d, scramble=True, seed=seed).random(n)


@pytest.mark.parametrize("d", [1, 2, 7, 14, 41])
@pytest.mark.parametrize("n", [1, 2, 5, 64, 1000])
def test_the_points_are_scipys(d, n):
    for seed in (1, 20261213, 2**32 - 1):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ours = sobol_sequence.scrambled_sobol(d, n, seed)
        theirs = scipys(d, n, seed)
        assert ours.dtype == theirs.dtype == np.float64 and ours.shape == theirs.shape
        np.testing.assert_array_equal(ours, theirs)


def test_the_direction_numbers_are_scipys_unscrambled_sequence():
    # unscrambled, scipy's points are the direction numbers' Gray-code XORs: its
    # first 2^k points after 0 are v_0, v_0 ^ v_1, v_1, ... in units of 2^-30
    v = sobol_sequence.direction_numbers(9)
    plain = qmc.Sobol(d=9, scramble=False).random(8)
    gray = [i ^ (i >> 1) for i in range(8)]
    expect = np.array([[np.bitwise_xor.reduce([int(v[j, b]) for b in range(3) if g >> b & 1]
                                              + [0]) for j in range(9)] for g in gray])
    np.testing.assert_array_equal(plain, expect / 2**30)
    # dimension 1 is van der Corput's: 2^29, 2^28, ...; dimension 2 (x + 1) pinned
    np.testing.assert_array_equal(v[0, :4], [2**29, 2**28, 2**27, 2**26])
    np.testing.assert_array_equal(v[1, :4], [2**29, 3 * 2**28, 5 * 2**27, 15 * 2**26])


def test_the_first_points_pinned():
    # stored: a change of the scramble's draws or of the bit order moves them
    u = sobol_sequence.scrambled_sobol(3, 4, 2026)
    np.testing.assert_array_equal(u, PINNED)


PINNED = [[0.7326347911730409, 0.28232098277658224, 0.12710404116660357],
          [0.37321824859827757, 0.8812218718230724, 0.590187874622643],
          [0.15939275827258825, 0.21861718874424696, 0.3841703748330474],
          [0.7999759735539556, 0.617778442800045, 0.8350765621289611]]


def test_a_count_not_a_power_of_2_warns_as_scipy_does():
    with warnings.catch_warnings(record=True) as theirs:
        warnings.simplefilter("always")
        qmc.Sobol(d=3, scramble=True, seed=7).random(48)
    for n in (3, 48, 100):
        with warnings.catch_warnings(record=True) as ours:
            warnings.simplefilter("always")
            sobol_sequence.scrambled_sobol(3, n, 7)
        assert [str(w.message) for w in ours] == [str(w.message) for w in theirs]
        assert ours[0].category is UserWarning
        assert ours[0].filename == __file__    # the caller's line, as scipy's stacklevel
    for n in (1, 2, 4, 64):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            sobol_sequence.scrambled_sobol(3, n, 7)


def test_with_scipys_data_file_scipys_engine_is_not_used(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("qmc.Sobol called")
    monkeypatch.setattr(qmc, "Sobol", refuse)
    assert sobol_sequence.scrambled_sobol(5, 16, 3).shape == (16, 5)


def test_without_scipys_data_file_scipys_engine_gives_the_same_points(monkeypatch):
    monkeypatch.setattr(sobol_sequence, "_joe_kuo", lambda: None)
    assert sobol_sequence.direction_numbers(4) is None
    np.testing.assert_array_equal(sobol_sequence.scrambled_sobol(4, 32, 3), scipys(4, 32, 3))


def test_more_dimensions_than_the_data_file_go_to_scipy(monkeypatch):
    poly, vinit = sobol_sequence._joe_kuo()
    monkeypatch.setattr(sobol_sequence, "_joe_kuo", lambda: (poly[:3], vinit[:3]))
    assert sobol_sequence.direction_numbers(4) is None
    assert sobol_sequence.direction_numbers(3) is not None
    np.testing.assert_array_equal(sobol_sequence.scrambled_sobol(4, 16, 5), scipys(4, 16, 5))


def test_a_sobol_design_does_not_import_scipy_stats():
    code = ("import sys\n"
            "from spart_uq.probability.sampling import sobol_design\n"
            "u = sobol_design(['a', 'b', 'c'], 64, second_order=True, seed=5)\n"
            "print(u.shape, 'scipy.stats' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[-1] == "False", out
