"""The numerics' own choices against their definitions (docs/mutation.md, target ``numerics``).

The mission tests (test_accuracy.py, test_fast_paths.py, ...) check whole missions
against the reference integrator at the 1e-6 accuracy contract; a change inside a
switch search or a step count often stays below it.  These tests take the helpers
alone, on problems whose answer is known in closed form (an RK4 step is exact for a
rate that is a cubic in s alone; regula falsi for a linear switch), or pin the
numbers of the current code (stored, at rtol 1e-12) beside a closed-form check at
the accuracy the method promises.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spart_uq import simulate
from spart_uq.numerics import coast, mission
from spart_uq.numerics import switching as sw

GOLDEN = Path(__file__).resolve().parent / "golden" / "numerics_missions.json"

#: golden values of the current code: changes far below the accuracy contract still
#: show, and a change of a method that moves them updates them here, saying why
GOLD = dict(rtol=1e-12, atol=0.0)


# --------------------------------------------------------------------------
# Whole missions: every regime the accuracy tests check against the reference
# --------------------------------------------------------------------------

def _cases():
    """The stored cases; one that fails where the file is missing (record() writes it)."""
    if not GOLDEN.exists():
        return [dict(id="missing")]
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("case", _cases(), ids=lambda c: c["id"])
def test_missions_are_the_stored_numbers(case):
    """simulate's outputs on the inputs of every reference check of test_accuracy.py and
    test_edge_regimes.py (recorded there, each within 1e-6 of the reference when stored:
    :func:`record`), to rtol 1e-12 (the ulps that numpy's vectorised exp and log may
    differ by between CPUs), and the statuses exactly."""
    assert "inputs" in case, f"{GOLDEN} is missing: python tests/test_numerics_pins.py"
    out = simulate(pd.DataFrame(case["inputs"]), spin=case["spin"], engine=case["engine"],
                   **case["kw"])
    for k, want in case["outputs"].items():
        if k == "status":
            assert list(out[k].astype(str)) == want, k
        else:
            np.testing.assert_allclose(out[k].to_numpy(), np.array(want, dtype=float),
                                       err_msg=k, **GOLD)


class _Recorder:
    """A pytest plugin: each reference check of the collected test modules (their
    ``check``, from _reference_check.py) is run as before and its case kept."""

    def __init__(self):
        self.cases = []

    def pytest_collection_modifyitems(self, items):
        for mod in {item.module for item in items}:
            if hasattr(mod, "check") and not getattr(mod.check, "recording", False):
                mod.check = self._wrap(mod.check)

    def _wrap(self, check):
        def recorded(points, spin, engine, **kw):
            out = check(points, spin, engine, **kw)      # within 1e-6 of the reference
            self.cases.append(dict(
                spin=spin, engine=engine, kw=kw,
                inputs={k: [float(x) for x in points[k]] for k in points},
                outputs={k: ([str(x) for x in out[k]] if k == "status"
                             else [float(x) for x in out[k]]) for k in out}))
            return out
        recorded.recording = True
        return recorded


#: cases of no reference check elsewhere, recorded (and checked) with them: (spin,
#: engine, kw, rows): SPIN_RESTART (test_edge_regimes.py) in strengthening soil, where
#: the restart's test reads the depth; spin lasting into the burn in soils of several
#: alpha (the spin-down's rows in two step counts)
EXTRA = [("dynamic", "matched", {}, ("SPIN_RESTART", {"alpha": 0.002})),
         ("dynamic", "matched", {}, dict(
             V_ent=[60.0, 80.0, 55.0, 70.0], omega0=[350.0, 400.0, 100.0, 300.0],
             M0=[533.0, 300.0, 450.0, 500.0], M_ch=[18.0, 60.0, 40.0, 200.0],
             alpha=[0.0, 0.004, 0.02, 0.05]))]


def _extra_cases(rec):
    import test_edge_regimes
    from _reference_check import check
    for spin, engine, kw, rows in EXTRA:
        if isinstance(rows, tuple):     # a row of test_edge_regimes, changed
            rows = {k: [v] for k, v in dict(getattr(test_edge_regimes, rows[0]), **rows[1]).items()}
        rec._wrap(check)(pd.DataFrame(rows), spin, engine, **kw)


def record(extra_only=False):
    """Rewrite tests/golden/numerics_missions.json from the current code: the cases of
    every reference check of test_accuracy.py and test_edge_regimes.py, and EXTRA, each
    checked against the reference as it is recorded (``extra_only``: EXTRA appended to
    the stored cases)."""
    rec = _Recorder()
    tests = Path(__file__).resolve().parent
    if extra_only:
        rec.cases = [c for c in _cases() if not c["id"].startswith("extra-")]
    else:
        code = pytest.main([str(tests / "test_accuracy.py"), str(tests / "test_edge_regimes.py"),
                            "-q", "-p", "no:cacheprovider"], plugins=[rec])
        if code:
            raise SystemExit(f"the reference checks failed (pytest exit {code}); nothing written")
        counts = {}
        for case in rec.cases:
            key = f"{case['spin']}-{case['engine']}"
            counts[key] = counts.get(key, 0) + 1
            case["id"] = f"{key}-{counts[key]}"
    n = len(rec.cases)
    _extra_cases(rec)
    for i, case in enumerate(rec.cases[n:]):
        case["id"] = f"extra-{case['spin']}-{case['engine']}-{i + 1}"
    GOLDEN.write_text(json.dumps(rec.cases, indent=1) + "\n")
    print(f"wrote {GOLDEN}: {len(rec.cases)} cases")


# --------------------------------------------------------------------------
# switching.py
# --------------------------------------------------------------------------

class _Block:
    """The rows' parameters of a toy spec: only ``take`` is used by switching."""

    def __init__(self, n):
        self.n = n

    def take(self, idx):
        return _Block(len(np.arange(self.n)[idx]))


