"""Two hot spots of the mission, compiled by numba: the same numbers as numpy's, faster.

- :func:`fixed_spin_antiderivative`: the coasting antiderivative at fixed spin
  (``coast.closed_antiderivative``: the drag cubic's root by Newton's method and
  its partial fractions), on every closed-form mission.
- :func:`spin_down_at_entry`: dynamic spin's tier test and spin-down from entry
  (:func:`.spin_down.spin_down_tier`, :func:`.spin_down.spin_down`), by the
  per-row kernels of ``_spin_kernels_generated.py`` (written by
  :mod:`._spin_kernel_gen`, nodes and sweeps unrolled).

Every operation is the numpy code's, in its order (no fastmath, no fused
multiply-add), so the results are the same bit for bit (tests/test_kernels.py).
Each row is computed in registers in one pass, where numpy makes a pass over the
block's work arrays for every operation; LLVM vectorises the loop over rows.
With both, the matched mission is 1.3-1.4x faster with constant spin and
about 2x with dynamic spin (benchmarks/bench_simulate.py prints the figures).
Without numba (not importable, ``SPART_UQ_NO_NUMBA=1`` in the environment, or
:func:`disable`) the numpy code runs.

The kernels are compiled on first use (about 2 s on the 2-core machine) and
cached on disk by numba where it finds a writable place; a later process loads
them in a fraction of that, after numba's import (about 0.4 s).
"""
from __future__ import annotations

import os
import threading

import numpy as np

from .integrate import RationalAntiderivative
from .rows import State, where_rows
from .spin_down import SPIN_TIERS, spin_down, spin_down_tier

#: The environment variable that turns the kernels off, here and in every worker
#: process (they inherit the environment; a module attribute set in the parent
#: does not reach a loky or dask worker): ``SPART_UQ_NO_NUMBA=1``.
NO_NUMBA_ENV = "SPART_UQ_NO_NUMBA"

#: Use the numba kernels where numba imports; False forces the numpy code
#: (the numbers are the same either way).  Read from :data:`NO_NUMBA_ENV` at import.
USE_NUMBA = os.environ.get(NO_NUMBA_ENV, "").strip().lower() in ("", "0", "false", "no")

_compiled = {}
_missing = []
# The first use imports numba and builds the dispatchers.  Threads that arrive
# together (a dask worker's threads, a thread pool over chunks) would each import
# numba while another is half-way through it -- an ImportError of a partially
# initialised module, taken here for "numba is missing" for the rest of the
# process -- and each build its own dispatchers, compiled twice.  The lock makes
# the first use one event; numba serialises the compilations on first call.
_lock = threading.Lock()


def _kernels():
    """{name: compiled kernel}, compiled (or loaded from numba's cache) on first call;
    None where numba is missing.  Safe to call from several threads at once: the
    first compiles, the others wait and get the same dict."""
    if _missing:
        return None
    if _compiled:
        return _compiled
    with _lock:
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
            kernels = {name: _jit(numba, getattr(gen, name)) for name in names}
            kernels["fixed_spin_coast"] = _jit(numba, _fixed_spin_coast)
            _compiled.update(kernels)       # published whole: readers see all or none
    return _compiled


def _jit(numba, fn):
    """numba.njit of ``fn``, cached on disk where numba finds a writable place for it."""
    options = dict(fastmath=False, error_model="numpy", boundscheck=False, nogil=True)
    try:
        return numba.njit(cache=True, **options)(fn)
    except RuntimeError:   # "cannot cache function ...: no locator available" (read-only)
        return numba.njit(**options)(fn)


def disable():
    """Run the numpy code from now on, here and in worker processes started later.

    Sets :data:`USE_NUMBA` False and ``SPART_UQ_NO_NUMBA=1`` in this process's
    environment, which the workers that joblib or dask start afterwards
    inherit.  (Workers already running keep their own setting: loky reuses its
    workers between calls.)  The numbers are the same either way.
    """
    global USE_NUMBA
    USE_NUMBA = False
    os.environ[NO_NUMBA_ENV] = "1"


def available():
    """Whether :func:`spin_down_at_entry` and :func:`fixed_spin_antiderivative` run the
    numba kernels."""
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


# --------------------------------------------------------------------------
# The coasting antiderivative at fixed spin (coast.closed_antiderivative)
# --------------------------------------------------------------------------

#: Per-(mass, row) float outputs of _fixed_spin_coast: RationalAntiderivative's arrays.
_COAST_FIELDS = ("r", "s", "q", "h", "w", "inv_w", "K", "A3", "C3")


