"""simulate's refusals, each message whole, and the inputs just inside each rule.

Written from mutation testing (docs/mutation.md, fifth session, target
``numerics --only integrate.py simulate.py``): the numerics target's selection
runs simulate on valid inputs only (its rules are checked by
tests/test_validation_rules.py and tests/test_simulate_validation.py, out of that
selection), so every check of simulate.py survived there.  Each case here is on
an edge of its rule (the first bad row after a good one, a length-1 array, a
bool among numbers, an option given as a numpy scalar).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from spart_uq import simulate

#: (case, inputs, options, exception, message): every check of simulate.py
REFUSED = [
    ('spin', {}, dict(spin='fast'), ValueError,
     "option 'spin' must be one of ('none', 'constant', 'routh', 'dynamic'); got 'fast'"),
    ('engine', {}, dict(engine='turbo'), ValueError,
     "option 'engine' must be one of ('matched', 'constant_thrust'); got 'turbo'"),
    ('v_opt_rule', {}, dict(v_opt='fastest'), ValueError,
     "option 'v_opt' must be one of ('poncelet', 'numeric') or a speed [m/s]; got "
     "'fastest'"),
    ('v_opt_zero', {}, dict(v_opt=0.0), ValueError,
     "option 'v_opt' as a speed must be finite and > 0 m/s; got 0.0"),
    ('v_opt_negative', {}, dict(v_opt=-1), ValueError,
     "option 'v_opt' as a speed must be finite and > 0 m/s; got -1"),
    ('v_opt_inf', {}, dict(v_opt=np.inf), ValueError,
     "option 'v_opt' as a speed must be finite and > 0 m/s; got inf"),
    ('v_opt_nan', {}, dict(v_opt=np.nan), ValueError,
     "option 'v_opt' as a speed must be finite and > 0 m/s; got nan"),
    ('v_opt_bool', {}, dict(v_opt=True), TypeError,
     "option 'v_opt' must be a string or a number; got bool"),
    ('v_opt_none', {}, dict(v_opt=None), TypeError,
     "option 'v_opt' must be a string or a number; got NoneType"),
    ('gravity_int', {}, dict(gravity=1), TypeError,
     "option 'gravity' must be True or False; got 1"),
    ('gravity_none', {}, dict(gravity=None), TypeError,
     "option 'gravity' must be True or False; got None"),
    ('chunk_zero', {}, dict(chunk_size=0), ValueError,
     "option 'chunk_size' must be a positive integer; got 0"),
    ('chunk_bool', {}, dict(chunk_size=True), ValueError,
     "option 'chunk_size' must be a positive integer; got True"),
    ('chunk_float', {}, dict(chunk_size=2.0), ValueError,
     "option 'chunk_size' must be a positive integer; got 2.0"),
    ('inputs_list', [1.0], {}, TypeError,
     "'inputs' must be a mapping or a pandas.DataFrame; got list"),
    ('unknown', {'M0': 300.0, 'depth': 1.0, 'speed': 2.0}, {}, ValueError,
     "unknown input 'depth'; allowed: D, beta_deg, M0, M_ch, V_ent, omega0, theta_deg, F0,"
     ' B, mu0, a, b, Delta, alpha, b1, omega1, I_sp, k_rot, R, I'),
    ('no_broadcast', {'V_ent': [300.0, 320.0], 'M0': [300.0, 450.0, 533.0]}, {}, ValueError,
     "input arrays do not broadcast: lengths {'V_ent': 2, 'M0': 3}"),
    ('string', {'V_ent': '280'}, {}, TypeError,
     "input 'V_ent' must be numeric (int or float); got '280' of dtype <U3"),
    ('bool', {'V_ent': True}, {}, TypeError,
     "input 'V_ent' must be numeric (int or float); got True of dtype bool"),
    ('bool_array', {'V_ent': np.array([True, False])}, {}, TypeError,
     "input 'V_ent' must be numeric (int or float); got array([ True, False]) of dtype "
     'bool'),
    ('object_bool', {'V_ent': np.array([300.0, True], dtype=object)}, {}, TypeError,
     "input 'V_ent' must be numeric (int or float); got array([300.0, True], dtype=object)"
     ' of dtype object'),
    ('object_string', {'V_ent': np.array([300.0, 'x'], dtype=object)}, {}, TypeError,
     "input 'V_ent' must be numeric (int or float); got array([300.0, 'x'], dtype=object) "
     'of dtype object'),
    ('complex', {'V_ent': np.array([300.0 + 0j])}, {}, TypeError,
     "input 'V_ent' must be numeric (int or float); got array([300.+0.j]) of dtype "
     'complex128'),
    ('datetime', {'V_ent': np.array(['2026-12-18'], dtype='datetime64[D]')}, {}, TypeError,
     "input 'V_ent' must be numeric (int or float); got array(['2026-12-18'], "
     "dtype='datetime64[D]') of dtype datetime64[D]"),
    ('masked', {'V_ent': np.ma.array([300.0, 320.0, 1.0], mask=[False, True, True])}, {},
     TypeError,
     "input 'V_ent' is a masked array with 2 masked entries, which would be computed as if"
     ' unmasked; fill them (numpy.ma.filled) or drop those rows'),
    ('two_d', {'V_ent': np.ones((2, 2))}, {}, ValueError,
     "input 'V_ent' must be a scalar or 1-D array; got shape (2, 2)"),
    ('range', {'B': -1.0}, {}, ValueError,
     "input 'B' must be finite and in (0, inf); got -1.0"),
    ('range_row', {'B': [11.5, 0.0]}, {}, ValueError,
     "input 'B' must be finite and in (0, inf); row 1 is 0.0"),
    ('masses', {'M0': [300.0, 100.0, 50.0], 'M_ch': [30.0, 100.0, 60.0]}, {}, ValueError,
     "input 'M_ch' must be < M0 (propellant is part of the mass); row 1: M_ch=100.0, "
     'M0=100.0'),
    ('masses_scalar_M0', {'M0': 100.0, 'M_ch': [30.0, 120.0]}, {}, ValueError,
     "input 'M_ch' must be < M0 (propellant is part of the mass); row 1: M_ch=120.0, "
     'M0=100.0'),
    ('routh_no_arm', {'a': 0.0}, dict(spin='routh'), ValueError,
     "spin 'routh' needs a moment of inertia: give 'I' > 0 or 'a' > 0 and 'mu0' > 0 (I = a"
     ' mu M)'),
    ('routh_no_mu0', {'mu0': [0.3, 0.0]}, dict(spin='routh'), ValueError,
     "spin 'routh' needs a moment of inertia: give 'I' > 0 or 'a' > 0 and 'mu0' > 0 (I = a"
     ' mu M)'),
    ('dynamic_no_arm', {'a': [0.02, 0.0]}, dict(spin='dynamic'), ValueError,
     "spin 'dynamic' needs a moment of inertia: give 'I' > 0 or 'a' > 0 and 'mu0' > 0 (I ="
     ' a mu M)'),
    ('dynamic_mu0', {'mu0': 0.0, 'I': 2.0}, dict(spin='dynamic'), ValueError,
     "spin 'dynamic' needs 'mu0' > 0 (friction is what brakes the spin)"),
    ('I_nan', {'I': np.nan}, dict(spin='routh'), ValueError,
     "input 'I' must be finite and in (0, inf); got nan"),
    ('I_nan_frame', pd.DataFrame({'I': [2.0, np.nan]}), dict(spin='routh'), ValueError,
     "input 'I' must be finite and in (0, inf); row 1 is nan"),
    ('constant_thrust_half_kg', {'M_ch': [0.0, 0.5], 'R': 0.0}, dict(engine='constant_thrust'),
     ValueError,
     "input 'R' must be > 0 with engine='constant_thrust' and M_ch > 0 (the burn lasts "
     'M_ch I_sp / R)'),
    ('constant_thrust_R', {'M_ch': [0.0, 30.0], 'R': 0.0}, dict(engine='constant_thrust'),
     ValueError,
     "input 'R' must be > 0 with engine='constant_thrust' and M_ch > 0 (the burn lasts "
     'M_ch I_sp / R)'),

]


@pytest.mark.parametrize("case,inputs,options,exc,message", REFUSED, ids=[c[0] for c in REFUSED])
def test_simulate_refuses_naming_the_field(case, inputs, options, exc, message):
    with pytest.raises(exc) as e:
        simulate(inputs, **options)
    assert type(e.value) is exc and str(e.value) == message


def _same(a, b):
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_the_options_just_inside_their_rules():
    ref = simulate({}, v_opt=150.0)
    _same(simulate({}, v_opt=150), ref)                       # an int speed
    _same(simulate({}, v_opt=np.float64(150.0)), ref)
    _same(simulate({}, gravity=np.bool_(False)), simulate({}, gravity=False))
    rows = {"M0": np.array([300.0, 450.0, 533.0])}
    _same(simulate(rows, chunk_size=np.int64(1)), simulate(rows))
    _same(simulate(rows, chunk_size=1), simulate(rows))
    assert simulate({}, v_opt=1e-300)["V_opt"].iloc[0] == 1e-300   # any speed > 0


def test_the_inputs_just_inside_their_rules():
    ref = simulate({"V_ent": np.array([300.0, 320.0]), "M0": 300.0})
    for v_ent in (np.array([300, 320]), np.array([300, 320], dtype=np.uint16),
                  np.array([300.0, 320], dtype=object), [300, 320.0],
                  np.ma.array([300.0, 320.0], mask=[False, False])):
        _same(simulate({"V_ent": v_ent, "M0": 300.0}), ref)
    _same(simulate({"V_ent": np.array([300.0, 320.0]), "M0": np.array([300.0])}), ref)
    _same(simulate({"V_ent": np.array([300.0, 320.0]), "M0": [300]}), ref)
    # masses: M_ch just below M0 is solved; a frame without columns gives nominal rows
    out = simulate({"M0": 100.0, "M_ch": [0.0, 99.0]})
    assert list(out["status"].astype(str).str[:2]) == ["ok", "ok"]
    frame = simulate(pd.DataFrame(index=pd.Index([7, 8], name="test")))
    pd.testing.assert_index_equal(frame.index, pd.Index([7, 8], name="test"))
    one = simulate({})
    _same(frame.reset_index(drop=True), pd.concat([one, one], ignore_index=True))


def test_the_spin_and_engine_rules_accept_what_they_allow():
    # a given I replaces the arm a mu M (a = 0 or mu0 = 0 allowed with it, mu0 = 0
    # not for 'dynamic'); without propellant a constant-thrust engine needs no R
    for spin in ("routh", "dynamic"):
        with_I = simulate({"a": 0.0, "I": 2.0}, spin=spin)
        assert (with_I["status"] == "ok").all()
    _same(simulate({"mu0": 0.0, "I": 2.0}, spin="routh"),
          simulate(pd.DataFrame({"mu0": [0.0], "I": [2.0]}), spin="routh"))
    out = simulate({"M_ch": 0.0, "R": 0.0}, engine="constant_thrust")
    assert (out["status"] == "ok").all()
    # any R > 0 burns, however weak (0.5 kg and 30 kg at 0.5 N and 1 N)
    out = simulate({"M_ch": [0.5, 30.0], "R": [0.5, 1.0]}, engine="constant_thrust")
    np.testing.assert_allclose(out["T_ps"], [2620.0, 78600.0], rtol=1e-12)
    np.testing.assert_allclose(out["L_tot"], [93.35155814192487, 73.59361632713954], rtol=1e-12)
    # I left out: NaN marks "not given", and the default a mu M is used
    assert (simulate({}, spin="routh")["status"] == "ok").all()


def test_rows_whose_arithmetic_overflows_are_solved_silently():
    # B = 1e304, V_ent = 1e155, M0 = 1e300 (GH issue 20's kind of row) beside a plain
    # one: each gets its status, the plain row its depth, and numpy says nothing
    import warnings
    rows = {"B": [1e304, 11.5, 11.5, 11.5], "V_ent": [300.0, 1e155, 300.0, 300.0],
            "M0": [530.0, 530.0, 1e300, 530.0], "Delta": 0.0, "omega0": 0.0}
    non_finite, no_stop = "non-finite", "no stop"
    want = {"none": ([non_finite, non_finite, no_stop, "ok"], [133.00608949077227]),
            "constant": (["ok", non_finite, no_stop, "ok"], [1.8622373912185887e-150,
                                                            161.96624034527198])}
    for spin, (status, depths) in want.items():
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            out = simulate(rows, spin=spin)
        assert [s.split(":")[0] for s in out["status"].astype(str)] == status
        ok = (out["status"] == "ok").to_numpy()
        np.testing.assert_allclose(out["L_tot"][ok], depths, rtol=1e-12)
        assert out["L_tot"][~ok].isna().all()
        assert np.isfinite(out["V_opt"]).all()      # a failed row keeps its V_opt
