"""Tier 3: the input contract of :func:`spart_uq.simulate` and the shape of its result.

Bad input must raise ``ValueError`` or ``TypeError`` whose message names the
field and what is allowed (STYLE.md, "Conventions"); values on the edge of a
range that is closed there must run.  Rows that fail physically (the soil cannot
stop the penetrator; a matched burn that needs negative thrust) give NaN depths
without touching the other rows of the same call.
"""
import math
import re

import numpy as np
import pandas as pd
import pytest

from spart_uq import model, simulate
from spart_uq.numerics.simulate import ENGINES, INPUTS, SPIN_LAWS, V_OPT_RULES

COLUMNS = ["L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps", "V_opt", "omega_end", "status"]
NUMERIC = COLUMNS[:-1]
DEPTHS = ["L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps", "omega_end"]  # NaN on failed rows
COMBOS = [(s, e) for s in SPIN_LAWS for e in ENGINES]


def allowed_range(name):
    """Regex for the interval of BOUNDS[name] as the message writes it, brackets included."""
    lo, hi, lo_inc, hi_inc = model.BOUNDS[name]
    num = lambda v: re.escape(f"{v:g}") + r"(\.0*)?"  # noqa: E731
    return (("\\[" if lo_inc else "\\(") + num(lo) + r",\s*" + num(hi)
            + ("\\]" if hi_inc else "\\)"))


def raises_naming(exc, inputs, field, allowed=None, **options):
    """simulate(inputs, **options) raises exc; the message names field (and allowed)."""
    with pytest.raises(exc) as info:
        simulate(inputs, **options)
    msg = str(info.value)
    assert f"'{field}'" in msg, msg
    if allowed is not None:
        assert re.search(allowed, msg), msg
    return msg


# --------------------------------------------------------------------------
# Names, options, types and shapes
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["m0", "V", "theta", "gravity", "k_gas"])
def test_unknown_input_name(name):
    msg = raises_naming(ValueError, {name: 1.0}, name)
    assert "allowed" in msg and "M0" in msg and "V_ent" in msg   # lists the known names


@pytest.mark.parametrize("option, value, choices", [
    ("spin", "Constant", SPIN_LAWS), ("spin", "", SPIN_LAWS), ("spin", None, SPIN_LAWS),
    ("engine", "match", ENGINES), ("engine", "constant thrust", ENGINES),
    ("v_opt", "sqrt", V_OPT_RULES)])
def test_unknown_option_value(option, value, choices):
    msg = raises_naming(ValueError, {}, option, **{option: value})
    assert all(c in msg for c in choices), msg


@pytest.mark.parametrize("value", [0.0, -1.0, -0.0, math.nan, math.inf, -math.inf, np.float64(-3)])
def test_v_opt_speed_not_positive_or_finite(value):
    raises_naming(ValueError, {}, "v_opt", r"> 0", v_opt=value)


@pytest.mark.parametrize("value", [None, True, [50.0], b"poncelet"])
def test_v_opt_wrong_type(value):
    raises_naming(TypeError, {}, "v_opt", r"string or a number", v_opt=value)


@pytest.mark.parametrize("value", [1, 0, "yes", None, 1.0])
def test_gravity_not_bool(value):
    raises_naming(TypeError, {}, "gravity", r"True or False", gravity=value)


def test_gravity_numpy_bool_is_accepted():
    assert simulate({}, gravity=np.True_).equals(simulate({}, gravity=True))


@pytest.mark.parametrize("value", [0, -5, 2.5, True, "8"])
def test_chunk_size_not_positive_int(value):
    raises_naming(ValueError, {}, "chunk_size", r"positive integer", chunk_size=value)


@pytest.mark.parametrize("inputs", [[("M0", 500.0)], (1, 2), 3.0, "M0", None,
                                    np.array([1.0, 2.0]), pd.Series({"M0": 500.0})])
def test_inputs_not_a_mapping(inputs):
    raises_naming(TypeError, inputs, "inputs", r"mapping or a pandas\.DataFrame")


@pytest.mark.parametrize("value", ["fast", ["1", "x"], {"a": 1}, object(), 1 + 2j])
def test_non_numeric_value(value):
    raises_naming(TypeError, {"F0": value}, "F0", r"numeric")