def test_still_pass_places_each_linear_switch_exactly():
    # g_a = s - y0 (a threshold per row), g_b = y1 (s - 4): fires at s = 4 where y1 > 0
    s0 = np.array([0.0, 0.0, 1.0, 2.0, 0.0])
    s1 = np.array([10.0, 10.0, 5.0, 4.0, 8.0])
    y = (np.array([3.0, 7.0, 20.0, 20.0, -1.0]), np.array([1.0, 1.0, 1.0, -1.0, -1.0]))
    switches = [lambda s, y: s - y[0], lambda s, y: y[1] * (s - 4.0)]
    s, which = sw._still_pass(switches, s0, s1, y)
    # row 0: a at 3 (b at 4 later); row 1: b at 4 (a at 7 later); row 2: b at 4;
    # row 3: neither (b = 4 - s <= 0 throughout): s1; row 4: a already positive at
    # s0 (g0 > 0 is taken as 0, the switch at s0; b would give a negative fraction)
    np.testing.assert_array_equal(s, [3.0, 4.0, 4.0, 4.0, 0.0])
    np.testing.assert_array_equal(which, [0, 1, 1, -1, 0])
    assert which.dtype.kind == "i"


def test_rk4_until_ends_at_the_earliest_switch():
    # dv/ds = -1, dc/ds = 0: v = v0 - s (RK4 is exact), g0 = -v fires at s = v0,
    # g1 = s - c at s = c; both linear, so the root search is exact
    v0 = np.array([0.75, 3.0, 20.0, 2.2])
    c = np.array([9.0, 2.5, 9.0, 2.6])
    seen = []

    def rhs(s, y):
        return -np.ones_like(y[0]), np.zeros_like(y[1])

    def observe(y, fired):
        seen.append(fired.copy())

    s, (v, cc), which = sw.rk4_until(rhs, np.zeros(4), np.full(4, 4.0), (v0, c), 4,
                                     [lambda s, y: -y[0], lambda s, y: s - y[1]], observe)
    np.testing.assert_allclose(s, [0.75, 2.5, 4.0, 2.2], rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(v, [0.0, 0.5, 16.0, 0.0], rtol=1e-15, atol=1e-14)
    np.testing.assert_array_equal(cc, c)
    np.testing.assert_array_equal(which, [0, 1, -1, 0])
    # observe sees every step's end, with the rows that have fired so far
    assert len(seen) == 4
    np.testing.assert_array_equal(np.array(seen), [[True, False, False, False],
                                                   [True, False, False, False],
                                                   [True, True, False, True],
                                                   [True, True, False, True]])


def test_rk4_until_stops_stepping_once_every_row_has_fired():
    seen = []
    s, (v,), which = sw.rk4_until(lambda s, y: (-np.ones_like(y[0]),), np.zeros(2),
                                  np.full(2, 8.0), (np.array([0.5, 1.5]),), 8,
                                  [lambda s, y: -y[0]], lambda y, f: seen.append(f.copy()))
    assert len(seen) == 2
    np.testing.assert_allclose(s, [0.5, 1.5], rtol=1e-15)
    np.testing.assert_allclose(v, [0.0, 0.0], atol=1e-15)
    np.testing.assert_array_equal(which, [0, 0])


def test_rk4_until_takes_integer_input_as_float():
    # steps of 0.5 from integer s0 and y0: the state kept at a step's start is a float
    rhs = lambda s, y: (-np.ones_like(y[0], dtype=float),)   # noqa: E731
    s, (v,), which = sw.rk4_until(rhs, np.zeros(2, int), np.full(2, 4), (np.array([3, 7]),), 8,
                                  [lambda s, y: 0.25 - y[0]])
    # row 0 fires in the step from s = 2.5, v = 0.5
    np.testing.assert_allclose(s, [2.75, 4.0], rtol=1e-15)
    np.testing.assert_allclose(v, [0.25, 3.0], rtol=1e-14)
    np.testing.assert_array_equal(which, [0, -1])


def test_rk4_until_takes_the_first_of_two_switches_at_the_same_point():
    g = lambda s, y: s - y[0]   # noqa: E731
    s, _, which = sw.rk4_until(lambda s, y: (0.0 * y[0],), np.zeros(2), np.full(2, 4.0),
                               (np.array([1.5, 3.25]),), 4, [g, g])
    np.testing.assert_array_equal(s, [1.5, 3.25])
    np.testing.assert_array_equal(which, [0, 0])


def test_rk4_until_without_a_switch_returns_the_end():
    s1 = np.full(3, 2.0)
    s, (v,), which = sw.rk4_until(lambda s, y: (np.cos(s),), np.zeros(3), s1,
                                  (np.array([5.0, 6.0, 7.0]),), 16, [lambda s, y: -y[0]])
    assert s is s1
    # RK4's error at 16 steps is 1.3e-8 here (15 times that at 8)
    np.testing.assert_allclose(v, np.array([5.0, 6.0, 7.0]) + np.sin(2.0), rtol=2e-8)
    np.testing.assert_array_equal(which, [-1, -1, -1])


def test_switch_fraction_of_a_nonlinear_switch():
    # dy/ds = -y from y = 1: one RK4 step of length x h gives the Taylor polynomial
    # 1 - z + z^2/2 - z^3/6 + z^4/24, z = x h, and g = 0.5 - y turns positive at its
    # root (ln 2 up to RK4's error): Illinois reaches it to rounding
    s = np.array([0.0, 0.0, 1.0])
    y = (np.array([1.0, 1.0, np.exp(-1.0)]),)
    h = np.array([1.0, 0.6, 0.5])
    th = sw._switch_fraction(lambda s_, y_: (-y_[0],), lambda s_, y_: 0.5 - y_[0], s, y, h)
    roots = np.roots([1 / 24, -1 / 6, 0.5, -1.0, 0.5])
    z = min(r.real for r in roots if abs(r.imag) < 1e-12 and 0 < r.real < 1)
    np.testing.assert_allclose(th[0], z, rtol=1e-14)
    assert abs(th[0] - np.log(2.0)) > 1e-3      # the step's root, not ln 2
    # row 1 does not reach 0.5 within its step; row 2 is past it already at the
    # start (g > 0 there is taken as 0: the switch at the start)
    assert th[1] == np.inf and th[2] == 0.0


def test_switch_fraction_where_illinois_has_not_converged():
    # g = expm1(k (s - r)) on a step of length 1 with y constant: so convex that the
    # 12 Illinois steps end short of the root (r = 0.9 to 8.5e-9), so any change to
    # the iteration (which end is halved, by how much) moves theta
    y = (np.array([30.0, 60.0, 10.0]), np.array([0.9, 0.95, 0.3]))
    th = sw._switch_fraction(lambda s_, y_: (0.0 * y_[0], 0.0 * y_[1]),
                             lambda s_, y_: np.expm1(y_[0] * (s_ - y_[1])),
                             np.zeros(3), y, np.ones(3))
    np.testing.assert_allclose(th, y[1], rtol=2e-3)
    np.testing.assert_allclose(th, [0.8999999914915993, 0.9515911509773959,
                                    0.29987070501011664], rtol=1e-14)
    # and concave: the first step lands past the root, so the other end is halved first
    y = (y[0], np.array([0.1, 0.05, 0.7]))
    th = sw._switch_fraction(lambda s_, y_: (0.0 * y_[0], 0.0 * y_[1]),
                             lambda s_, y_: -np.expm1(-y_[0] * (s_ - y_[1])),
                             np.zeros(3), y, np.ones(3))
    np.testing.assert_allclose(th, y[1], rtol=4e-2)
    np.testing.assert_allclose(th, [0.10000000850840077, 0.04840884902260403,
                                    0.7001292949898833], rtol=1e-14)


class _Spec:
    """One switch variable v: free, dv/ds = rate(s); held at 0, released where
    release(s) > 0; the held regime is 'still' (y constant, release linear) if
    ``still``."""

    vars = (0,)

    def __init__(self, rate, release, still):
        self.rate, self.rel, self._still = rate, release, still

    def still(self, held):
        return self._still and held[0]

    def rates(self, P, s, y, held):
        return (0.0 * s if held[0] else self.rate(s)) + 0.0 * y[0],

    def release(self, P, s, y, j):
        return self.rel(s) + 0.0 * y[0]


def test_switching_holds_at_zero_and_releases_exactly():
    # v = 8 + s^2/2 - 5 s reaches 0 at s = 2 (the release s - 5 < 0 there: held);
    # released at s = 5 (the still pass, exact); then v = (s - 5)^2 / 2, 12.5 at s = 10.
    # RK4 is exact for a rate linear in s, and the stop is the root of a quadratic.
    spec = _Spec(lambda s: s - 5.0, lambda s: s - 5.0, True)
    n = 3
    s, (v,), done = sw.switching(_Block(n), np.zeros(n), (np.array([8.0, 8.0, 0.0]),),
                                 np.array([10.0, 4.0, 10.0]), 8, spec)
    # row 1 ends at s = 4, held; row 2 starts at 0, held (release < 0), released at 5
    np.testing.assert_allclose(s, [10.0, 4.0, 10.0], rtol=1e-15)
    np.testing.assert_allclose(v, [12.5, 0.0, 12.5], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(done, [True, True, True])


def _wavy_exact(v0, s_end, s0=0.0, drift=0.2):
    """The path from (s0, v0) of dv/ds = cos(s) - drift, held at v = 0 while the rate is
    <= 0, and its switches: (v at s_end, the switch points), by brentq on the closed form."""
    from scipy.optimize import brentq

    def release_after(s):       # where the rate next turns positive
        k = np.ceil((s + np.arccos(drift)) / (2 * np.pi))
        return 2 * np.pi * k - np.arccos(drift)

    s_r, v_r, points = s0, v0, []
    if v0 <= 0 and np.cos(s0) - drift <= 0:       # held at the start
        s_r = release_after(s0)
        if s_r >= s_end:
            return 0.0, points
        points.append(s_r)
    while True:
        def v(s, s_r=s_r, v_r=v_r):
            return v_r + np.sin(s) - np.sin(s_r) - drift * (s - s_r)
        grid = np.linspace(s_r + 1e-3, s_end, 4000)
        neg = np.flatnonzero(v(grid) < 0)
        if not neg.size:
            return v(s_end), points
        stop = brentq(v, grid[neg[0] - 1] if neg[0] else s_r + 1e-12, grid[neg[0]], xtol=1e-15)
        points.append(stop)
        s_r, v_r = release_after(stop), 0.0
        if s_r >= s_end:
            return 0.0, points
        points.append(s_r)


WAVY = _Spec(lambda s: np.cos(s) - 0.2, lambda s: np.cos(s) - 0.2, False)


def test_switching_through_several_stops_and_restarts():
    # rows from v0 = 0.5 to s_end = 10 and 13 (3 and 4 switches, a held and a free
    # end), and one with more switches than MAX_SWITCHES passes: not done
    s_end = np.array([10.0, 13.0, 60.0])
    s, (v,), done = sw.switching(_Block(3), np.zeros(3), (np.full(3, 0.5),), s_end, 64, WAVY)
    for i in range(2):
        exact, points = _wavy_exact(0.5, s_end[i])
        assert len(points) == [3, 4][i]
        np.testing.assert_allclose(v[i], exact, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(done, [True, True, False])
    np.testing.assert_array_equal(s[:2], s_end[:2])
    # the not-done row stopped at its 8th switch, inside [0, 60]
    assert s[2] == pytest.approx(_wavy_exact(0.5, 60.0)[1][sw.MAX_SWITCHES - 1], rel=1e-6)
    np.testing.assert_allclose(np.concatenate([s, v]), GOLD_WAVY, **GOLD)


def test_switching_takes_as_many_passes_as_switches():
    # each row from (s0, v0) to s_end, n = 64: A held at the start (rate < 0 at v = 0)
    # and B free (rate > 0), each with 7 switches before s_end: 8 passes, MAX_SWITCHES,
    # so done (a pass more would not be); C free from v0 = 0.5 > 0 where the rate is
    # < 0 (it stops, and ends before the next hold, which would forget the path); D held, then free over the last 0.29 of its span of 1 (32 steps, not 64);
    # E released 0.006 before its end (one step)
    s0 = np.array([np.pi, 0.0, np.pi, 4.2, np.pi])
    v0 = np.array([0.0, 0.0, 0.5, 0.0, 0.0])
    s_end = np.array([26.0, 23.0, 8.0, 5.2, 4.92])
    s, (v,), done = sw.switching(_Block(5), s0, (v0,), s_end, 64, WAVY)
    np.testing.assert_array_equal(done, [True] * 5)
    np.testing.assert_array_equal(s, s_end)
    for i in range(5):
        exact, points = _wavy_exact(v0[i], s_end[i], s0[i])
        assert len(points) == [7, 7, 2, 1, 1][i]
        # RK4 with steps of up to 0.4 in s, the switches' errors carried along: 3e-6
        np.testing.assert_allclose(v[i], exact, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(v, GOLD_PASSES, **GOLD)


#: test_switching_takes_as_many_passes_as_switches' v by the current code
GOLD_PASSES = [1.2950186174415688, 0.0, 1.3519035276692768, 0.03909062162833537,
               1.914740713753503e-05]


def test_switching_takes_integer_input_as_float():
    # the held-then-released toy path of test_switching_holds_at_zero_and_releases_exactly
    spec = _Spec(lambda s: s - 5.0, lambda s: s - 5.0, True)
    s, (v,), done = sw.switching(_Block(2), [0, 0], ([8, 0],), np.array([10.0, 10.0]), 8, spec)
    assert s.dtype == float and v.dtype == float
    np.testing.assert_allclose(v, [12.5, 12.5], rtol=1e-12)


class _TwoSpec:
    """Two switch variables: v0 as WAVY; v1 free at dv1/ds = s - 10, released where
    s > 10 (each variable's own release, by j)."""

    vars = (0, 1)

    def still(self, held):
        return False

    def rates(self, P, s, y, held):
        return (0.0 * s if held[0] else np.cos(s) - 0.2 + 0.0 * y[0],
                0.0 * s if held[1] else s - 10.0 + 0.0 * y[1])

    def release(self, P, s, y, j):
        return (np.cos(s) - 0.2 if j == 0 else s - 10.0) + 0.0 * y[0]


def test_switching_two_variables_each_released_by_its_own_test():
    # v0 from 0 (rate 0.8 > 0: free) switches 6 times before s = 20, v1 (held at 0,
    # its release s - 10 < 0) once, at s = 10: 8 passes, so done
    s, (a, b), done = sw.switching(_Block(1), np.zeros(1), (np.zeros(1), np.zeros(1)),
                                   np.full(1, 20.0), 64, _TwoSpec())
    assert done[0] and s[0] == 20.0
    exact, points = _wavy_exact(0.0, 20.0)
    assert len(points) == 6
    np.testing.assert_allclose(a, exact, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(b, 50.0, rtol=1e-12)


#: test_switching_through_several_stops_and_restarts' s and v by the current code
GOLD_WAVY = [10.0, 13.0, 23.76330282271378, 0.0, 1.0393494540361894, 0.0]



# --------------------------------------------------------------------------
# coast.py: is the drag cubic positive on (0, v_hi]?
# --------------------------------------------------------------------------

#: (c3, c2, c1, c0, v_hi, positive on (0, v_hi]) -- every branch of _cubic_positive
CUBICS = [
    (1.0, 2.0, 3.0, 4.0, 10.0, True),       # every coefficient > 0: the quick test
    (1.0, 0.0, -3.0, 1.5, 2.0, False),      # min at V = 1 of -0.5, inside
    (1.0, 0.0, -3.0, 1.5, 0.4, True),       # the same, v_hi before the dip
    (1.0, 0.0, -3.0, 2.5, 2.0, True),       # the dip stays at 0.5
    (1.0, 0.0, -3.0, 2.0, 2.0, False),      # (V - 1)^2 (V + 2): touches 0 at V = 1
    (1.0, 0.0, -10.0, 1.0, 1.0, False),     # negative at v_hi (min at 1.83, past it)
    (1.0, 0.0, -3.0, 1.5, 1.0, False),      # v_hi at the minimum itself (-0.5)
    (1.0, 1.0, 2.0, -1.0, 5.0, False),      # c0 < 0: negative near rest
    (2.0, 5.0, 2.0, 0.0, 3.0, True),        # c0 = 0, c1 > 0 (Delta = 0): Q/V -> c1 > 0
    (1.0, 0.0, 0.0, 0.0, 3.0, False),       # c0 = c1 = 0
    (1.0, 3.0, -1.0, 0.0, 3.0, False),      # c0 = 0, c1 < 0
    (1.0, 4.0, -2.0, 3.0, 5.0, True),       # c1 < 0, its minimum (at 0.24) above 0
    (1.0, 0.0, -1.0, 0.5, 1.0, True),       # 0 < c0 < 1, min 0.115 at 0.577
    (1.0, 1.0, 0.5, 0.0, 2.0, True),        # c0 = 0, 0 < c1 < 1
    (1.0, 0.0, -3.0, 2.0, 1.0, False),      # Q(v_hi) = 0 exactly
    (1.0, 10.0, -1.0, 1.0, 5.0, True),      # c2 large: min 0.999 at 0.05
    (1.0, 0.5, -3.0, 1.5, 2.0, False),      # min -0.07 at 0.85 (the other stationary
                                            # point, -1.18, is a maximum)
    (2.0, 0.0, -6.0, 3.0, 2.0, False),      # c3 = 2: min -1 at V = 1
    (1.0, 0.0, -0.2, 0.032, 2.0, False),    # disc = 0.6 < 1: min -0.0024 at 0.258
]


def test_cubic_positive_against_its_definition():
    c3, c2, c1, c0, v_hi, want = (np.array(col) for col in zip(*CUBICS))
    # every row at once (quick and hard rows mixed), c3 a scalar broadcast against them
    got = coast._cubic_positive(c3, c2, c1, c0, v_hi)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(coast._cubic_positive(1.0, c2[c3 == 1], c1[c3 == 1],
                                                        c0[c3 == 1], v_hi[c3 == 1]),
                                  want[c3 == 1])
    # one row at a time, and against the cubic on a fine grid of (0, v_hi]
    for row in CUBICS:
        a3, a2, a1, a0, hi, w = row
        one = coast._cubic_positive(*(np.array([v]) for v in row[:5]))
        assert one.tolist() == [w], row
        V = np.append(np.linspace(0.0, hi, 200_001)[1:], min(1.0, hi))
        # where c0 = 0 the depth integrand needs Q/V -> c1 > 0 at rest too (docstring)
        brute = bool(np.all(((a3 * V + a2) * V + a1) * V + a0 > 0)) and (a0 != 0 or a1 > 0)
        assert brute == w, row


def test_rational_antiderivative_says_whether_the_soil_stops_the_penetrator():
    # Q = (F0 + B V^2)(V + Delta) - M g s (p V + c) with F0 = B = p = c = 1, Delta = 2:
    # V^3 + 2 V^2 + (1 - Mgs) V + (2 - Mgs); positive on (0, 3] for M g s = 1.9 (min
    # 0.008 at V = 0.196), not for 2.0 (a root at 0) or 2.5
    gs = np.array([1.9, 2.0, 2.5, 0.5])
    one = np.ones(4)
    G, ok = coast._rational_antiderivative(one, gs, one, one, one, one, 2.0 * one, 3.0 * one)
    np.testing.assert_array_equal(ok, [True, False, False, True])
    # and G is the depth integral of M V (p V + c) / Q where it is positive
    from scipy.integrate import quad
    with np.errstate(all="ignore"):          # rows 1 and 2 are meaningless
        between = G.between(np.full(4, 3.0), np.full(4, 0.5))
    for i in (0, 3):
        depth = quad(lambda V: V * (V + 1) / ((1 + V * V) * (V + 2) - gs[i] * (V + 1)),
                     0.5, 3.0, epsabs=0, epsrel=1e-13)[0]
        np.testing.assert_allclose(between[i], depth, rtol=1e-11)


# --------------------------------------------------------------------------
# mission.py: the numeric V_opt
# --------------------------------------------------------------------------

def _law_rows(n=4):
    from spart_uq import model
    from spart_uq.numerics.rows import Rows
    rng = np.random.default_rng(3)
    P = Rows({k: np.full(n, float(v)) for k, v in model.NOMINAL.items()})
    P.update(F0=rng.uniform(1.5e4, 4e4, n), B=rng.uniform(5, 20, n),
             Delta=rng.uniform(0, 800, n), b=rng.uniform(0.05, 0.4, n),
             omega0=rng.uniform(50, 450, n), b1=np.array([0.0, 0.05, 0.0, 0.1]),
             omega1=np.array([0.0, 150.0, 100.0, 300.0]), I=np.full(n, np.nan))
    return P


@pytest.mark.parametrize("spin", ["none", "constant", "routh", "dynamic"])
def test_numeric_v_opt_is_the_argmax_of_v_over_f(spin):
    from spart_uq import model
    from spart_uq.numerics.rows import Law, rational_coefficients
    P = _law_rows()
    law = Law(spin, True)
    V = mission.v_opt_numeric(law, P)
    if spin == "none":
        np.testing.assert_array_equal(V, np.sqrt(P.F0 / P.B))
        return
    # the positive root of d(V/F)/dV = 0, the quartic of the docstring, by numpy
    omega = P.omega0 if spin == "constant" else np.zeros(4)
    p, c = rational_coefficients(law, P, P.M0, omega)
    for i in range(4):
        B, F0, D = P.B[i], P.F0[i], P.Delta[i]
        roots = np.roots([-p[i] * B, -2 * c[i] * B, p[i] * F0 - c[i] * B * D,
                          2 * p[i] * F0 * D, c[i] * F0 * D])
        real = [r.real for r in roots if abs(r.imag) < 1e-9 * abs(r) and r.real > 0]
        assert len(real) == 1
        np.testing.assert_allclose(V[i], real[0], rtol=1e-12)
    # and V/F with the law's own drag is largest there
    I = model.default_inertia(P.a, P.mu, P.M0)
    def ratio(v):
        w = {"constant": P.omega0, "dynamic": 0.0 * v,
             "routh": model.routh_omega(v, P.M0, I, P.mu)}[spin]
        return v / model.spin_drag(v, w, 0.0, P.F0, P.B, P.a, P.b, P.Delta, 0.0, P.b1,
                                   P.omega1)
    for f in (0.99, 1.01):
        assert np.all(ratio(V * f) < ratio(V))


if __name__ == "__main__":   # python tests/test_numerics_pins.py [--extra]: rewrite the missions
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    record(extra_only="--extra" in sys.argv)
