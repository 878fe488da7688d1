"""The entry spin-down of dynamic spin, compiled by numba: the same numbers as numpy's, faster.

:func:`spin_down_at_entry` gives, for a block of rows at entry, each row's
collocation tier (:func:`.spin_down.spin_down_tier`) and where its spin stops
(:func:`.spin_down.spin_down`).  With numba it runs the per-row kernels of
``_spin_kernels_generated.py`` (written by :mod:`._spin_kernel_gen`): every
operation is numpy's, in numpy's order, so the results are the same bit for bit
(tests/test_spin_kernels.py).  Each row is computed in registers in one pass,
where numpy makes a pass over the block's (nodes, rows) work arrays for every
operation; that makes dynamic spin 1.6-1.8 times faster end to end
(benchmarks/bench_simulate.py prints the figure).  Without numba (not
importable, or :data:`USE_NUMBA` set False) the numpy code runs.

The kernels are compiled on first use (about 1 s on the 2-core machine) and
cached on disk by numba where it finds a writable place; a later process loads
them in a fraction of that, after numba's import (about 0.4 s).
"""
from __future__ import annotations

import numpy as np

from .rows import State, where_rows
from .spin_down import SPIN_TIERS, spin_down, spin_down_tier

#: Use the numba kernels where numba imports; False forces the numpy code
#: (the numbers are the same either way).
USE_NUMBA = True

_compiled = {}
_missing = []


def _kernels():
    """{name: compiled kernel}, compiled (or loaded from numba's cache) on first call;
    None where numba is missing."""
    if _missing:
        return None
    if not _compiled:
        try:
            import numba
        except ImportError:
            _missing.append(True)
            return None
        from . import _spin_kernels_generated as gen
        names = ["entry_with_tier"] + [f"entry_tier{t}" for t in range(1, len(SPIN_TIERS))]
        _compiled.update({name: _jit(numba, getattr(gen, name)) for name in names})
    return _compiled


def _jit(numba, fn):
    """numba.njit of ``fn``, cached on disk where numba finds a writable place for it."""
    options = dict(fastmath=False, error_model="numpy", boundscheck=False, nogil=True)
    try:
        return numba.njit(cache=True, **options)(fn)
    except RuntimeError:   # "cannot cache function ...: no locator available" (read-only)
        return numba.njit(**options)(fn)


def available():
    """Whether :func:`spin_down_at_entry` runs the numba kernels."""
    return USE_NUMBA and _kernels() is not None


def spin_down_at_entry(P):
    """Tier and spin-down of every row of ``P`` from entry (V_ent, omega0, t = x = 0), at M0.

    Returns (tier, V_s, x_s): ``tier`` of :func:`.spin_down.spin_down_tier` with
    V_stop = V_opt; V_s, x_s the speed and depth where the spin stops, by the
    collocation of the row's tier, on rows with omega0 > 0 and tier >= 0;
    V_ent and 0 on rows without spin.  Rows of tier -1 with spin hold
    meaningless numbers (the caller sends them elsewhere).
    """
    if available():
        return _by_kernels(P)
    spinning = P.omega0 > 0
    tier = spin_down_tier(P, P.M0, P.V_opt)
    V_s, x_s = P.V_ent, np.zeros_like(P.F0)
    run = spinning & (tier >= 0)
    if np.any(run):
        idx = where_rows(run)
        st = State(P.V_ent[idx], np.zeros_like(P.F0[idx]), x_s[idx], P.omega0[idx])
        V, _, x = spin_down(P.take(idx), P.M0[idx], st, tier[idx])
        V_s, x_s = V_s.copy(), x_s.copy()
        V_s[idx], x_s[idx] = V, x
    return tier, V_s, x_s


def _column(v, shape):
    """``v`` as a contiguous float64 array of ``shape`` (a copy only where it is not one)."""
    if v.shape != shape:       # a scalar input's read-only broadcast view
        v = np.broadcast_to(v, shape)
    return np.ascontiguousarray(v, dtype=float)


def _columns(P):
    shape = P.F0.shape
    return [_column(v, shape) for v in (P.V_ent, P.omega0, P.I, P.mu, P.M0, P.gs, P.b, P.a,
                                        P.B, P.F0, P.Delta, P.b1, P.omega1)]


def _by_kernels(P):
    kernels = _kernels()
    shape = P.F0.shape
    cols = _columns(P)
    tier = np.empty(shape, np.int8)
    V, t, x = np.empty(shape), np.empty(shape), np.empty(shape)
    kernels["entry_with_tier"](*cols, _column(P.V_opt, shape), tier, V, t, x)
    spinning = P.omega0 > 0
    for k in range(1, len(SPIN_TIERS)):   # the other tiers, on their rows
        rows = spinning & (tier == k)
        if rows.any():
            idx = np.flatnonzero(rows)
            out = [np.empty(idx.size) for _ in range(3)]
            kernels[f"entry_tier{k}"](*(c[idx] for c in cols), *out)
            V[idx], x[idx] = out[0], out[2]
    if not spinning.all():
        V = np.where(spinning, V, P.V_ent)
        x = np.where(spinning, x, 0.0)
    return tier, V, x
