"""The numba kernels (spart_uq/numerics/kernels.py) -- the spin-down, one per-row
definition run by numba or by numpy, and the fixed-spin coasting antiderivative --
give the numpy path's numbers bit for bit."""
import sys

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spart_uq import model, simulate
from spart_uq.numerics import _spin_kernel_gen, coast, kernels
from spart_uq.numerics.rows import Law, Rows, State
from spart_uq.numerics.spin_down import SPIN_TIERS, _spin_down, spin_down_tier


def log_uniform(rng, lo, hi, n):
    return np.exp(rng.uniform(np.log(lo), np.log(hi), n))


def rows(seed, n):
    """Rows far beyond the paper's ranges, with every branch of the kernels: given and
    default inertia, no spin, no gravity or a negative pull, star-shaped heads."""
    rng = np.random.default_rng(seed)
    P = Rows({k: np.full(n, float(v)) for k, v in model.NOMINAL.items()})
    P.update(V_ent=rng.uniform(20, 700, n), omega0=rng.uniform(0, 800, n) * (rng.random(n) > 0.1),
             F0=log_uniform(rng, 1e3, 2e5, n), B=log_uniform(rng, 0.1, 100, n),
             M0=rng.uniform(50, 900, n), a=rng.uniform(0.02, 0.6, n), b=rng.uniform(0, 0.6, n),
             Delta=log_uniform(rng, 10, 5000, n), mu0=rng.uniform(0.02, 0.5, n),
             b1=rng.uniform(0, 0.05, n) * (rng.random(n) > 0.5), omega1=rng.uniform(0, 600, n),
             I=np.where(rng.random(n) < 0.3, rng.uniform(0.5, 80, n), np.nan))
    P["mu"] = model.friction_arm(P.mu0, P.D, np.deg2rad(P.beta_deg))
    P["gs"] = model.G_EARTH * np.sin(np.deg2rad(rng.uniform(-20, 90, n))) * (rng.random(n) > 0.1)
    P["V_opt"] = model.v_opt_poncelet(P.F0, P.B)
    return P


def both(P, monkeypatch):
    """spin_down_at_entry with the kernels, then with the numpy code."""
    assert kernels.available()
    with np.errstate(all="ignore"):
        fast = kernels.spin_down_at_entry(P)
        monkeypatch.setattr(kernels, "USE_NUMBA", False)
        slow = kernels.spin_down_at_entry(P)
    monkeypatch.setattr(kernels, "USE_NUMBA", True)
    return fast, slow


def test_the_generated_file_is_the_generators_output():
    # regenerate with: python -m spart_uq.numerics._spin_kernel_gen
    assert _spin_kernel_gen.TARGET.read_text() == _spin_kernel_gen.source()


def test_numba_is_installed_and_used():
    # numba is a dependency: the benchmark's figures are the kernels'
    assert kernels.available()


def test_kernels_give_numpys_numbers_bit_for_bit(monkeypatch):
    P = rows(11, 60_000)
    (tier, V, x), (tier_np, V_np, x_np) = both(P, monkeypatch)
    np.testing.assert_array_equal(tier, tier_np)
    # every tier (and -1) occurs; -1 rows with spin are the caller's to send elsewhere
    assert set(np.unique(tier)) == {-1} | set(range(len(SPIN_TIERS)))
    used = (P.omega0 <= 0) | (tier >= 0)
    assert 0.3 < used.mean() < 0.95
    np.testing.assert_array_equal(V[used], V_np[used])
    np.testing.assert_array_equal(x[used], x_np[used])
    still = P.omega0 <= 0
    assert still.any()
    np.testing.assert_array_equal(V[still], P.V_ent[still])
    assert not x[still].any()


def test_every_tier_by_numba_and_by_numpy_from_a_mid_coast_state(monkeypatch):
    # each tier's collocation on all spinning rows, from a state that is not the
    # entry (t, x > 0): the numba loop and numpy's run of the same per-row function
    P = rows(12, 20_000)
    P = P.take(P.omega0 > 0)
    n = P.F0.shape[0]
    rng = np.random.default_rng(4)
    st0 = State(P.V_ent * 0.8, rng.uniform(0, 2, n), rng.uniform(0, 9, n), P.omega0 * 0.6)
    for k in range(len(SPIN_TIERS)):
        with np.errstate(all="ignore"):
            fast = kernels.spin_collocation(k, P, P.M0, st0)
            monkeypatch.setattr(kernels, "USE_NUMBA", False)
            slow = kernels.spin_collocation(k, P, P.M0, st0)
        monkeypatch.setattr(kernels, "USE_NUMBA", True)
        for got, want in zip(fast, slow):
            np.testing.assert_array_equal(got, want)


