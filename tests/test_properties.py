"""Tier 3: property tests of :func:`spart_uq.simulate` (hypothesis).

Every row is a function of its own inputs alone: the numbers are bitwise the
same (``np.array_equal``, not approx) whatever ``chunk_size``, whether a row is
solved alone or among random other rows, and in whatever order the rows come.
This is what lets the execution layer split a study into batches and workers
freely (STYLE.md: "same seed, any worker count, same numbers").  Plus physical
monotonicity of the Poncelet coast.
"""
import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spart_uq import simulate
from spart_uq.numerics.simulate import ENGINES, SPIN_LAWS

NUMERIC = ["L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps", "V_opt", "omega_end"]
COMBOS = [(s, e) for s in SPIN_LAWS for e in ENGINES]
FAST = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])


def same(a, b):
    """Bitwise equality of two result tables (NaN == NaN, status compared too)."""
    return (np.array_equal(a[NUMERIC].to_numpy(), b[NUMERIC].to_numpy(), equal_nan=True)
            and list(a.status) == list(b.status))


def f(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def rows(draw):
    """One valid trajectory, reaching every solver path: entry above and below V_opt,
    no propellant, attenuation, a star head, inclined and upward paths, spin held
    through the burn (large k_rot), soil that cannot stop it.  (A given I is a
    whole-batch choice, see :func:`random_rows`.)"""
    M0 = draw(f(100.0, 1000.0))
    r = dict(F0=draw(f(1e4, 5e4)), B=draw(f(5.0, 20.0)), V_ent=draw(f(0.0, 600.0)), M0=M0,
             M_ch=M0 * draw(st.sampled_from([0.0, 1.0, 1.0, 1.0])) * draw(f(0.001, 0.6)),
             mu0=draw(f(0.05, 0.4)), Delta=draw(f(200.0, 1000.0)), a=draw(f(0.05, 0.5)),
             b=draw(f(0.05, 0.4)), omega0=draw(f(0.0, 600.0)),
             alpha=draw(st.sampled_from([0.0, 0.0, 0.003, 0.01])),
             theta_deg=draw(f(-90.0, 90.0)), k_rot=draw(f(0.0, 0.3)), R=draw(f(1e4, 1e5)),
             I_sp=draw(f(1500.0, 3200.0)))
    if draw(st.booleans()):
        r.update(b1=draw(f(0.0, 0.1)), omega1=draw(f(0.0, 300.0)))
    return r


def random_rows(seed, n):
    """n random rows of the same kind as :func:`rows`, from numpy (quick to draw).

    Every other seed gives the batch a column I (a given moment of inertia)."""
    rng = np.random.default_rng(seed)
    M0 = rng.uniform(100, 1000, n)
    p = pd.DataFrame(dict(
        F0=rng.uniform(1e4, 5e4, n), B=rng.uniform(5, 20, n), V_ent=rng.uniform(0, 600, n),
        M0=M0, M_ch=M0 * rng.uniform(0.001, 0.6, n) * rng.choice([0, 1, 1, 1], n),
        mu0=rng.uniform(0.05, 0.4, n), Delta=rng.uniform(200, 1000, n),
        a=rng.uniform(0.05, 0.5, n), b=rng.uniform(0.05, 0.4, n), omega0=rng.uniform(0, 600, n),
        alpha=rng.choice([0.0, 0.0, 0.003, 0.01], n), theta_deg=rng.uniform(-90, 90, n),
        k_rot=rng.uniform(0, 0.3, n), R=rng.uniform(1e4, 1e5, n), I_sp=rng.uniform(1500, 3200, n),
        b1=rng.uniform(0, 0.1, n) * (rng.random(n) < 0.5), omega1=rng.uniform(0, 300, n)))
    heavy = rng.random(n) < 0.15              # some rows the soil cannot stop
    p.loc[heavy, "M0"] = 1e4
    if seed % 2:
        p["I"] = rng.uniform(0.5, 5.0, n)
    return p


def frame(row):
    return pd.DataFrame({k: [v] for k, v in row.items()})


@pytest.mark.parametrize("spin, engine", COMBOS)
@settings(max_examples=8, **FAST)
@given(row=rows(), seed=st.integers(0, 2**32 - 1), n_other=st.integers(1, 4),
       gravity=st.booleans(), v_opt=st.sampled_from(["poncelet", "poncelet", 60.0]),
       data=st.data())
def test_row_alone_equals_row_in_batch_any_chunk(spin, engine, row, seed, n_other, gravity,
                                                 v_opt, data):
    others = random_rows(seed, n_other)
    if "I" in others:
        row = {**row, "I": data.draw(f(0.5, 5.0), label="I")}
    target = frame(row).reindex(columns=others.columns).fillna({"b1": 0.0, "omega1": 0.0})
    pos = data.draw(st.integers(0, n_other), label="position")
    batch = pd.concat([others.iloc[:pos], target, others.iloc[pos:]], ignore_index=True)
    kw = dict(spin=spin, engine=engine, gravity=gravity, v_opt=v_opt)
    alone = simulate(target, **kw)
    # the whole batch in one chunk, and each row in a chunk of its own (a chunk of 7
    # rows would be one chunk too: the batch has at most 5 rows)
    results = [simulate(batch, chunk_size=c, **kw) for c in (8192, 1)]
    for res in results[1:]:
        assert same(res, results[0])
    assert same(results[0].iloc[[pos]], alone)


@pytest.mark.parametrize("spin, engine", COMBOS)
@settings(max_examples=6, **FAST)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 16), gravity=st.booleans())
def test_row_permutation_permutes_the_result(spin, engine, seed, n, gravity):
    p = random_rows(seed, n)
    perm = np.random.default_rng(seed + 1).permutation(n)
    kw = dict(spin=spin, engine=engine, gravity=gravity)
    a = simulate(p, **kw)
    b = simulate(p.iloc[perm], **kw)
    assert same(b.reset_index(drop=True), a.iloc[perm].reset_index(drop=True))
    assert b.index.equals(p.index[perm])


