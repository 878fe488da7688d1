"""The numba kernels of the entry spin-down (spart_uq/numerics/spin_kernels.py):
generated from the numpy code, and the same numbers bit for bit."""
import sys

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spart_uq import model, simulate
from spart_uq.numerics import _spin_kernel_gen, spin_kernels
from spart_uq.numerics.rows import Rows, State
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
    assert spin_kernels.available()
    with np.errstate(all="ignore"):
        fast = spin_kernels.spin_down_at_entry(P)
        monkeypatch.setattr(spin_kernels, "USE_NUMBA", False)
        slow = spin_kernels.spin_down_at_entry(P)
    monkeypatch.setattr(spin_kernels, "USE_NUMBA", True)
    return fast, slow


def test_the_generated_file_is_the_generators_output():
    # regenerate with: python -m spart_uq.numerics._spin_kernel_gen
    assert _spin_kernel_gen.TARGET.read_text() == _spin_kernel_gen.source()


def test_numba_is_installed_and_used():
    # numba is a dependency: the benchmark's figures are the kernels'
    assert spin_kernels.available()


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


def test_kernel_times_and_every_tier_against_the_numpy_collocation():
    # the kernels' own spin-down time (not used by the mission) and each tier's
    # collocation on all spinning rows, against _spin_down of that tier
    P = rows(12, 20_000)
    P = P.take(P.omega0 > 0)
    n = P.F0.shape[0]
    cols = spin_kernels._columns(P)
    kernels = spin_kernels._kernels()
    st0 = State(P.V_ent, np.zeros(n), np.zeros(n), P.omega0)
    for k, (nodes, sweeps, *_) in enumerate(SPIN_TIERS):
        out = [np.empty(n) for _ in range(3)]
        with np.errstate(all="ignore"):
            if k == 0:
                kernels["entry_with_tier"](*cols, spin_kernels._column(P.V_opt, P.F0.shape),
                                           np.empty(n, np.int8), *out)
            else:
                kernels[f"entry_tier{k}"](*cols, *out)
            ref = _spin_down(P, P.M0, st0, nodes, sweeps)
        for got, want in zip(out, ref):
            np.testing.assert_array_equal(got, want)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40))
def test_kernels_bit_for_bit_on_small_blocks(seed, n):
    P = rows(seed, n)
    with np.errstate(all="ignore"):
        tier, V, x = spin_kernels._by_kernels(P)
        tier_np = spin_down_tier(P, P.M0, P.V_opt)
    np.testing.assert_array_equal(tier, tier_np)
    run = (P.omega0 > 0) & (tier >= 0)
    for k in range(len(SPIN_TIERS)):
        on = run & (tier == k)
        if on.any():
            Q = P.take(on)
            m = Q.F0.shape[0]
            with np.errstate(all="ignore"):
                V_np, _, x_np = _spin_down(Q, Q.M0, State(Q.V_ent, np.zeros(m), np.zeros(m),
                                                          Q.omega0), *SPIN_TIERS[k][:2])
            np.testing.assert_array_equal(V[on], V_np)
            np.testing.assert_array_equal(x[on], x_np)


def inputs(seed, n):
    rng = np.random.default_rng(seed)
    M0 = rng.uniform(150, 700, n)
    return pd.DataFrame({
        "F0": log_uniform(rng, 5e3, 1e5, n), "B": log_uniform(rng, 1, 50, n),
        "V_ent": rng.uniform(30, 600, n), "M0": M0,
        "M_ch": M0 * rng.uniform(0, 0.8, n) * (rng.random(n) > 0.2),
        "omega0": rng.uniform(0, 600, n) * (rng.random(n) > 0.1),
        "Delta": log_uniform(rng, 50, 3000, n), "a": rng.uniform(0.05, 0.5, n),
        "b": rng.uniform(0, 0.5, n), "mu0": rng.uniform(0.05, 0.4, n),
        "theta_deg": rng.uniform(-10, 90, n)})


@pytest.mark.parametrize("options", [
    {}, {"gravity": False}, {"v_opt": "numeric"}, {"engine": "constant_thrust"},
    {"extra": {"I": 20.0}}, {"extra": {"b1": 0.02, "omega1": 300.0}}])
def test_simulate_is_the_same_with_and_without_numba(options, monkeypatch):
    options = dict(options)
    p = inputs(5, 600 if options.get("engine") != "constant_thrust" else 300)
    for k, v in options.pop("extra", {}).items():
        p[k] = v
    fast = simulate(p, spin="dynamic", **options)
    monkeypatch.setattr(spin_kernels, "USE_NUMBA", False)
    slow = simulate(p, spin="dynamic", **options)
    pd.testing.assert_frame_equal(fast, slow, check_exact=True)
    assert (fast.status == "ok").mean() > 0.5


def test_without_numba_the_numpy_code_runs(monkeypatch):
    p = inputs(6, 300)
    fast = simulate(p, spin="dynamic")
    monkeypatch.setitem(sys.modules, "numba", None)     # import numba raises ImportError
    monkeypatch.setattr(spin_kernels, "_compiled", {})
    monkeypatch.setattr(spin_kernels, "_missing", [])
    assert not spin_kernels.available()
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
    assert spin_kernels._jit(numba, len) == ("compiled", len)
    assert calls == [True, False]