class numpy_only:
    """Within the block, the numpy path (a context manager: hypothesis tests take
    no function-scoped fixtures such as monkeypatch)."""

    def __enter__(self):
        kernels.USE_NUMBA = False

    def __exit__(self, *exc):
        kernels.USE_NUMBA = True


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40))
def test_kernels_bit_for_bit_on_small_blocks(seed, n):
    P = rows(seed, n)
    with np.errstate(all="ignore"):
        tier, V, x = kernels._entry_by_kernels(P)
        with numpy_only():
            tier_np = spin_down_tier(P, P.M0, P.V_opt)
    np.testing.assert_array_equal(tier, tier_np)
    run = (P.omega0 > 0) & (tier >= 0)
    for k in range(len(SPIN_TIERS)):
        on = run & (tier == k)
        if on.any():
            Q = P.take(on)
            m = Q.F0.shape[0]
            with np.errstate(all="ignore"), numpy_only():
                V_np, _, x_np = _spin_down(Q, Q.M0, State(Q.V_ent, np.zeros(m), np.zeros(m),
                                                          Q.omega0), *SPIN_TIERS[k][:2])
            np.testing.assert_array_equal(V[on], V_np)
            np.testing.assert_array_equal(x[on], x_np)


def inputs(seed, n):
    """Wide inputs entering above V_opt = sqrt(F0/B) (an entry below it climbs, by RK4
    in time, whose fixed cost per call is high), a few at a slant or uphill (the
    general paths)."""
    rng = np.random.default_rng(seed)
    M0 = rng.uniform(150, 700, n)
    F0, B = log_uniform(rng, 5e3, 1e5, n), log_uniform(rng, 1, 50, n)
    return pd.DataFrame({
        "F0": F0, "B": B, "V_ent": np.sqrt(F0 / B) * rng.uniform(1.05, 4.0, n), "M0": M0,
        "M_ch": M0 * rng.uniform(0, 0.8, n) * (rng.random(n) > 0.2),
        "omega0": rng.uniform(0, 600, n) * (rng.random(n) > 0.1),
        "Delta": log_uniform(rng, 50, 3000, n), "a": rng.uniform(0.05, 0.5, n),
        "b": rng.uniform(0, 0.5, n), "mu0": rng.uniform(0.05, 0.4, n),
        "theta_deg": np.where(rng.random(n) < 0.05, rng.uniform(-10, 90, n), 90.0)})


@pytest.mark.parametrize("options", [
    {}, {"gravity": False}, {"v_opt": "numeric"}, {"engine": "constant_thrust"},
    {"extra": {"I": 20.0}}, {"extra": {"b1": 0.02, "omega1": 300.0}}])
def test_simulate_is_the_same_with_and_without_numba(options, monkeypatch):
    options = dict(options)
    # the fixed-thrust burn's numpy path (Radau IIA per row set) is the slow one here
    p = inputs(5, 600 if options.get("engine") != "constant_thrust" else 150)
    for k, v in options.pop("extra", {}).items():
        p[k] = v
    for spin in ("dynamic", "constant"):
        fast = simulate(p, spin=spin, **options)
        monkeypatch.setattr(kernels, "USE_NUMBA", False)
        slow = simulate(p, spin=spin, **options)
        monkeypatch.setattr(kernels, "USE_NUMBA", True)
        pd.testing.assert_frame_equal(fast, slow, check_exact=True)
        assert (fast.status == "ok").mean() > 0.5


def test_without_numba_the_numpy_code_runs(monkeypatch):
    p = inputs(6, 300)
    fast = simulate(p, spin="dynamic")
    monkeypatch.setitem(sys.modules, "numba", None)     # import numba raises ImportError
    monkeypatch.setattr(kernels, "_compiled", {})
    monkeypatch.setattr(kernels, "_missing", [])
    assert not kernels.available()
    assert kernels.fixed_spin_antiderivative(*(np.ones(3),) * 7) is not None  # by numpy
    pd.testing.assert_frame_equal(simulate(p, spin="dynamic"), fast, check_exact=True)


def test_a_read_only_install_compiles_without_the_disk_cache(monkeypatch):
    import numba

    calls = []

    def njit(**options):
        calls.append(options.get("cache", False))
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x'")
        return lambda fn: ("compiled", fn)

    monkeypatch.setattr(numba, "njit", njit)
    assert kernels._jit(numba, len) == ("compiled", len)
    assert calls == [True, False]


# --------------------------------------------------------------------------
# The fixed-spin coasting antiderivative
# --------------------------------------------------------------------------

def antiderivatives(P, M, omega, monkeypatch):
    """coast.closed_antiderivative (constant spin) with the kernel, then without."""
    law = Law("constant", True)
    v_max = np.broadcast_to(P.V_ent, np.shape(M))
    with np.errstate(all="ignore"):
        fast = coast.closed_antiderivative(law, P, M, omega, v_max)
        monkeypatch.setattr(kernels, "USE_NUMBA", False)
        slow = coast.closed_antiderivative(law, P, M, omega, v_max)
    monkeypatch.setattr(kernels, "USE_NUMBA", True)
    return fast, slow


def assert_same_antiderivative(fast, slow):
    (G, ok), (G_np, ok_np) = fast, slow
    np.testing.assert_array_equal(ok, ok_np)
    assert sorted(vars(G)) == sorted(vars(G_np))
    for k, v in vars(G_np).items():
        np.testing.assert_array_equal(getattr(G, k), v, err_msg=k)


