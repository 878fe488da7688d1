"""The mission's two hot spots, run as numba kernels where numba imports, else by numpy.

- The dynamic spin-down (:func:`spin_tier`, :func:`spin_collocation`,
  :func:`spin_down_at_entry`; :mod:`.spin_down` is their interface): one
  per-row definition, written by :mod:`._spin_kernel_gen` into
  ``_spin_kernels_generated.py`` with nodes and sweeps unrolled.  numba compiles
  it inside a loop over rows; numpy runs the very same function on whole
  columns (its ``where`` and ``minimum`` bound to numpy's).  One source, two
  ways to run it.
- :func:`fixed_spin_antiderivative`: the coasting antiderivative at fixed spin
  (``coast.closed_antiderivative``: the drag cubic's root by Newton's method and
  its partial fractions), on every closed-form mission.

Both round every operation as numpy does, in the same order (no fastmath, no
fused multiply-add), so the two paths give the same numbers bit for bit
(tests/test_kernels.py; tests/test_spin_down_pinned.py pins them).  A kernel
keeps each row in registers for its whole computation, where numpy makes a pass
over the block's work arrays for every operation, and LLVM vectorises the loop
over rows: that is why they are faster (docs/benchmarks.md has the figures).

Without numba (not importable, ``SPART_UQ_NO_NUMBA=1`` in the environment, or
:func:`disable`) the numpy path runs.  The kernels compile on first use and numba
caches them on disk where it finds a writable place, so that later processes
(the workers of a pool among them) load them instead of compiling again.
"""
from __future__ import annotations

import contextlib
import os
import threading
import types

import numpy as np

from . import _spin_kernels_generated as _gen
from .integrate import RationalAntiderivative
from .rows import State, where_rows

SPIN_TIERS = _gen.SPIN_TIERS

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
            kernels = _spin_kernels(numba, _OPTIONS)
            ns = {**globals(), "where": numba.njit(inline="always", **_OPTIONS)(_where)}
            ns["fixed_spin_row"] = numba.njit(inline="always", **_OPTIONS)(
                _bind(fixed_spin_row, ns))
            kernels["fixed_spin_coast"] = _jit(numba, _bind(_fixed_spin_coast, ns))
            _compiled.update(kernels)       # published whole: readers see all or none
    return _compiled


#: numba's options: IEEE arithmetic operation by operation, as numpy's
_OPTIONS = dict(fastmath=False, error_model="numpy", boundscheck=False, nogil=True)


def _jit(numba, fn):
    """numba.njit of ``fn``, cached on disk where numba finds a writable place for it."""
    try:
        return numba.njit(cache=True, **_OPTIONS)(fn)
    except RuntimeError:   # "cannot cache function ...: no locator available" (read-only)
        return numba.njit(**_OPTIONS)(fn)


def disable():
    """Run the numpy code from now on, here and in worker processes started later.

    Sets :data:`USE_NUMBA` False and ``SPART_UQ_NO_NUMBA=1`` in this process's
    environment, which the workers that joblib or dask start afterwards
    inherit.  (Workers already running keep their own setting: loky reuses its
    workers between calls; so does the forkserver that spart_uq's pools fork
    them from, until ``runner.pools.end_workers()`` ends it.)  The numbers are
    the same either way.
    """
    global USE_NUMBA
    USE_NUMBA = False
    os.environ[NO_NUMBA_ENV] = "1"


def available():
    """Whether the spin-down and :func:`fixed_spin_antiderivative` run as numba kernels."""
    return USE_NUMBA and not getattr(_here, "numpy_only", False) and _kernels() is not None


_here = threading.local()


@contextlib.contextmanager
def numpy_only():
    """The numpy code, in this thread, for the block (the numbers are the same).

    For a few rows in a process that will not run the model itself (a study's
    trial run in the parent of a worker pool): loading the kernels would cost it
    far more time and memory than the numpy code takes for those rows.
    """
    before = getattr(_here, "numpy_only", False)
    _here.numpy_only = True
    try:
        yield
    finally:
        _here.numpy_only = before


