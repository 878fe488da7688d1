"""The fixed-thrust burn at a fixed spin rule by Radau IIA collocation in time.

Where the spin rule fixes the drag law for the whole burn (spin 'none',
'constant', Routh's with the default I, or dynamic spin stopped before
ignition and unable to restart), alpha = 0 and the thrust can move the
penetrator from rest throughout (so it never stalls), the burn of
:func:`.thrust.burn_thrust` is the scalar ODE

    M(t) dV/dt = (1 - k_rot) R + M(t) g sin(theta) - F(V),   M(t) = M0 - (R/I_sp) t,

with dx/dt = V, over the known time T = M_ch I_sp / R.  The speed relaxes to
its terminal value on the time scale tau = M / F'(V) and then drifts slowly
as the mass falls: a stiff problem whose solution is smooth.  It is solved by
the 3-stage Radau IIA method (order 5, L-stable, stiffly accurate) with two
Newton iterations per step, on a mesh that grows with the decay of the start
transient (:func:`burn_mesh`), and the depth by the method's own quadrature.
Each row takes 4 to 18 steps (14-15 on the benchmark's rows) where RK4 in
time needed 64 to 4096 (docs/thrust.md).

:func:`radau_step` is written with arithmetic alone, so that the same source
runs on numpy arrays and, compiled by numba, row by row (:func:`_kernel`, used
by :func:`fixed_thrust_burn` where :func:`.kernels.available`): the numbers
are the same bit for bit.
"""
from __future__ import annotations

import math
import threading

import numpy as np

_JITABLE = []   # (fn, inline): the kernel's functions for numba; plain Python else


def _jitable(fn=None, *, inline=True):
    """Mark ``fn`` for :func:`_kernel`, which registers it with numba only when it
    builds the kernel: importing numba here made every process pay for it, also
    those that never run this burn.

    ``inline``: numba inlines ``fn`` into its caller's IR (the step's arithmetic,
    so that the row loop vectorises).  The loops themselves are not: inlining
    them too made numba type the step's body again at each level, a cold start
    several times longer for the same machine code's speed (docs/benchmarks.md).
    """
    if fn is None:
        return lambda f: _jitable(f, inline=inline)
    _JITABLE.append((fn, inline))
    return fn

# Radau IIA, 3 stages: nodes c = (4 -+ sqrt 6)/10, 1 and the integration matrix A
# (Hairer & Wanner, Solving ODEs II, Table IV.5.6); the weights are A's last row.
_R6 = math.sqrt(6.0)
C1, C2 = (4.0 - _R6) / 10.0, (4.0 + _R6) / 10.0
A11, A12 = (88.0 - 7.0 * _R6) / 360.0, (296.0 - 169.0 * _R6) / 1800.0
A13 = (-2.0 + 3.0 * _R6) / 225.0
A21, A22 = (296.0 + 169.0 * _R6) / 1800.0, (88.0 + 7.0 * _R6) / 360.0
A23 = (-2.0 - 3.0 * _R6) / 225.0
A31, A32, A33 = (16.0 - _R6) / 36.0, (16.0 + _R6) / 36.0, 1.0 / 9.0

#: The mesh, in units of the relaxation time tau: step k of the start transient
#: is tau STEPS[k], from the points THETA[k] = -KAPPA ln(1 - k FIRST_STEP/KAPPA)
#: (steps that grow as exp(t/(KAPPA tau)): the transient decays as exp(-t/tau) and
#: the local error of order 5 as h^6, so every step of it carries about the same
#: error); the first is FIRST_STEP tau.  After the table (16 tau), or once a
#: step would pass T/N_MIN, equal steps of at most T/N_MIN to the end.  Set so
#: that every depth and time is within 1e-6 of the reference (docs/thrust.md).
FIRST_STEP = 0.4
KAPPA = 6.0
N_MIN = 4
THETA = np.array([-KAPPA * math.log1p(-k * FIRST_STEP / KAPPA) for k in range(15)])
STEPS = np.diff(THETA)
#: Largest Newton correction of the second iteration, relative to the speed at
#: burn-out, that a row may show; a row above it is solved by the RK4 burn
#: instead (quadratic convergence: the error left is about half its square).
NEWTON_TOL = 1e-3
#: Rows per pass of the kernel over the steps (the work arrays stay in L1/L2).
TILE = 512