@pytest.mark.parametrize("value", [np.ones((2, 2)), np.ones((1, 3)), [[500.0]], np.ones((3, 1))])
def test_two_dimensional_array(value):
    raises_naming(ValueError, {"M0": value}, "M0", r"scalar or 1-D")


def test_lengths_that_do_not_broadcast():
    msg = raises_naming(ValueError, {"F0": np.full(3, 2.7e4), "B": np.full(4, 11.0)}, "F0",
                        r"do not broadcast")
    assert "'B'" in msg and "3" in msg and "4" in msg, msg


def test_scalars_and_length_one_broadcast():
    out = simulate({"F0": [2.6e4, 2.7e4, 2.8e4], "B": [11.0], "M0": 500.0})
    assert len(out) == 3 and (out.status == "ok").all()


@pytest.mark.parametrize("chunk_size", [1, 2, 8192])
def test_length_one_array_is_a_scalar_in_every_block(chunk_size):
    # a (1,) input once reached only the first block (IndexError in the next)
    F0 = [2.6e4, 2.7e4, 2.8e4, 2.9e4, 3.0e4]
    one = simulate({"F0": F0, "B": [11.0]}, chunk_size=chunk_size)
    scalar = simulate({"F0": F0, "B": 11.0})
    pd.testing.assert_frame_equal(one, scalar)


# --------------------------------------------------------------------------
# Values: finiteness and ranges
# --------------------------------------------------------------------------

