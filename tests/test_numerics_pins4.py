"""simulate_arrays and integrate.py's helpers, pinned where the mutation run left survivors.

Written from mutation testing (docs/mutation.md, fifth session, target
``numerics --only integrate.py simulate.py``): ``simulate_arrays`` was checked
against ``simulate`` only by a calibration test file, out of the numerics
target's selection, so its mutants had no test there.
"""
from __future__ import annotations

import numpy as np
import pytest

from spart_uq import simulate
from spart_uq.numerics.simulate import simulate_arrays

#: three rows: no propellant, 30 kg and 18 kg, on a 60 degree path (gravity counts)
ROWS = {"M0": np.array([300.0, 450.0, 533.0]), "M_ch": np.array([0.0, 30.0, 18.0]),
        "V_ent": np.array([300.0, 320.0, 80.0]), "theta_deg": 60.0}

#: simulate_arrays(ROWS) with the default options, recorded 2026-12-18
GOLDEN_DEFAULT = {
    "L_in": [53.062777027909085, 83.50997493766204, 35.29407840817671],
    "L_vopt": [53.062777027909085, 67.25477543762157, 15.61640381621713],
    "L_ps": [0.0, 77.18290735753965, 47.03234420398247],
    "L_v0": [0.0, 15.054359382800321, 18.922626944084588],
    "L_tot": [53.062777027909085, 159.49204217796154, 81.57137496428419],
    "T_ps": [0.0, 1.5493371137751881, 0.9441074315265627],
    "V_opt": [49.816729149069516] * 3,
    "omega_end": [350.0] * 3,
}

#: L_tot of simulate_arrays(ROWS, **option), recorded 2026-12-18: each option moves it
GOLDEN_L_TOT = [
    ({"spin": "dynamic"}, [51.970903644875506, 155.8043493426967, 79.95890899752528]),
    ({"engine": "constant_thrust"}, [53.062777027909085, 159.52640979665875, 81.55355351992026]),
    ({"v_opt": "numeric"}, [53.062777027909085, 159.40980400922703, 81.5118097591957]),
    ({"v_opt": 150.0}, [53.062777027909085, 124.30246665178636, 79.28947367404291]),
    ({"gravity": False}, [51.66764349924686, 151.0945258125253, 74.33958766657635]),
    ({"chunk_size": 2}, GOLDEN_DEFAULT["L_tot"]),
]


def test_simulate_arrays_defaults_give_the_stored_numbers():
    out = simulate_arrays(ROWS)
    assert list(out) == list(GOLDEN_DEFAULT) + ["status"]
    for k, v in GOLDEN_DEFAULT.items():
        np.testing.assert_allclose(out[k], v, rtol=1e-12, atol=0, err_msg=k)
    assert out["status"].dtype == np.int8 and out["status"].tolist() == [0, 0, 0]
    frame = simulate(ROWS)      # the same defaults as simulate's
    for k in GOLDEN_DEFAULT:
        np.testing.assert_array_equal(out[k], frame[k].to_numpy(), err_msg=k)


@pytest.mark.parametrize("opts,L_tot", GOLDEN_L_TOT, ids=[str(o) for o, _ in GOLDEN_L_TOT])
def test_simulate_arrays_hands_on_each_option(opts, L_tot):
    out = simulate_arrays(ROWS, **opts)
    np.testing.assert_allclose(out["L_tot"], L_tot, rtol=1e-12, atol=0)
    frame = simulate(ROWS, **opts)
    for k in GOLDEN_DEFAULT:
        np.testing.assert_array_equal(out[k], frame[k].to_numpy(), err_msg=k)
    np.testing.assert_array_equal(out["status"], frame["status"].cat.codes.to_numpy())


# --------------------------------------------------------------------------
# integrate._cubic_root_closed: the branch edges and guards
# --------------------------------------------------------------------------

def _closed(a2, a1, a0):
    from spart_uq.numerics.integrate import _cubic_root_closed
    return _cubic_root_closed(*(np.asarray(v, dtype=float) for v in (a2, a1, a0)))


@pytest.mark.parametrize("a2,a1,a0,root", [
    (0.0, -3.0, 2.0, 1.0),     # (V - 1)^2 (V + 2): disc is exactly 0
    (-3.0, 0.0, 4.0, 2.0),     # (V - 2)^2 (V + 1)
])
def test_closed_root_of_a_double_root_is_the_largest(a2, a1, a0, root):
    # disc = 0 is the three-root branch (the docstring's "disc <= 0 the largest"),
    # whose largest root is the double one; the one-root formula gives the simple root
    r = _closed([a2], [a1], [a0])
    assert abs(r[0] - root) < 1e-7