# --------------------------------------------------------------------------
# The dynamic spin-down: _spin_kernels_generated's per-row functions, run by
# numba over rows or by numpy on whole columns (_spin_kernel_gen says how)
# --------------------------------------------------------------------------

def _where(c, x, y):  # pragma: no cover - numba
    """np.where for one row."""
    return x if c else y


def _minimum(x, y):  # pragma: no cover - numba
    """np.minimum for one row: NaN if either is NaN."""
    m = x if (x != x or x <= y) else y
    return y if y != y else m


def _bind(fn, namespace):
    """``fn`` with its global names looked up in ``namespace``."""
    return types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__)


def _spin_kernels(numba, options):
    """numba's builds of the generated module: row functions inlined into their loops."""
    ns = dict(vars(_gen))
    ns["where"] = numba.njit(inline="always", **options)(_where)
    ns["minimum"] = numba.njit(inline="always", **options)(_minimum)
    for name in ("tier", *_gen.COLLOCATIONS):
        ns[name] = numba.njit(inline="always", **options)(_bind(getattr(_gen, name), ns))
    loops = ["tier_rows", "entry_rows", *(f"{c}_rows" for c in _gen.COLLOCATIONS)]
    return {name: _jit(numba, _bind(getattr(_gen, name), ns)) for name in loops}


#: The generated functions as numpy runs them: whole columns at once.
_NUMPY_NS = {**vars(_gen), "where": np.where, "minimum": np.minimum}
_NUMPY = {name: _bind(getattr(_gen, name), _NUMPY_NS)
          for name in ("tier", *_gen.COLLOCATIONS)}


def _params(P, M, shape):
    """The per-row parameters of the generated functions (PARAMS order), as columns."""
    return [_column(np.asarray(v, dtype=float), shape)
            for v in (P.I, P.mu, M, P.gs, P.b, P.a, P.B, P.F0, P.Delta, P.b1, P.omega1)]


def spin_tier(P, M, V_stop, V0, omega0):
    """:func:`.spin_down.spin_down_tier` of every row: int8, -1 where no tier suits it.

    P : Rows (n,); M [kg], V_stop [m/s], V0 [m/s], omega0 [rad/s] : (n,) or scalar.
    """
    shape = np.shape(P.F0)
    cols = _params(P, M, shape)
    if available():
        tier = np.empty(shape, np.int8)
        _kernels()["tier_rows"](_column(np.asarray(V0, float), shape),
                                _column(np.asarray(omega0, float), shape), *cols,
                                _column(np.asarray(V_stop, float), shape), tier)
        return tier
    with np.errstate(all="ignore"):   # as the kernel: NaN rows fail the tests, silently
        tier = _NUMPY["tier"](V0, omega0, *cols, V_stop)
    return np.broadcast_to(np.asarray(tier, np.int8), shape).copy()


def spin_collocation(k, P, M, st):
    """The collocation of tier ``k`` (:data:`.spin_down.SPIN_TIERS`) from state ``st``
    at mass ``M`` to omega = 0, on every row: (V [m/s], t [s], x [m])."""
    name = _gen.COLLOCATIONS[k]
    shape = np.shape(P.F0)
    cols = _params(P, M, shape)
    state = [_column(np.asarray(v, float), shape) for v in (st.V, st.t, st.x, st.omega)]
    if available():
        out = [np.empty(shape) for _ in range(3)]
        _kernels()[f"{name}_rows"](*state, *cols, *out)
        return tuple(out)
    with np.errstate(all="ignore"):   # as the kernel, which raises no floating-point flags
        return _NUMPY[name](*state, *cols)