def test_numeric_v_opt_row_alone_equals_row_in_batch():
    alone = simulate({}, spin="routh", v_opt="numeric")
    pair = simulate({"b": [0.2, 0.3]}, spin="routh", v_opt="numeric")   # row 0 is nominal
    assert same(pair.iloc[[0]], alone)


# --------------------------------------------------------------------------
# Monotonicity: spin 'none', no engine (Poncelet coast, MODEL.md)
# --------------------------------------------------------------------------

@st.composite
def coasts(draw):
    """A coasting row the soil stops (F0 >= 1e4 N > M0 g for M0 <= 900 kg)."""
    return dict(F0=draw(f(1e4, 5e4)), B=draw(f(5.0, 20.0)), V_ent=draw(f(1.0, 600.0)),
                M0=draw(f(50.0, 900.0)), M_ch=0.0, theta_deg=draw(f(-90.0, 90.0)),
                alpha=draw(st.sampled_from([0.0, 0.003, 0.01])))


@pytest.mark.parametrize("field, sign", [("V_ent", +1), ("M0", +1), ("F0", -1), ("B", -1)])
@settings(max_examples=25, **FAST)
@given(row=coasts(), step=f(1e-3, 1.0), gravity=st.booleans())
def test_coast_depth_is_monotone(field, sign, row, step, gravity):
    lo, hi = dict(row), dict(row)
    hi[field] = row[field] * (1.0 + step)
    if field == "M0" and hi["M0"] * 9.81 >= row["F0"]:
        hi["M0"] = row["M0"]
        lo["M0"] = row["M0"] / (1.0 + step)
    out = simulate(pd.DataFrame([lo, hi]), spin="none", engine="matched", gravity=gravity)
    assert (out.status == "ok").all()
    d_lo, d_hi = out.L_tot.to_numpy()
    assert sign * (d_hi - d_lo) > 0, (d_lo, d_hi)
    assert np.array_equal(out.L_tot.to_numpy(), out.L_in.to_numpy())