@_jitable
def drag_and_slope(V, F0, B, p, c, Delta, spin):
    """(F, dF/dV) of the drag at fixed spin: F_V (V + Delta)/(p V + c), Eq. (8)-(9)
    with (p, c) of :func:`.rows.rational_coefficients`, or Poncelet's F_V where
    ``spin`` is False [N], [N s/m]."""
    FV = F0 + B * V * V
    if spin:
        inv = 1.0 / (p * V + c)
        g = (V + Delta) * inv
        return FV * g, (2.0 * B * V) * g + FV * ((c - p * Delta) * inv * inv)
    return FV, 2.0 * B * V


@_jitable
def _newton(V, h, Y1, Y2, Y3, f1, f2, f3, j1, j2, j3):
    """One Newton iteration of the Radau IIA stage equations Y = V + h A f(Y).

    The 3x3 system (I - h A diag(j)) dY = -(Y - V - h A f) is solved by its
    adjugate.  Returns the new stages and the largest |dY| [m/s].
    """
    G1 = Y1 - V - h * (A11 * f1 + A12 * f2 + A13 * f3)
    G2 = Y2 - V - h * (A21 * f1 + A22 * f2 + A23 * f3)
    G3 = Y3 - V - h * (A31 * f1 + A32 * f2 + A33 * f3)
    z1, z2, z3 = h * j1, h * j2, h * j3
    N11, N12, N13 = 1.0 - A11 * z1, -A12 * z2, -A13 * z3
    N21, N22, N23 = -A21 * z1, 1.0 - A22 * z2, -A23 * z3
    N31, N32, N33 = -A31 * z1, -A32 * z2, 1.0 - A33 * z3
    a11, a12, a13 = N22 * N33 - N23 * N32, N13 * N32 - N12 * N33, N12 * N23 - N13 * N22
    a21, a22, a23 = N23 * N31 - N21 * N33, N11 * N33 - N13 * N31, N13 * N21 - N11 * N23
    a31, a32, a33 = N21 * N32 - N22 * N31, N12 * N31 - N11 * N32, N11 * N22 - N12 * N21
    scale = -1.0 / (N11 * a11 + N12 * a21 + N13 * a31)
    d1 = (a11 * G1 + a12 * G2 + a13 * G3) * scale
    d2 = (a21 * G1 + a22 * G2 + a23 * G3) * scale
    d3 = (a31 * G1 + a32 * G2 + a33 * G3) * scale
    big = np.maximum(np.maximum(np.abs(d1), np.abs(d2)), np.abs(d3))
    return Y1 + d1, Y2 + d2, Y3 + d3, big


@_jitable
def radau_step(V, t, h, M0, m, P0, gs, F0, B, p, c, Delta, spin):
    """One Radau IIA step of the fixed-thrust burn from (t, V) over h [s].

    M = M0 - m t [kg] (m = R/I_sp [kg/s]); the push P0 + M g s [N] (P0 =
    (1 - k_rot) R); the drag of :func:`drag_and_slope`.  Two Newton iterations
    from the constant start V at every node.  Returns (V at t + h [m/s], depth
    over the step [m], the second iteration's largest correction [m/s]).
    """
    M1, M2, M3 = M0 - m * (t + C1 * h), M0 - m * (t + C2 * h), M0 - m * (t + h)
    i1, i2, i3 = 1.0 / M1, 1.0 / M2, 1.0 / M3
    Q1, Q2, Q3 = P0 + M1 * gs, P0 + M2 * gs, P0 + M3 * gs
    F, dF = drag_and_slope(V, F0, B, p, c, Delta, spin)   # the first iterate: Y = V
    Y1, Y2, Y3, big = _newton(V, h, V, V, V, (Q1 - F) * i1, (Q2 - F) * i2, (Q3 - F) * i3,
                              -dF * i1, -dF * i2, -dF * i3)
    F1, d1 = drag_and_slope(Y1, F0, B, p, c, Delta, spin)
    F2, d2 = drag_and_slope(Y2, F0, B, p, c, Delta, spin)
    F3, d3 = drag_and_slope(Y3, F0, B, p, c, Delta, spin)
    Y1, Y2, Y3, big = _newton(V, h, Y1, Y2, Y3, (Q1 - F1) * i1, (Q2 - F2) * i2, (Q3 - F3) * i3,
                              -d1 * i1, -d2 * i2, -d3 * i3)
    return Y3, h * (A31 * Y1 + A32 * Y2 + A33 * Y3), big