FIELDS = [k for k in INPUTS if k != "I"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", FIELDS + ["I"])
def test_non_finite_value(field, bad):
    raises_naming(ValueError, {field: bad}, field, r"finite")
    # ... also when only one row of an array has it
    good = model.NOMINAL.get(field, 1.0)
    msg = raises_naming(ValueError, {field: [good, bad, good]}, field, r"finite")
    assert "row 1 is" in msg, msg    # which row, as for M_ch >= M0


def test_explicit_nan_inertia_is_rejected():
    # An explicit I must be a value for every row (NaN marks "not given" only internally).
    with pytest.raises(ValueError, match="'I'"):
        simulate({"I": [2.0, math.nan]}, spin="routh")


STRICTLY_POSITIVE = ["M0", "D", "F0", "B", "I_sp", "I"]
NON_NEGATIVE = ["M_ch", "mu0", "a", "b", "Delta", "alpha", "b1", "omega1", "omega0", "V_ent", "R"]


@pytest.mark.parametrize("value", [0.0, -1.0, -1e-300])
@pytest.mark.parametrize("field", STRICTLY_POSITIVE)
def test_must_be_positive(field, value):
    inputs = {field: value}
    if field == "M0":
        inputs["M_ch"] = 0.0  # so the message is about M0 itself, not M_ch >= M0
    raises_naming(ValueError, inputs, field, allowed_range(field))


@pytest.mark.parametrize("value", [-1.0, -1e-300])
@pytest.mark.parametrize("field", NON_NEGATIVE)
def test_must_not_be_negative(field, value):
    raises_naming(ValueError, {field: value}, field, allowed_range(field))


@pytest.mark.parametrize("field, values", [
    ("k_rot", [-0.01, 1.0, 1.5]),
    ("beta_deg", [0.0, 90.0, -10.0, 120.0]),
    ("theta_deg", [-90.001, 90.001, 180.0, -180.0])])
def test_outside_bounded_range(field, values):
    for v in values:
        raises_naming(ValueError, {field: v}, field, allowed_range(field))
        raises_naming(ValueError, {field: [model.NOMINAL[field], v]}, field, allowed_range(field))




@pytest.mark.parametrize("inputs", [
    {"M_ch": [533.0], "M0": [533.0]}, {"M_ch": [600.0], "M0": [533.0]},
    {"M_ch": [10.0, 1.0], "M0": [5.0, 5.0]},
    {"M_ch": 533.0, "M0": 533.0},
    {"M_ch": 600.0, "M0": 533.0},
    {"M0": 10.0},            # nominal M_ch = 18 kg
    {"M0": [533.0, 10.0]},   # nominal M_ch, one bad row
    {"M_ch": [1.0, 600.0], "M0": 533.0}])
def test_propellant_not_less_than_mass(inputs):
    raises_naming(ValueError, inputs, "M_ch", r"< M0")


def test_propellant_not_less_than_mass_in_one_row():
    msg = raises_naming(ValueError, {"M0": [533.0, 300.0, 533.0], "M_ch": [18.0, 300.0, 18.0]},
                        "M_ch", r"< M0")
    assert "row 1" in msg, msg


@pytest.mark.parametrize("spin", ["routh", "dynamic"])
def test_spin_law_needs_an_inertia(spin):
    raises_naming(ValueError, {"a": 0.0}, "I", spin=spin)


def test_dynamic_spin_needs_friction():
    raises_naming(ValueError, {"mu0": 0.0, "I": 2.0}, "mu0", spin="dynamic")


def test_constant_thrust_needs_thrust():
    raises_naming(ValueError, {"R": 0.0}, "R", engine="constant_thrust")
    # R = 0 is fine when nothing burns
    assert simulate({"R": 0.0, "M_ch": 0.0}, engine="constant_thrust").status[0] == "ok"



@pytest.mark.parametrize("spin", SPIN_LAWS)
@pytest.mark.parametrize("v_opt", ["poncelet", "numeric", 80.0])
def test_matched_climb_needs_thrust(spin, v_opt):
    # entry below V_opt with propellant: the motor climbs to V_opt at thrust R,
    # which R = 0 cannot do (the row used to end as NaN with status "no stop")
    rows = {"V_ent": [300.0] * 5 + [30.0], "R": 0.0}
    with pytest.raises(ValueError, match=r"'R'.*row 5: V_ent=30\.0 < V_opt="):
        simulate(rows, spin=spin, v_opt=v_opt, chunk_size=4)
    # R = 0 is fine where it is not used: entry at or above V_opt, or no propellant
    fine = simulate({"V_ent": [300.0, 30.0], "M_ch": [18.0, 0.0], "R": 0.0}, spin=spin,
                    v_opt=v_opt)
    assert (fine.status == "ok").all()


@pytest.mark.parametrize("spin, engine", COMBOS)
@pytest.mark.parametrize("inputs", [
    {"M_ch": 0.0}, {"alpha": 0.0, "b1": 0.0, "omega1": 0.0}, {"alpha": 0.0}, {"b1": 0.0},
    {"b1": 0.0, "omega1": 300.0}, {"V_ent": 0.0}, {"omega0": 0.0}, {"k_rot": 0.0},
    {"theta_deg": -90.0}, {"theta_deg": 90.0}, {"theta_deg": 0.0}, {"b": 0.0},
    {"a": 0.0, "I": 2.0}, {"R": 1.0}, {"beta_deg": 1e-6}, {"beta_deg": 89.9}, {"k_rot": 0.9}])
def test_edge_values_that_are_valid_run(inputs, spin, engine):
    out = simulate(inputs, spin=spin, engine=engine)
    assert out.status[0] == "ok", out.status[0]
    assert np.isfinite(out[NUMERIC].to_numpy()).all()


def test_zero_propellant_means_no_burn():
    out = simulate({"M_ch": [0.0, 18.0]})
    assert out.L_ps[0] == 0.0 and out.T_ps[0] == 0.0 and out.L_v0[0] == 0.0
    assert out.L_tot[0] == out.L_in[0] == out.L_vopt[0]
    assert out.L_ps[1] > 0.0


@pytest.mark.parametrize("spin, engine", [c for c in COMBOS if c[0] != "dynamic"])
def test_zero_friction_runs(spin, engine):
    assert simulate({"mu0": 0.0, "I": 2.0}, spin=spin, engine=engine).status[0] == "ok"


def test_zero_delta_with_constant_spin_does_not_stop():
    # Delta = 0 and constant spin: F = F_V V / ((1 + b) V + b a omega0) -> 0 as V -> 0, so
    # below ~3 m/s the weight beats the drag -- an honest "no stop".
    out = simulate({"Delta": [599.32, 0.0]}, spin="constant")
    assert out.status[0] == "ok" and str(out.status[1]).startswith("no stop")


@pytest.mark.parametrize("spin, gravity", [("routh", True), ("dynamic", True),
                                           ("constant", False), ("routh", False),
                                           ("dynamic", False)])
def test_zero_delta_stops_when_the_drag_stays_positive(spin, gravity):
    from spart_uq.numerics.reference import reference_mission
    out = simulate({"Delta": 0.0}, spin=spin, gravity=gravity)
    ref = reference_mission({"Delta": 0.0}, V_opt=out.V_opt[0], spin=spin, gravity=gravity,
                            rtol=1e-10)
    assert out.status[0] == "ok"
    assert out.L_tot[0] == pytest.approx(ref["L_tot"], rel=1e-6)


@pytest.mark.parametrize("spin", SPIN_LAWS)
def test_resting_entry_that_sinks_is_no_stop(spin):
    # F0 = 27.5 kN < M0 g = 49 kN: at rest the weight exceeds the soil's static resistance.
    # V_ent = 1e-9 gives "no stop"; V_ent = 0 should too.
    out = simulate({"V_ent": [1e-9, 0.0], "M0": 5000.0, "M_ch": 0.0}, spin=spin)
    assert str(out.status[0]).startswith("no stop")
    assert str(out.status[1]).startswith("no stop")


# --------------------------------------------------------------------------
# Rows that fail physically
# --------------------------------------------------------------------------

def assert_failed_row_isolated(bad, good, status_prefix, **options):
    """Row 1 (bad) fails with NaN depths; row 0 equals a call on the good row alone."""
    rows = {k: [good[k], bad[k]] for k in good}
    both = simulate(rows, **options)
    alone = simulate({k: [v] for k, v in good.items()}, **options)
    assert both.status[0] == "ok"
    assert str(both.status[1]).startswith(status_prefix), both.status[1]
    assert both.loc[1, DEPTHS].isna().all()
    assert np.isfinite(both.V_opt[1])  # V_opt is an input-side quantity, kept
    assert np.array_equal(both.loc[[0], NUMERIC].to_numpy(), alone[NUMERIC].to_numpy())


@pytest.mark.parametrize("spin, engine", COMBOS)
@pytest.mark.parametrize("M_ch", [0.0, 18.0])
def test_soil_cannot_stop_a_heavy_penetrator(spin, engine, M_ch):
    # F0 = 27.5 kN < M0 g = 49 kN: the weight beats the soil's static resistance.
    good = {"M0": 533.0, "M_ch": M_ch, "V_ent": 280.2}
    bad = {"M0": 5000.0, "M_ch": M_ch, "V_ent": 280.2}
    assert_failed_row_isolated(bad, good, "no stop", spin=spin, engine=engine)


@pytest.mark.parametrize("spin", SPIN_LAWS)
def test_tiny_soil_resistance_huge_mass(spin):
    good = {"theta_deg": 90.0, "F0": 27514.68, "B": 11.087, "M0": 533.0}
    bad = {"theta_deg": 90.0, "F0": 1.0, "B": 1e-3, "M0": 1e5}
    assert_failed_row_isolated(bad, good, "no stop", spin=spin)


def test_matched_burn_needing_negative_thrust():
    # Routh's spin (5) with a very small given I: omega = mu M V / I is huge, so drag (8)
    # *falls* with speed (F(0) = F0 = 27.5 kN, F(V_opt) ~ 8.8 kN at M = 1000 kg).  Entering
    # at 20 m/s < V_opt, the soil would stop it (F > M0 g = 9.8 kN on [0, 20] m/s); the
    # motor climbs to V_opt at full thrust R, and there the drag is below the weight: holding
    # V_opt needs R < 0 at the start of the burn.  The checks below make the case honest.
    good = {"V_ent": 20.0, "I": 1.0, "M0": 1000.0, "M_ch": 300.0}
    bad = {"V_ent": 20.0, "I": 0.01, "M0": 1000.0, "M_ch": 300.0}
    N = model.NOMINAL
    mu = model.friction_arm(N["mu0"], N["D"], math.radians(N["beta_deg"]))
    V_opt = math.sqrt(N["F0"] / N["B"])
    coef = {k: N[k] for k in ("F0", "B", "a", "b", "Delta")}

    def drag(V, M):  # Eq. (8) with Routh's omega (5) and the given I
        return model.spin_drag(V, model.routh_omega(V, M, bad["I"], mu), 0.0, **coef)

    V = np.linspace(0.0, bad["V_ent"], 201)
    assert (drag(V, bad["M0"]) > bad["M0"] * model.G_EARTH).all()   # coasting, it stops
    # Propellant the climb can use: at most R t_c / I_sp with t_c <= M0 dV / (least net force).
    Vc = np.linspace(bad["V_ent"], V_opt, 201)
    least = (1 - N["k_rot"]) * N["R"] - max(drag(Vc, m).max() for m in (bad["M0"], 700.0))
    M_start = bad["M0"] - N["R"] / N["I_sp"] * bad["M0"] * (V_opt - bad["V_ent"]) / least
    assert M_start > bad["M0"] - bad["M_ch"]                      # the climb reaches V_opt
    # drag - M g falls with M (more mass, more spin, less drag): negative at every M >= M_start
    assert drag(V_opt, M_start) < M_start * model.G_EARTH
    assert_failed_row_isolated(bad, good, "negative thrust", spin="routh", engine="matched")


def test_failed_rows_in_a_big_batch_leave_the_others_alone():
    rng = np.random.default_rng(7)
    n = 50
    p = pd.DataFrame({"M0": rng.uniform(200, 700, n), "V_ent": rng.uniform(60, 480, n),
                      "F0": rng.uniform(2e4, 3.5e4, n)})
    p["M_ch"] = 0.1 * p.M0
    heavy = p.copy()
    heavy.loc[::3, "M0"] = 9000.0
    heavy.loc[::3, "M_ch"] = 900.0
    for spin in SPIN_LAWS:
        a, b = simulate(p, spin=spin), simulate(heavy, spin=spin)
        keep = np.arange(n) % 3 != 0
        assert (b.status[~keep].str.startswith("no stop")).all()
        assert np.array_equal(a[NUMERIC].to_numpy()[keep], b[NUMERIC].to_numpy()[keep])


# --------------------------------------------------------------------------
# The result table
# --------------------------------------------------------------------------

def test_output_columns_exactly_in_order():
    for spin, engine in COMBOS:
        out = simulate({"M0": [533.0, 400.0]}, spin=spin, engine=engine)
        assert list(out.columns) == COLUMNS
        assert all(out[c].dtype == np.float64 for c in NUMERIC)
        assert list(out.status.cat.categories)[0] == "ok"


@pytest.mark.parametrize("index", [pd.Index(["x", "y", "z"]), pd.RangeIndex(5, 8),
                                   pd.Index([30, 10, 20], name="run")])
def test_dataframe_input_keeps_its_index(index):
    df = pd.DataFrame({"M0": [533.0, 400.0, 600.0], "V_ent": [280.2, 300.0, 250.0]}, index=index)
    out = simulate(df)
    assert out.index.equals(df.index) and out.index.name == df.index.name
    plain = simulate({c: df[c].to_numpy() for c in df})
    assert np.array_equal(out[NUMERIC].to_numpy(), plain[NUMERIC].to_numpy())


def test_mapping_input_gets_a_range_index():
    out = simulate({"M0": [533.0, 400.0, 600.0]})
    assert out.index.equals(pd.RangeIndex(3))


def test_empty_arrays_give_an_empty_table():
    out = simulate({"M0": np.array([])})
    assert list(out.columns) == COLUMNS and len(out) == 0


def random_points(seed, n):
    """Random valid inputs around the nominal values, every path of the solver."""
    rng = np.random.default_rng(seed)
    p = pd.DataFrame(dict(
        F0=rng.uniform(1.5e4, 4e4, n), B=rng.uniform(7, 15, n), V_ent=rng.uniform(0, 500, n),
        M0=rng.uniform(100, 900, n), mu0=rng.uniform(0.05, 0.35, n),
        Delta=rng.uniform(300, 900, n), a=rng.uniform(0.05, 0.45, n), b=rng.uniform(0.05, 0.35, n),
        omega0=rng.uniform(0, 600, n), alpha=rng.choice([0.0, 0.002, 0.01], n),
        theta_deg=rng.uniform(-90, 90, n), k_rot=rng.uniform(0, 0.25, n),
        R=rng.uniform(2e4, 9e4, n), I_sp=rng.uniform(1500, 3200, n)))
    p["M_ch"] = p.M0 * rng.uniform(0.0, 0.6, n) * rng.choice([0, 1, 1, 1], n)
    return p


@pytest.mark.parametrize("spin, engine", COMBOS)
def test_depth_adds_up_and_the_engine_adds_depth(spin, engine):
    p = random_points(100 + COMBOS.index((spin, engine)), 400)
    out = simulate(p, spin=spin, engine=engine)
    ok = (out.status == "ok").to_numpy()
    assert ok.mean() > 0.95    # the ranges above are physically sound
    o = out[ok]
    assert np.array_equal(o.L_tot.to_numpy(), (o.L_vopt + o.L_ps + o.L_v0).to_numpy())
    for c in ("L_in", "L_vopt", "L_ps", "L_v0", "T_ps", "omega_end"):
        assert (o[c] >= 0).all(), c
    burns = (p.M_ch.to_numpy()[ok] > 0)
    # Physically the engine adds depth; it held at every random point tried (20,000 per
    # option set, both gravity settings) -- but see test_a_feeble_motor_can_lose_depth.
    assert (o.L_in[burns] <= o.L_tot[burns]).all()
    assert (o.L_in[~burns] == o.L_tot[~burns]).all()


@pytest.mark.parametrize("engine", ENGINES)
def test_a_feeble_motor_can_lose_depth(engine):
    # Eq. (1) drops burnt mass with no momentum exchange, so with an exhaust speed I_sp
    # well below V_opt the lighter burnt-out penetrator stops sooner than the full one
    # and L_tot < L_in; the solve_ivp reference agrees, so this is the model, not the solver.
    from spart_uq.numerics.reference import reference_mission
    p = {"I_sp": 5.0, "M_ch": 200.0, "R": 2e4}
    out = simulate(p, spin="none", engine=engine)
    ref = reference_mission(p, V_opt=out.V_opt[0], spin="none", engine=engine, rtol=1e-9)
    assert out.L_tot[0] < out.L_in[0]
    assert out.L_tot[0] == pytest.approx(ref["L_tot"], rel=1e-6)
    assert out.L_in[0] == pytest.approx(ref["L_in"], rel=1e-6)


@pytest.mark.parametrize("value", [True, np.array([True, False]), "280", np.array(["280"]),
                                   np.timedelta64(280, "s"), np.datetime64("1970-01-01T00:08:53"),
                                   np.array([260.0, "280"], dtype=object)])
def test_non_numbers_are_refused_naming_the_input(value):
    # helper-13: a bool ran as 1 m/s, a numeric string as a number and a
    # datetime M0 as 533 kg, all silently.
    with pytest.raises(TypeError, match=r"input 'V_ent' must be numeric"):
        simulate({"V_ent": value})


def test_numeric_object_arrays_and_numpy_scalars_are_numbers():
    a = simulate({"V_ent": np.array([260.0, 280.0], dtype=object), "M0": np.int64(533)})
    b = simulate({"V_ent": [260.0, 280.0], "M0": 533.0})
    assert a.equals(b)


def test_index_of_a_dataframe_or_of_series_is_kept():
    # A DataFrame without columns is that many nominal rows (it raised inside
    # pandas); Series in a mapping give their index, and must share it.
    out = simulate(pd.DataFrame(index=[3, 4]))
    assert list(out.index) == [3, 4] and out.L_tot.nunique() == 1
    s = pd.Series([260.0, 280.0], index=["a", "b"])
    out = simulate({"V_ent": s, "M0": [533.0, 600.0]})
    assert list(out.index) == ["a", "b"]
    with pytest.raises(ValueError, match="'V_ent' and 'M0' are pandas Series with different"):
        simulate({"V_ent": pd.Series([260.0, 280.0], index=[1, 0]),
                  "M0": pd.Series([533.0, 600.0], index=[0, 1])})


def test_float_inputs_are_not_copied():
    # 10^6-row inputs: the type check must not double the memory of the inputs
    from spart_uq.numerics.simulate import _numeric
    x = np.linspace(260.0, 480.0, 1000)
    assert np.shares_memory(_numeric("V_ent", x), x)