@pytest.mark.parametrize("stacked", [False, True])
def test_coast_kernel_gives_the_numpy_antiderivative(stacked, monkeypatch):
    # around the paper's values, several times its spread: every row takes the kernel's
    # branch (wider still, Newton's two steps do not always reach rounding level, and
    # the whole call takes the numpy code: test_rows_the_kernel_leaves_out...)
    rng = np.random.default_rng(21)
    n = 30_000
    P = rows(21, n)
    P.update(gs=rng.uniform(0, model.G_EARTH, n), F0=rng.uniform(1e4, 6e4, n),
             B=rng.uniform(3, 30, n), M0=rng.uniform(50, 800, n), Delta=rng.uniform(450, 2000, n),
             a=rng.uniform(0.05, 0.4, n), b=rng.uniform(0, 0.4, n), omega0=rng.uniform(0, 600, n),
             b1=np.zeros(n))
    M = np.stack((P.M0, 0.6 * P.M0)) if stacked else P.M0
    G, fine = kernels.fixed_spin_antiderivative(M, P.gs, 1.0 + P.b, P.Delta + P.b * P.a * P.omega0
                                                + P.b1 * P.omega1, P.F0, P.B, P.Delta)
    assert fine.all()                                # the kernel's numbers on every row
    fast, slow = antiderivatives(P, M, P.omega0, monkeypatch)
    assert_same_antiderivative(fast, slow)
    G, ok = fast
    assert ok.all() and G.any_pole_free is False
    # and the depths from it
    v_hi = np.broadcast_to(P.V_ent, np.shape(M))
    np.testing.assert_array_equal(G.between(v_hi, 0.0), slow[0].between(v_hi, 0.0))


def test_rows_the_kernel_leaves_out_take_the_numpy_code(monkeypatch):
    # far from the paper: Newton not yet at rounding level (the closed cubic root) and
    # weak soil under a heavy penetrator (the cubic not positive by its signs) -- the
    # numpy code's branches, taken on those rows alone
    P = rows(22, 5000)
    P["gs"] = np.full(5000, model.G_EARTH)
    G, fine = kernels.fixed_spin_antiderivative(P.M0, P.gs, 1.0 + P.b,
                                                P.Delta + P.b * P.a * P.omega0
                                                + P.b1 * P.omega1, P.F0, P.B, P.Delta)
    assert 0.2 < fine.mean() < 0.99
    for stacked in (False, True):
        M = np.stack((P.M0, 0.5 * P.M0)) if stacked else P.M0
        fast, slow = antiderivatives(P, M, P.omega0, monkeypatch)
        assert_same_antiderivative(fast, slow)
        assert not fast[1].all()


def test_pole_free_rows_take_the_numpy_code(monkeypatch):
    # Delta = 0 and no spin offset: the cubic's root V = 0 is the numerator's, and
    # c0 = 0 sends the call to the numpy code (coast._cubic_positive's full test)
    n = 64
    P = rows(23, n)
    P.update(Delta=np.zeros(n), b1=np.zeros(n), F0=np.full(n, 3e4), B=np.full(n, 10.0),
             M0=np.full(n, 300.0), gs=np.full(n, model.G_EARTH))
    omega = np.zeros(n)
    G, fine = kernels.fixed_spin_antiderivative(P.M0, P.gs, 1.0 + P.b, P.Delta + P.b * P.a * omega,
                                                P.F0, P.B, P.Delta)
    assert not fine.any()
    fast, slow = antiderivatives(P, P.M0, omega, monkeypatch)
    assert_same_antiderivative(fast, slow)
    assert fast[0].pole_free.all()


def test_read_only_inputs_reuse_the_compiled_kernels():
    # numba types read-only arrays apart: without writable columns every pattern of
    # read-only inputs (pandas hands those out) compiled each kernel again
    x, y = np.linspace(2e4, 3e4, 50), np.full(50, 11.0)
    for spin in ("constant", "dynamic"):
        simulate({"F0": x, "B": y}, spin=spin)
    compiled = kernels._kernels()
    before = {k: len(v.signatures) for k, v in compiled.items()}
    x.flags.writeable = y.flags.writeable = False
    for spin in ("constant", "dynamic"):
        simulate({"F0": x, "B": y}, spin=spin)
        simulate({"F0": x, "B": y.copy()}, spin=spin)
    assert {k: len(v.signatures) for k, v in compiled.items()} == before


def test_the_kernels_table_is_filled_in_one_step(monkeypatch):
    # a thread that finds the table non-empty must find every kernel in it
    seen = []
    real = kernels._jit
    monkeypatch.setattr(kernels, "_compiled", {})
    monkeypatch.setattr(kernels, "_jit",
                        lambda numba, fn: seen.append(dict(kernels._compiled)) or real(numba, fn))
    table = kernels._kernels()
    assert "fixed_spin_coast" in table and not any(seen)