def fixed_spin_antiderivative(M, gs, p, c, F0, B, Delta):
    """``coast.closed_antiderivative``'s G for a fixed-spin law, by one kernel pass.

    M: (m,) or (k, m) masses; the others (m,) per row (p, c of
    :func:`.rows.rational_coefficients` for constant or frozen spin).  The
    kernel is that function's numpy code -- the cubic's coefficients, Newton's
    start from -Delta, two Newton steps of :func:`.integrate.cubic_factor` and
    the partial fractions of :class:`.integrate.RationalAntiderivative` -- in the
    same operations and order, so G is the same bit for bit.

    Returns (G, fine), or None without numba (or for other shapes).  ``fine``
    (M's shape) is False where a row needs a branch the kernel leaves out:
    Newton not yet at rounding level (the closed cubic root), or a cubic that
    is not positive by its signs alone (the soil may not stop the penetrator:
    the full test of ``coast._cubic_positive``).  The caller recomputes those
    rows with the numpy code; on the others the soil stops the penetrator.
    """
    if not available():
        return None
    shape = np.shape(M)
    if len(shape) not in (1, 2) or any(np.shape(v) != shape[-1:] for v in (p, c)):
        return None
    M2 = np.ascontiguousarray(np.reshape(M, (-1, shape[-1])), dtype=float)
    cols = [_column(v, shape[-1:]) for v in (gs, p, c, F0, B, Delta)]
    out = np.empty((len(_COAST_FIELDS),) + M2.shape)
    flags = np.empty(M2.shape, np.int8)
    _kernels()["fixed_spin_coast"](M2, *cols, out, flags)
    G = object.__new__(RationalAntiderivative)
    G.__dict__.update({k: v.reshape(shape) for k, v in zip(_COAST_FIELDS, out)})
    G.real, G.pole_free, fine = ((flags & bit).astype(bool).reshape(shape)
                                 for bit in (_REAL, _POLE_FREE, _FINE))
    G.any_real, G.any_pole_free = bool(G.real.any()), bool(G.pole_free.any())
    return G, fine


# bits of the kernel's one int8 flag per (mass, row): a single byte store keeps
# the loop vectorised, three separate ones do not
_REAL, _POLE_FREE, _FINE = 1, 2, 4


def _fixed_spin_coast(M, gs, p, c, F0, B, Delta, out, flags):  # pragma: no cover - numba
    """coast.closed_antiderivative (fixed spin) per (mass, row); see fixed_spin_antiderivative."""
    for j in range(M.shape[0]):
        for i in range(M.shape[1]):
            Mj, D, Bi = M[j, i], Delta[i], B[i]
            Mgs = Mj * gs[i]
            c1 = F0[i] - Mgs * p[i]
            c0 = F0[i] * D - Mgs * c[i]
            # Newton from -Delta, its first step in closed form; then cubic_factor's two
            # steps, written out (a loop here keeps LLVM from vectorising)
            r = -D - (Mgs * (p[i] * D - c[i])) / ((Bi * D) * D + c1)
            a1 = c1 / Bi
            a0 = c0 / Bi
            two_a2 = 2.0 * D
            step = ((((r + D) * r + a1) * r) + a0) / (((r * 3.0 + two_a2) * r) + a1)
            r = r - step
            step = ((((r + D) * r + a1) * r) + a0) / (((r * 3.0 + two_a2) * r) + a1)
            r = r - step
            s = D + r
            q = a1 + r * s
            # RationalAntiderivative(M p, M c, 0, B, r, s, q)
            n2 = Mj * p[i]
            n1 = Mj * c[i]
            A = ((n2 * r + n1) * r) / ((r + s) * r + q)
            C = n2 - A
            h = 0.5 * s
            w2 = q - h * h
            w = np.sqrt(np.abs(w2))
            inv_c3 = 1.0 / Bi
            inv_w = 1.0 / w
            K = ((n1 - A * s) + (r - h) * C) * (inv_w * inv_c3)
            out[0, j, i], out[1, j, i], out[2, j, i], out[3, j, i] = r, s, q, h
            out[4, j, i], out[5, j, i], out[6, j, i] = w, inv_w, K
            out[7, j, i], out[8, j, i] = A * inv_c3, (0.5 * inv_c3) * C
            real = 1
            if w2 > 0:
                real = 0
            pole_free = 0
            if A == 0:
                pole_free = 1
            # the numpy code's branches: cubic_factor's slow rows, _cubic_positive's hard rows
            fine = 0
            if np.abs(step) <= 1e-10 * (np.abs(r) + np.abs(D)):
                if c0 > 0:
                    if c1 >= 0:
                        fine = 1
            flags[j, i] = real * 1 + pole_free * 2 + fine * 4