@_jitable
def _mesh_step(k, table, tau, j, hu, T, t, n):
    """Step k of a row's mesh [s] (:func:`burn_mesh`), with t where it starts; 0 once
    the row's n steps are done (a step of length 0 changes nothing, exactly)."""
    h = tau * table if k < j else hu
    if k == n - 1:   # the last step ends at T
        h = T - t
    if k >= n:
        h = 0.0
    return h


@_jitable(inline=False)
def _rows_pass(V, t, x, tau, j, hu, T, n, M0, m, P0, gs, F0, B, p, c, Delta, spin,
               big):  # pragma: no cover - compiled by numba
    """:func:`_numpy_pass` TILE rows at a time, each tile for its rows' largest n."""
    for start in range(0, V.shape[0], TILE):
        s = slice(start, start + TILE)
        _tile_pass(V[s], t[s], x[s], tau[s], j[s], hu[s], T[s], n[s], M0[s], m[s], P0[s],
                   gs[s], F0[s], B[s], p[s], c[s], Delta[s], spin, big[s])


@_jitable(inline=False)
def _tile_pass(V, t, x, tau, j, hu, T, n, M0, m, P0, gs, F0, B, p, c, Delta, spin,
               big):  # pragma: no cover - compiled by numba
    """The steps of the rows of one tile (views: the loops run from 0, so numba drops
    its test for negative indices, which kept LLVM from vectorising)."""
    rows = V.shape[0]
    for k in range(n.max()):
        table = STEPS[min(k, STEPS.shape[0] - 1)]
        for i in range(rows):
            # every load before every store: LLVM cannot tell the arrays apart
            ti, xi, bi = t[i], x[i], big[i]
            h = _mesh_step(k, table, tau[i], j[i], hu[i], T[i], ti, n[i])
            V1, dx, b = radau_step(V[i], ti, h, M0[i], m[i], P0[i], gs[i], F0[i], B[i],
                                   p[i], c[i], Delta[i], spin)
            V[i] = V1
            x[i] = xi + dx
            t[i] = ti + h
            big[i] = np.maximum(bi, b)


def _kernel_spin(V, t, x, tau, j, hu, T, n, M0, m, P0, gs, F0, B, p, c, Delta,
                 big):  # pragma: no cover - compiled by numba
    """:func:`_rows_pass` with the spinning drag law, fixed at compile time (a branch
    on a run-time flag inside the row loop keeps LLVM from vectorising it)."""
    _rows_pass(V, t, x, tau, j, hu, T, n, M0, m, P0, gs, F0, B, p, c, Delta, True, big)


def _kernel_poncelet(V, t, x, tau, j, hu, T, n, M0, m, P0, gs, F0, B, p, c, Delta,
                     big):  # pragma: no cover - compiled by numba
    """:func:`_rows_pass` with Poncelet's drag (spin 'none')."""
    _rows_pass(V, t, x, tau, j, hu, T, n, M0, m, P0, gs, F0, B, p, c, Delta, False, big)


def _numpy_pass(V, t, x, tau, j, hu, T, n, M0, m, P0, gs, F0, B, p, c, Delta, spin, big):
    """The kernel's steps by numpy on every row at once, in place (the same numbers:
    the steps past a row's n have length 0 and change nothing)."""
    for k in range(int(n.max(initial=0))):
        h = np.where(k < j, tau * STEPS[min(k, STEPS.shape[0] - 1)], hu)
        h = np.where(k == n - 1, T - t, h)
        h = np.where(k >= n, 0.0, h)
        V1, dx, b = radau_step(V, t, h, M0, m, P0, gs, F0, B, p, c, Delta, spin)
        V[:], x[:], t[:], big[:] = V1, x + dx, t + h, np.maximum(big, b)


_compiled = {}
_build_lock = threading.Lock()   # one registration of _JITABLE, one build


