"""Vectorised integrators: closed forms and fixed-step Runge-Kutta over arrays.

Every function advances one value per trajectory; there is no Python loop
over trajectories, only over the (fixed, small) number of steps.
"""
from __future__ import annotations

import numpy as np


def rk4(rhs, s0, s1, y0, n):
    """Classical 4th-order Runge-Kutta from s0 to s1 in ``n`` equal steps.

    Parameters
    ----------
    rhs : callable ``rhs(s, y) -> tuple of (m,) arrays``, dy/ds.
    s0, s1 : (m,) ndarray -- start and end of the independent variable (may
        decrease; a zero-length interval returns ``y0`` unchanged).
    y0 : tuple of (m,) ndarray -- initial state.
    n : int -- number of steps.

    Returns
    -------
    y : tuple of (m,) ndarray -- the state at s1.
    """
    h = (s1 - s0) / n
    y = tuple(y0)
    for i in range(n):
        s = s0 + i * h
        k1 = rhs(s, y)
        k2 = rhs(s + 0.5 * h, tuple(v + 0.5 * h * k for v, k in zip(y, k1)))
        k3 = rhs(s + 0.5 * h, tuple(v + 0.5 * h * k for v, k in zip(y, k2)))
        k4 = rhs(s + h, tuple(v + h * k for v, k in zip(y, k3)))
        y = tuple(v + h / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                  for v, a, b, c, d in zip(y, k1, k2, k3, k4))
    return y


def cubic_factor(c3, c2, c1, c0, r0, iterations=6):
    """Factor c3 V^3 + c2 V^2 + c1 V + c0 = c3 (V - r)(V^2 + s V + q), row by row.

    The real root r is found by Newton's method from ``r0`` (for the SPART drag
    cubic the root is near -Delta, exact without gravity); the quadratic factor
    follows by synthetic division.

    Parameters
    ----------
    c3, c2, c1, c0, r0 : (m,) ndarray -- real coefficients (c3 != 0), start value.

    Returns
    -------
    r, s, q : (m,) ndarray
    """
    a2, a1, a0 = c2 / c3, c1 / c3, c0 / c3
    r = r0
    # A fixed count (the drag cubic converges in 3-4 from -Delta), so that each
    # row's root does not depend on the other rows of the block.
    for _ in range(iterations):
        f = ((r + a2) * r + a1) * r + a0
        df = (3.0 * r + 2.0 * a2) * r + a1
        r = r - f / np.where(df != 0, df, 1.0)
    s = a2 + r
    q = a1 + r * s
    return r, s, q


def rational_antiderivative(n2, n1, n0, c3, r, s, q):
    """An antiderivative of (n2 V^2 + n1 V + n0) / (c3 (V - r)(V^2 + s V + q)).

    Partial fractions: A/(V - r) + (C V + E)/(V^2 + s V + q), with
    A = N(r)/(r^2 + s r + q), C = n2 - A, E = n1 - A s + r C; the quadratic
    part gives (C/2) ln(V^2 + sV + q) and an arctangent (complex roots) or a
    logarithm (real roots).  Valid on any interval free of roots.

    Parameters
    ----------
    n2, n1, n0 : (m,) ndarray -- numerator coefficients.
    c3, r, s, q : (m,) ndarray -- from :func:`cubic_factor`.

    Returns
    -------
    G : callable, ``G(V)`` for (m,) V -- the coefficients are computed once
        here, so evaluating G at several speeds costs only the logarithms.
    """
    A = ((n2 * r + n1) * r + n0) / ((r + s) * r + q)
    C = n2 - A
    h = 0.5 * s
    w2 = q - h * h
    K = (n1 - A * s + r * C - C * h) / c3   # (E - C h) / c3
    A3, C3 = A / c3, 0.5 * C / c3
    w = np.sqrt(np.abs(w2))
    real = ~(w2 > 0)
    any_real = bool(np.any(real))
    pole_free = A == 0  # the numerator shares the root (Delta = 0 with V = r = 0)

    def G(V):
        tail = np.arctan((V + h) / w) / w
        if any_real:  # a real pair of roots: the logarithmic form
            tail = np.where(real, 0.5 / w * np.log(np.abs((V + h - w) / (V + h + w))), tail)
        pole = np.where(pole_free, 0.0, A3 * np.log(np.abs(V - r)))
        return pole + C3 * np.log(np.abs(V * (V + s) + q)) + K * tail

    return G


def log1p_ratio(z):
    """log(1 + z) / z with its limit 1 at z = 0, elementwise [-]."""
    z = np.asarray(z, dtype=float)
    safe = np.where(np.abs(z) < 1e-12, 1.0, z)
    return np.where(np.abs(z) < 1e-12, 1.0 - 0.5 * z, np.log1p(safe) / safe)