def spin_down_at_entry(P):
    """Tier and spin-down of every row of ``P`` from entry (V_ent, omega0, t = x = 0), at M0.

    Returns (tier, V_s, x_s): ``tier`` of :func:`.spin_down.spin_down_tier` with
    V_stop = V_opt; V_s, x_s the speed [m/s] and depth [m] where the spin stops, by
    the collocation of the row's tier, on rows with omega0 > 0 and tier >= 0;
    V_ent and 0 on rows without spin.  Rows of tier -1 with spin hold
    meaningless numbers (the caller sends them elsewhere).
    """
    if available():
        return _entry_by_kernels(P)
    from .spin_down import spin_down
    spinning = P.omega0 > 0
    tier = spin_tier(P, P.M0, P.V_opt, P.V_ent, P.omega0)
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
    """``v`` as a writable contiguous float64 array of ``shape`` (a copy only where it
    is not one).  Writable, because numba types a read-only array apart and would
    compile a kernel again for every pattern of read-only inputs (pandas hands those out)."""
    if v.shape != shape:       # a scalar input's read-only broadcast view
        v = np.broadcast_to(v, shape)
    v = np.ascontiguousarray(v, dtype=float)
    return v if v.flags.writeable else v.copy()


def _entry_by_kernels(P):
    """spin_down_at_entry in one pass for tier 0 (with every row's tier), then the
    other tiers' collocations on their rows."""
    kernels = _kernels()
    shape = P.F0.shape
    V0, w0 = _column(P.V_ent, shape), _column(P.omega0, shape)
    cols = _params(P, P.M0, shape)
    tier = np.empty(shape, np.int8)
    V, t, x = np.empty(shape), np.empty(shape), np.empty(shape)
    kernels["entry_rows"](V0, w0, *cols, _column(P.V_opt, shape), tier, V, t, x)
    spinning = P.omega0 > 0
    for k in range(1, len(SPIN_TIERS)):   # the other tiers, on their rows
        rows = spinning & (tier == k)
        if rows.any():
            idx = np.flatnonzero(rows)
            out = [np.empty(idx.size) for _ in range(3)]
            zero = np.zeros(idx.size)
            kernels[f"{_gen.COLLOCATIONS[k]}_rows"](
                V0[idx], zero, zero, w0[idx], *(c[idx] for c in cols), *out)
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
    """``coast.closed_antiderivative``'s G for a fixed-spin law, by one pass of
    :func:`fixed_spin_row`: compiled by numba where it is, else run by numpy.

    M: (m,) or (k, m) masses [kg]; the others (m,) per row: gs [m/s^2], and p
    [-], c [m/s] of :func:`.rows.rational_coefficients` for constant or frozen
    spin, F0 [N], B [N s^2/m^2], Delta [m/s].  The row function is
    ``coast._rational_antiderivative``'s numpy code -- the cubic's coefficients,
    Newton's start from -Delta, two Newton steps of
    :func:`.integrate.cubic_factor` and the partial fractions of
    :class:`.integrate.RationalAntiderivative` -- in the same operations and
    order, so G is the same bit for bit.

    Returns (G, fine), or None for other shapes.  ``fine`` (M's shape) is False
    where a row needs a branch the row function leaves out: Newton not yet at
    rounding level (the closed cubic root), or a cubic that is not positive by
    its signs alone (the soil may not stop the penetrator: the full test of
    ``coast._cubic_positive``).  The caller recomputes those rows with
    ``coast._rational_antiderivative``; on the others the soil stops the penetrator.
    """
    shape = np.shape(M)
    if len(shape) not in (1, 2) or any(np.shape(v) != shape[-1:] for v in (p, c)):
        return None
    M2 = np.reshape(np.asarray(M, float), (-1, shape[-1]))
    M2 = _column(M2, M2.shape)
    cols = [_column(np.asarray(v, float), shape[-1:]) for v in (gs, p, c, F0, B, Delta)]
    if available():
        out = np.empty((len(_COAST_FIELDS),) + M2.shape)
        flags = np.empty(M2.shape, np.int8)
        _kernels()["fixed_spin_coast"](M2, *cols, out, flags)
    else:
        with np.errstate(all="ignore"):   # rows that overflow are not fine: redone by numpy
            *out, flags = _NUMPY_ROW(M2, *cols)
    G = object.__new__(RationalAntiderivative)
    G.__dict__.update({k: v.reshape(shape) for k, v in zip(_COAST_FIELDS, out)})
    G.real, G.pole_free, fine = ((flags & bit).astype(bool).reshape(shape)
                                 for bit in (_REAL, _POLE_FREE, _FINE))
    G.any_real, G.any_pole_free = bool(G.real.any()), bool(G.pole_free.any())
    return G, fine