def test_closed_root_where_the_cardano_sum_would_cancel():
    # V^3 + 1e-6 V + 0.5: Q = 0.5 > 0 takes u = cbrt(-Q/2 - sqrt(disc)); the other
    # sign (-Q/2 + sqrt(disc), with sqrt(disc) = Q/2 to rounding) cancels to 0
    r = _closed([0.0], [1e-6], [0.5])
    real = np.roots([1.0, 0.0, 1e-6, 0.5])
    real = real[np.abs(real.imag) < 1e-9].real
    np.testing.assert_allclose(r, real, rtol=1e-13)
    assert r[0] == pytest.approx(-0.7937001060104164, rel=1e-13)


def test_closed_root_without_a_warning_at_its_guards():
    # V^3 - 3V (Q = 0: u = 0, guarded), V^3 - 3V + 3 and V^3 - 3V - 3 (one root,
    # where |4Q/m^3| = 1.5 is clipped before the arccos of the unused branch) and
    # V^3 (all 0): every guard keeps numpy silent
    import warnings
    a2, a1, a0 = [0.0] * 4, [-3.0, -3.0, -3.0, 0.0], [0.0, 3.0, -3.0, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = _closed(a2, a1, a0)
    np.testing.assert_allclose(r, [np.sqrt(3.0), -2.1038034027355366, 2.1038034027355366, 0.0],
                               rtol=1e-14, atol=0)


@pytest.mark.parametrize("a,b", [(-6.0, 7.0), (-7.0, -29.0)])
def test_closed_root_where_rounding_puts_the_cosine_past_one(a, b):
    # (V - a)^2 (V - b), integer coefficients: disc rounds to <= 0 and 4Q/m^3 to just
    # past -1 (a < b) or +1 (a > b); the clip to [-1, 1] keeps the arccos finite
    a2, a1, a0 = -(2 * a + b), a * a + 2 * a * b, -a * a * b
    r = _closed([a2], [a1], [a0])
    assert abs(r[0] - max(a, b)) < 1e-9 * abs(max(a, b))


# --------------------------------------------------------------------------
# RationalAntiderivative: broadcasting, put, the pole-free rows
# --------------------------------------------------------------------------

def _integrand(n2, n1, n0, c3, r, s, q):
    return lambda V: (n2 * V * V + n1 * V + n0) / (c3 * (V - r) * (V * V + s * V + q))


def _written_out(V, n2, n1, n0, c3, r, s, q):
    """G(V) by the partial fractions of the class's docstring, one row."""
    A = (n2 * r * r + n1 * r + n0) / (r * r + s * r + q)
    C = n2 - A
    E = n1 - A * s + r * C
    h = 0.5 * s
    w2 = q - h * h
    w = np.sqrt(abs(w2))
    if w2 > 0:
        tail = (E - C * h) / w * np.arctan((V + h) / w)
    else:
        tail = (E - C * h) / (2 * w) * np.log(abs((V + h - w) / (V + h + w)))
    pole = 0.0 if A == 0 else A * np.log(abs(V - r))
    return (pole + 0.5 * C * np.log(abs(V * V + s * V + q)) + tail) / c3


#: (n2, n1, n0, c3, r, s, q) and an interval free of roots: complex pair, real pair
#: (V^2 - V - 6 = (V - 3)(V + 2)), and a pole-free row (r = 0 and N(0) = 0)
ROWS_RA = [((1.5, 0.7, 2.0, 2.0, -5.0, 2.0, 10.0), (1.0, 6.0)),
           ((1.5, 0.7, 2.0, 2.0, -5.0, -1.0, -6.0), (4.0, 9.0)),
           ((1.5, 0.7, 0.0, 2.0, 0.0, 2.0, 10.0), (0.0, 5.0))]


def _ra(rows):
    from spart_uq.numerics.integrate import rational_antiderivative
    cols = [np.array(c) for c in zip(*rows)]
    n0 = cols[2] if np.any(cols[2]) else 0.0
    return rational_antiderivative(cols[0], cols[1], n0, *cols[3:])


@pytest.mark.parametrize("i", range(len(ROWS_RA)))
def test_rational_antiderivative_is_its_partial_fractions(i):
    from scipy.integrate import quad
    coef, (lo, hi) = ROWS_RA[i]
    G = _ra([coef])
    want = quad(_integrand(*coef), lo, hi, epsabs=0, epsrel=1e-13)[0]
    with np.errstate(divide="ignore", invalid="ignore"):   # the pole-free row's V = r
        for V in (lo, 0.5 * (lo + hi), hi):
            assert G(np.array([V]))[0] == pytest.approx(_written_out(V, *coef), rel=1e-13,
                                                        abs=1e-14)
        assert G.between(np.array([hi]), np.array([lo]))[0] == pytest.approx(want, rel=1e-11)


def test_rational_antiderivative_put_takes_the_rows_real_and_pole_free_flags():
    # a G of two complex-pair rows, built by the constructor; its second row is
    # then replaced by a real-pair row, its first by a pole-free one: each row then
    # gives what the replacing antiderivative gives alone
    from scipy.integrate import quad
    G = _ra([ROWS_RA[0][0], ROWS_RA[0][0]])
    assert not G.any_real and not G.any_pole_free
    G.put(np.array([1]), _ra([ROWS_RA[1][0]]))
    assert G.any_real and not G.any_pole_free
    G.put(np.array([0]), _ra([ROWS_RA[2][0]]))
    assert G.any_real and G.any_pole_free
    (c0, (lo0, hi0)), (c1, (lo1, hi1)) = ROWS_RA[2], ROWS_RA[1]
    want = [quad(_integrand(*c), lo, hi, epsabs=0, epsrel=1e-13)[0]
            for c, lo, hi in ((c0, lo0, hi0), (c1, lo1, hi1))]
    with np.errstate(divide="ignore", invalid="ignore"):   # the pole-free row's V = r
        got = G.between(np.array([hi0, hi1]), np.array([lo0, lo1]))
        at_lo = G(np.array([lo0, lo1]))
    np.testing.assert_allclose(got, want, rtol=1e-11)
    np.testing.assert_allclose(at_lo, [_written_out(lo0, *c0), _written_out(lo1, *c1)],
                               rtol=1e-13)


@pytest.mark.parametrize("wide", [0, 1])
def test_rational_antiderivative_broadcasts_a_numerator_over_one_cubic(wide):
    # n2 (or n1) of shape (2, m) against r, s, q of shape (m,): two numerators over
    # the same cubics (the docstring's "arrays of any shape broadcast")
    from spart_uq.numerics.integrate import rational_antiderivative
    coefs = [ROWS_RA[0][0], ROWS_RA[1][0]]
    n2, n1, n0, c3, r, s, q = (np.array(c) for c in zip(*coefs))
    scale = np.array([[1.0], [3.0]])
    num = [n2, n1]
    num[wide] = num[wide] * scale
    G = rational_antiderivative(num[0], num[1], n0, c3, r, s, q)
    V_lo, V_hi = np.array([1.0, 4.0]), np.array([6.0, 9.0])
    got = G.between(V_hi, V_lo)
    assert got.shape == (2, 2)
    for k in range(2):
        for j in range(2):
            row = [n2[j], n1[j], n0[j], c3[j], r[j], s[j], q[j]]
            row[wide] *= scale[k, 0]
            G1 = rational_antiderivative(*(np.array([v]) for v in row))
            assert got[k, j] == pytest.approx(G1.between(V_hi[j:j + 1], V_lo[j:j + 1])[0],
                                              rel=1e-14)
            assert G(V_hi)[k, j] == pytest.approx(_written_out(V_hi[j], *row), rel=1e-13)


# --------------------------------------------------------------------------
# collocate: the guess and the step length
# --------------------------------------------------------------------------

def test_collocate_one_sweep_from_a_guess_is_y0_plus_h_A_f():
    from spart_uq.numerics.integrate import collocate, gauss_collocation
    table = gauss_collocation(3)
    _, A, _ = table
    lam = np.array([-2.0, 0.5])
    y0, h = np.array([1.0, 2.0]), np.array([0.1, 0.3])
    guess = np.array([[0.9, 2.1], [0.8, 2.2], [0.7, 2.3]])
    Y, F = collocate(lambda Y: lam * Y, y0, h, table, 1, guess=guess)
    want = y0 + h * (A @ (lam * guess))
    np.testing.assert_allclose(Y, want, rtol=1e-15)
    np.testing.assert_array_equal(F, lam * Y)
    Y0, _ = collocate(lambda Y: lam * Y, y0, h, table, 0, guess=guess)
    np.testing.assert_array_equal(Y0, guess)


# --------------------------------------------------------------------------
# cubic_factor: Newton's root where it has converged, whatever r0's dtype
# --------------------------------------------------------------------------

def test_cubic_factor_keeps_newtons_root_where_its_last_step_is_small(monkeypatch):
    # (V + 50)(V^2 + 2V + 400) from -51 in 4 steps: the last step is 5.3e-11, under
    # the bound 1e-10 (|r| + |a2|) = 1.0e-8 (and over 1e-10 / (|r| + |a2|), with
    # |a2| > |r|); V^3 + 3V from 0: a step of exactly 0 against a bound of 0.
    # Neither row goes to the closed form, integer start values neither.
    from spart_uq.numerics import integrate
    sent = []
    real = integrate._cubic_root_closed
    monkeypatch.setattr(integrate, "_cubic_root_closed",
                        lambda *a: sent.append(len(a[0])) or real(*a))
    a2, a1, a0 = np.array([52.0, 0.0]), np.array([500.0, 3.0]), np.array([20000.0, 0.0])
    for r0 in (np.array([-51.0, 0.0]), np.array([-51, 0])):
        r, s, q = integrate.cubic_factor(a2, a1, a0, r0, iterations=4)
        assert r.dtype == np.float64
        np.testing.assert_allclose(r, [-50.0, 0.0], rtol=1e-15, atol=0)
        np.testing.assert_allclose(s, [2.0, 0.0], rtol=1e-14, atol=0)
        np.testing.assert_allclose(q, [400.0, 3.0], rtol=1e-14, atol=0)
    assert sent == []


def test_abs_excess_reflects_a_ratio_below_minus_one():
    from spart_uq.numerics.integrate import _abs_excess
    z = np.array([-1.5, -3.0, -1.0, -0.5, 2.0])
    np.testing.assert_array_equal(_abs_excess(z), [-0.5, 1.0, -1.0, -0.5, 2.0])


def test_rational_antiderivative_with_a_scalar_constant_term():
    from spart_uq.numerics.integrate import rational_antiderivative
    for n0 in (1.0, 0.0, 2.5):
        coef = (1.5, 0.7, n0, 2.0, -5.0, 2.0, 10.0)
        G = rational_antiderivative(np.array([1.5]), np.array([0.7]), n0,
                                    *(np.array([v]) for v in coef[3:]))
        assert G(np.array([3.0]))[0] == pytest.approx(_written_out(3.0, *coef), rel=1e-13)


def test_rational_antiderivative_part_takes_its_rows_flags():
    # a leading axis of two (two masses, as mission.py's G.part(0)): the first part
    # holds a real-pair row and a pole-free one, the second neither
    from scipy.integrate import quad
    c_cx, c_re, c_pf = ROWS_RA[0][0], ROWS_RA[1][0], ROWS_RA[2][0]
    grid = [[c_re, c_pf], [c_cx, c_cx]]
    n2, n1, n0, c3, r, s, q = (np.array([[row[k] for row in part] for part in grid])
                               for k in range(7))
    from spart_uq.numerics.integrate import rational_antiderivative
    G = rational_antiderivative(n2, n1, n0, c3, r, s, q)
    lo = np.array([[4.0, 0.0], [1.0, 1.0]])
    hi = np.array([[9.0, 5.0], [6.0, 6.0]])
    for i in range(2):
        Gi = G.part(i)
        assert Gi.any_real == Gi.any_pole_free == (i == 0)
        with np.errstate(divide="ignore", invalid="ignore"):   # the pole-free row's V = r
            got = Gi.between(hi[i], lo[i])
        want = [quad(_integrand(*grid[i][j]), lo[i, j], hi[i, j], epsabs=0, epsrel=1e-13)[0]
                for j in range(2)]
        np.testing.assert_allclose(got, want, rtol=1e-11)


# --------------------------------------------------------------------------
# simulate's checks and guards that the numerics selection did not reach
# --------------------------------------------------------------------------

def test_a_matched_climb_without_thrust_is_refused_naming_the_row():
    # nominal V_opt = sqrt(F0/B) = 49.816729149069516 m/s.  Row 0 enters exactly at
    # V_opt (no climb), row 1 below it without propellant, row 2 below it with 0.5 kg
    # and R = 0 (refused), row 3 above it: only row 2 is refused, before any row is
    # solved; given R = 0.5 N it climbs, and rows 0 and 3 keep R = 0
    rows = {"V_ent": np.array([49.816729149069516, 10.0, 20.0, 300.0]),
            "M_ch": np.array([30.0, 0.0, 0.5, 30.0]), "R": 0.0}
    with pytest.raises(ValueError) as e:
        simulate(rows)
    assert str(e.value) == (
        "input 'R' must be > 0 where a row enters below V_opt with propellant "
        "(engine='matched' climbs to V_opt at thrust R); row 2: V_ent=20.0 < "
        "V_opt=49.816729149069516, R=0.0")
    out = simulate({**rows, "R": np.array([0.0, 0.0, 0.5, 0.0])})
    np.testing.assert_allclose(out["L_tot"], [98.2290841433049, 1.208542999241345,
                                              4.521796955247708, 175.29712216910275],
                               rtol=1e-12)
    assert out["T_ps"].iloc[2] == pytest.approx(2620.0, rel=1e-12)   # 0.5 kg at 0.5 N
    # the constant-thrust engine ignites at V_opt and never climbs: rows carrying
    # propellant need R > 0 for the burn's length alone, and are solved
    out = simulate({**rows, "R": np.array([5000.0, 0.0, 5000.0, 5000.0])},
                   engine="constant_thrust")
    assert list(out["status"]) == ["ok"] * 4


def test_the_numeric_v_opt_of_an_overflowing_row_is_silent():
    # F0 / B = 1e600 overflows: the row's V_opt is NaN without a numpy warning (the
    # rule's Newton iteration runs under errstate), and its neighbour is unaffected
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = simulate({"F0": [1e300, 26000.0], "B": [1e-300, 11.5]}, v_opt="numeric")
    assert np.isnan(out["V_opt"].iloc[0]) and out["status"].iloc[0] != "ok"
    assert out["V_opt"].iloc[1] == pytest.approx(48.096270844620705, rel=1e-12)
    assert out["L_tot"].iloc[1] == pytest.approx(140.50020229969599, rel=1e-12)


# --------------------------------------------------------------------------
# legendre_gauss: the stored bits of two more node counts
# --------------------------------------------------------------------------

#: legendre_gauss(s)'s bits, recorded 2026-12-18 (tests/test_gauss_tables.py holds s = 5
#: and 6, the spin tiers'). For s = 8 Newton's iteration ends in an ulp-sized cycle,
#: not at a fixed point, so its bits are those after the loop's 100 steps; s = 4's
#: weights differ by ulps where the derivative after the loop is changed.
GAUSS_BITS = {
    4: (['-0x1.b8e6dbcf63985p-1', '-0x1.5c23fd9dd3dfdp-2', '0x1.5c23fd9dd3dfdp-2',
         '0x1.b8e6dbcf63985p-1'],
        ['0x1.64340f7e7b669p-2', '0x1.4de5f840c24cap-1', '0x1.4de5f840c24cap-1',
         '0x1.64340f7e7b669p-2']),
    8: (['-0x1.ebab1cb0acc67p-1', '-0x1.97e4ab249f41fp-1', '-0x1.0d129583284b4p-1',
         '-0x1.77ac94f3c7345p-3', '0x1.77ac94f3c7345p-3', '0x1.0d129583284b4p-1',
         '0x1.97e4ab249f41fp-1', '0x1.ebab1cb0acc67p-1'],
        ['0x1.9ea1d04ca036ep-4', '0x1.c76fb531d2b95p-3', '0x1.413c50a255617p-2',
         '0x1.736360b199343p-2', '0x1.736360b199343p-2', '0x1.413c50a255617p-2',
         '0x1.c76fb531d2b95p-3', '0x1.9ea1d04ca036ep-4']),
}


@pytest.mark.parametrize("s", sorted(GAUSS_BITS))
def test_legendre_gauss_gives_the_stored_bits(s):
    from spart_uq.numerics.integrate import legendre_gauss
    x, w = legendre_gauss(s)
    assert [v.hex() for v in x] == GAUSS_BITS[s][0]
    assert [v.hex() for v in w] == GAUSS_BITS[s][1]