def _kernel(spin):
    """The numba kernel of the drag law (spin or Poncelet's), compiled (or loaded from
    numba's cache) on first use; None where the project's kernels are off
    (:func:`.kernels.available`)."""
    from . import kernels
    if not kernels.available():
        return None
    with _build_lock:
        if not _compiled:
            import numba
            from numba.extending import register_jitable
            for fn, inline in _JITABLE:   # returns fn itself, with numba's overload registered
                register_jitable(inline="always" if inline else "never")(fn)
            built = {True: kernels._jit(numba, _kernel_spin),
                     False: kernels._jit(numba, _kernel_poncelet)}
            _compiled.update(built)   # in one step: another thread never sees a part
    return _compiled[bool(spin)]


def relaxation_time(M0, V0, P0, gs, F0, B, p, c, Delta, spin):
    """tau = M0 / F'(V) [s] at the faster of the start speed and Poncelet's terminal
    speed sqrt((P0 + M0 g s - F0)/B) under the thrust: the fastest decay of the
    start transient.  NaN where F' is not positive there."""
    V_term = np.sqrt(np.maximum(P0 + M0 * gs - F0, 0.0) / B)
    _, slope = drag_and_slope(np.maximum(V0, V_term), F0, B, p, c, Delta, spin)
    return np.where(slope > 0, M0 / np.where(slope > 0, slope, 1.0), np.nan)


def burn_mesh(T, tau):
    """The steps of a burn over [0, T] [s] with relaxation time tau [s]: (j, hu, n).

    The first j steps are tau STEPS[:j] (the transient's table), the others
    equal, hu [s] each, the last ending at T; n steps in all, from N_MIN (T
    within a step of the table) to len(STEPS) + N_MIN.  A function of the row
    alone.
    """
    h_max = T / N_MIN
    with np.errstate(invalid="ignore", divide="ignore"):
        j = np.minimum(np.searchsorted(STEPS, h_max / tau),          # steps below h_max
                       np.searchsorted(THETA[1:], T / tau))          # ends before T
    rest = T - tau * THETA[j]
    u = np.maximum(np.ceil(rest / h_max), 1.0)
    return j, rest / u, j + u.astype(np.int64)


def fixed_thrust_burn(V0, M0, T, m, P0, gs, F0, B, p, c, Delta, spin):
    """The fixed-thrust burn at fixed spin from speed V0 over T [s], every row.

    Parameters
    ----------
    V0 : (k,) ndarray -- speed at ignition [m/s].  M0 : mass there [kg].
    T : burn time [s] (> 0).  m : R / I_sp, the mass flow [kg/s].
    P0 : (1 - k_rot) R [N].  gs : g sin(theta) [m/s^2].
    F0 [N], B [N s^2/m^2], p [-], c [m/s], Delta [m/s] : the drag
    F_V (V + Delta)/(p V + c), or F_V where ``spin`` is False.
    All (k,) arrays (or broadcasting against V0).

    Returns
    -------
    V, L : (k,) ndarray -- speed at burn-out [m/s], depth of the burn [m].
    fine : (k,) bool -- Newton converged (NEWTON_TOL) and every number is finite;
        the other rows need the RK4 burn.
    """
    shape = np.shape(V0)
    consts = [np.broadcast_to(v, shape) for v in (M0, m, P0, gs, F0, B, p, c, Delta)]
    tau = relaxation_time(consts[0], V0, *consts[2:], spin)
    T = np.broadcast_to(T, shape)
    ok_tau = np.isfinite(tau) & (T > 0)
    tau = np.where(ok_tau, tau, T)   # a mesh for every row; those rows are not fine
    j, hu, n = burn_mesh(T, tau)
    V, t, L, big = np.array(V0, dtype=float), np.zeros(shape), np.zeros(shape), np.zeros(shape)
    cols = [V, t, L] + [_writable(v) for v in (tau, j, hu, T, n)] + [_writable(v) for v in consts]
    kernel = _kernel(spin)
    if kernel is None:
        _numpy_pass(*cols, bool(spin), big)
    else:
        kernel(*cols, big)
    fine = ok_tau & (big <= NEWTON_TOL * np.abs(V)) & np.isfinite(V) & np.isfinite(L)
    return V, L, fine


def _writable(v):
    """``v`` as a contiguous writable array, a copy only where it is not one (numba types
    read-only arrays apart and would compile the kernel again for each pattern)."""
    v = np.ascontiguousarray(v)
    return v if v.flags.writeable else v.copy()