# bits of the one int8 flag per (mass, row): a single byte store keeps the
# kernel's loop vectorised, three separate ones do not
_REAL, _POLE_FREE, _FINE = 1, 2, 4


def fixed_spin_row(M, gs, p, c, F0, B, D):  # pragma: no cover - numba
    """``coast._rational_antiderivative`` (fixed spin) for one (mass, row), or for
    all of them at once by numpy: RationalAntiderivative's arrays (_COAST_FIELDS)
    and the row's flags (_REAL, _POLE_FREE, _FINE bits).  Branches are ``where``."""
    Mgs = M * gs
    c1 = F0 - Mgs * p
    c0 = F0 * D - Mgs * c
    # Newton from -Delta, its first step in closed form; then cubic_factor's two
    # steps, written out (a loop here keeps LLVM from vectorising)
    r = -D - (Mgs * (p * D - c)) / ((B * D) * D + c1)
    a1 = c1 / B
    a0 = c0 / B
    two_a2 = 2.0 * D
    step = ((((r + D) * r + a1) * r) + a0) / (((r * 3.0 + two_a2) * r) + a1)
    r = r - step
    step = ((((r + D) * r + a1) * r) + a0) / (((r * 3.0 + two_a2) * r) + a1)
    r = r - step
    s = D + r
    q = a1 + r * s
    # RationalAntiderivative(M p, M c, 0, B, r, s, q)
    n2 = M * p
    n1 = M * c
    A = ((n2 * r + n1) * r) / ((r + s) * r + q)
    C = n2 - A
    h = 0.5 * s
    w2 = q - h * h
    w = np.sqrt(np.abs(w2))
    inv_c3 = 1.0 / B
    inv_w = 1.0 / w
    K = ((n1 - A * s) + (r - h) * C) * (inv_w * inv_c3)
    real = where(w2 > 0, 0, 1)
    pole_free = where(A == 0, 1, 0)
    # the numpy code's branches: cubic_factor's slow rows, _cubic_positive's hard rows
    fine = where((np.abs(step) <= 1e-10 * (np.abs(r) + np.abs(D))) & (c0 > 0) & (c1 >= 0),
                 1, 0)
    return (r, s, q, h, w, inv_w, K, A * inv_c3, (0.5 * inv_c3) * C,
            real * 1 + pole_free * 2 + fine * 4)


def _fixed_spin_coast(M, gs, p, c, F0, B, Delta, out, flags):  # pragma: no cover - numba
    """numba's loop of fixed_spin_row over (mass, row)."""
    for j in range(M.shape[0]):
        for i in range(M.shape[1]):
            (out[0, j, i], out[1, j, i], out[2, j, i], out[3, j, i], out[4, j, i],
             out[5, j, i], out[6, j, i], out[7, j, i], out[8, j, i], flags[j, i]) = \
                fixed_spin_row(M[j, i], gs[i], p[i], c[i], F0[i], B[i], Delta[i])


#: fixed_spin_row as numpy runs it: on the (k, m) masses and (m,) rows at once.
_NUMPY_ROW = _bind(fixed_spin_row, {**globals(), "where": np.where})
