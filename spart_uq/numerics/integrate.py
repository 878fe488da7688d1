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


def legendre_gauss(s):
    """Gauss-Legendre nodes and weights on [-1, 1], the same bits on every machine.

    numpy's ``leggauss`` starts from the eigenvalues of a companion matrix, whose
    last bits depend on the LAPACK build and the processor; the solver's
    numbers, and the generated kernels' constants, would then differ between
    machines and between the workers of a cluster.  Newton's iteration on the
    three-term recurrence uses elementwise arithmetic only, so its fixed point
    is the same everywhere; it is run from the classical cosine guesses until no
    node moves, or for 100 steps: for some node counts (6, 8, 9, 10, 12) the last
    bits cycle between neighbouring floats and never settle, and the fixed count
    then decides which of them is returned, the same on every machine.
    """
    k = np.arange(1, s + 1)
    x = np.cos(np.pi * (k - 0.25) / (s + 0.5))[::-1].copy()
    for _ in range(100):
        p0, p1 = np.ones_like(x), x.copy()
        for n in range(2, s + 1):
            p0, p1 = p1, ((2 * n - 1) * x * p1 - (n - 1) * p0) / n
        dp = s * (x * p1 - p0) / (x * x - 1.0)      # P_s' from P_s and P_{s-1}
        new = x - p1 / dp
        if np.array_equal(new, x):
            break
        x = new
    p0, p1 = np.ones_like(x), x.copy()
    for n in range(2, s + 1):
        p0, p1 = p1, ((2 * n - 1) * x * p1 - (n - 1) * p0) / n
    dp = s * (x * p1 - p0) / (x * x - 1.0)
    return x, 2.0 / ((1.0 - x * x) * dp * dp)


def gauss_collocation(s):
    """Gauss-Legendre collocation on [0, 1] with ``s`` nodes: (c, A, b).

    c : (s,) nodes; b : (s,) quadrature weights (exact to degree 2s - 1);
    A : (s, s) integration matrix, A[j, k] = integral from 0 to c[j] of the
    k-th Lagrange basis polynomial -- the Butcher tableau of the s-stage Gauss
    method, so that y(c_j) = y0 + h sum_k A[j, k] f_k.
    """
    x, w = legendre_gauss(s)
    c, b = 0.5 * (x + 1.0), 0.5 * w
    A = np.empty((s, s))
    for k in range(s):
        basis = np.polynomial.Polynomial.fromroots(np.delete(c, k))
        prim = (basis / basis(c[k])).integ()
        A[:, k] = prim(c) - prim(0.0)
    return c, A, b


def radau_collocation(s):
    """Radau IIA collocation on [0, 1] with ``s`` nodes, the last at 1: (c, A, b).

    c : (s,) nodes, the roots of P_s(2c - 1) - P_(s-1)(2c - 1) (P Legendre's
    polynomials); A : (s, s) integration matrix as in :func:`gauss_collocation`
    (the Butcher tableau of the s-stage Radau IIA method, order 2s - 1,
    L-stable); b = A[-1] (stiffly accurate: the end value is the last stage's).
    """
    coef = np.zeros(s + 1)
    coef[s], coef[s - 1] = 1.0, -1.0
    c = 0.5 * (np.sort(np.polynomial.legendre.legroots(coef).real) + 1.0)
    c[-1] = 1.0   # exactly (the root finder leaves it an ulp off)
    A = np.empty((s, s))
    for k in range(s):
        basis = np.polynomial.Polynomial.fromroots(np.delete(c, k))
        prim = (basis / basis(c[k])).integ()
        A[:, k] = prim(c) - prim(0.0)
    return c, A, A[-1].copy()


def collocate(rhs, y0, h, table, iterations, guess=None):
    """Fixed-point (Picard) iteration of Gauss collocation over one step of length h.

    Solves y(c_j) = y0 + h sum_k A[j, k] f(c_j, y(c_j)) for the stage values by
    ``iterations`` fixed-point sweeps from ``guess`` (default: y0 at every
    node), which converges where h times the Lipschitz constant of f is small.

    Parameters
    ----------
    rhs : callable ``rhs(Y) -> (s, m) ndarray`` -- f at the stage values Y (s, m)
        (the nodes are the caller's: ``table[0]``).
    y0 : (m,) ndarray -- start value.  h : (m,) ndarray -- step length.
    table : (c, A, b) from :func:`gauss_collocation`.
    iterations : int -- fixed-point sweeps.
    guess : (s, m) ndarray, optional -- starting stage values.

    Returns
    -------
    Y : (s, m) ndarray -- the stage values after the last sweep.
    F : (s, m) ndarray -- f at Y (for the end-point quadrature with b).

    The sums over k run in a fixed order, elementwise, so each row's result
    depends on that row alone.
    """
    _, A, _ = table
    s = A.shape[0]
    Y = np.broadcast_to(y0, (s,) + np.shape(y0)) if guess is None else guess
    F = rhs(Y)
    term = np.empty(F.shape)
    for _ in range(iterations):
        Y = np.multiply(A[:, :1], F[0])
        for k in range(1, s):
            np.multiply(A[:, k:k + 1], F[k], out=term)
            Y += term
        Y *= h
        Y += y0
        F = rhs(Y)
    return Y, F


def cubic_factor(a2, a1, a0, r0, iterations=3):
    """Factor the monic cubic V^3 + a2 V^2 + a1 V + a0 = (V - r)(V^2 + s V + q), row by row.

    A real root r by Newton's method from ``r0`` (for the SPART drag cubic the
    root is near -Delta, exact without gravity, and three steps reach it to
    rounding); rows whose last step is not yet at rounding level -- none of
    the benchmark's, about 0.5 % of a sweep well beyond the paper
    (docs/model.md) -- take the trigonometric/Cardano root instead
    (:func:`_cubic_root_closed`).  Each
    row's root depends on that row alone.  The quadratic factor follows by
    synthetic division.

    Parameters
    ----------
    a2, a1, a0 : ndarray -- real coefficients, broadcasting against r0.
    r0 : ndarray -- start values, of the result's shape.
    iterations : int -- Newton steps before the convergence test.

    Returns
    -------
    r, s, q : ndarray, of r0's shape
    """
    # Horner's scheme in place (two work arrays; the arithmetic is that of
    # f / f' written out, so the numbers are the same)
    r = np.array(r0, dtype=float)
    two_a2 = 2.0 * a2
    step, df = np.empty_like(r), np.empty_like(r)
    for _ in range(iterations):
        # no guard for f' = 0: the step is then inf or NaN and the row is "slow"
        np.add(r, a2, out=step)
        step *= r
        step += a1
        step *= r
        step += a0
        np.multiply(r, 3.0, out=df)
        df += two_a2
        df *= r
        df += a1
        step /= df
        r -= step
    slow = ~(np.abs(step) <= 1e-10 * (np.abs(r) + np.abs(a2)))  # NaN counts as slow
    if np.any(slow):  # quadratic convergence has not set in: take the closed form
        r = r.copy()
        r[slow] = _cubic_root_closed(*(np.broadcast_to(v, r.shape)[slow] for v in (a2, a1, a0)))
    s = a2 + r
    q = a1 + r * s
    return r, s, q


def _cubic_root_closed(a2, a1, a0, polish=2):
    """A real root of V^3 + a2 V^2 + a1 V + a0 by Cardano / Viete, then Newton-polished.

    With V = t - a2/3 the cubic is t^3 + P t + Q; one real root (disc > 0) is
    u - P/(3u), u = cbrt(-Q/2 - sign(Q) sqrt(disc)) (no cancellation); three
    (disc <= 0) the largest, 2 sqrt(-P/3) cos(acos(3Q/(2P) sqrt(-3/P))/3).
    ``polish`` Newton steps follow, each kept only where it lowers |f|.
    """
    t0 = a2 / 3.0
    P = a1 - a2 * t0
    Q = (2.0 * t0 * t0 - a1) * t0 + a0
    disc = 0.25 * Q * Q + (P / 3.0) ** 3
    one = disc > 0
    u = np.cbrt(-0.5 * Q - np.where(Q >= 0, 1.0, -1.0) * np.sqrt(np.where(one, disc, 0.0)))
    t_one = u - P / (3.0 * np.where(u != 0, u, 1.0))
    m = 2.0 * np.sqrt(np.maximum(-P / 3.0, 0.0))
    cos3 = np.clip(4.0 * Q / np.where(m != 0, m ** 3, 1.0), -1.0, 1.0)  # -cos(3 theta)
    t_three = m * np.cos(np.arccos(-cos3) / 3.0)
    r = np.where(one, t_one, t_three) - t0
    f = ((r + a2) * r + a1) * r + a0
    for _ in range(polish):
        # a step is kept only where it lowers |f|: at a double root f' vanishes with f,
        # and Newton's quotient of two rounding errors can throw a good root far off
        df = (3.0 * r + 2.0 * a2) * r + a1
        new = r - f / np.where(df != 0, df, 1.0)
        f_new = ((new + a2) * new + a1) * new + a0
        better = np.abs(f_new) < np.abs(f)
        r, f = np.where(better, new, r), np.where(better, f_new, f)
    return r


class RationalAntiderivative:
    """An antiderivative G of (n2 V^2 + n1 V + n0) / (c3 (V - r)(V^2 + s V + q)), row by row.

    Partial fractions: A/(V - r) + (C V + E)/(V^2 + s V + q), with
    A = N(r)/(r^2 + s r + q), C = n2 - A, E = n1 - A s + r C; the quadratic
    part gives (C/2) ln(V^2 + sV + q) and an arctangent (complex roots) or a
    logarithm (real roots).  Valid on any interval free of roots.  The
    coefficients are computed once, so each evaluation costs three logarithms
    or arctangents.  Arrays of any shape (e.g. (2, m): two masses) broadcast.
    """

    def __init__(self, n2, n1, n0, c3, r, s, q):
        shape = np.broadcast_shapes(np.shape(n2), np.shape(n1), np.shape(r))
        if np.shape(r) != shape:  # the work arrays below take r's shape
            r, s, q = (np.broadcast_to(v, shape) for v in (r, s, q))
        # written in place; the arithmetic (and its order) is that of
        # A = N(r) / (r^2 + s r + q), K = (n1 - A s + C (r - h)) / (c3 w)
        A = n2 * r
        A += n1
        A *= r
        if not (np.isscalar(n0) and n0 == 0):
            A += n0
        work = r + s
        work *= r
        work += q
        A /= work
        C = n2 - A
        self.h = h = 0.5 * s
        w2 = h * h
        np.subtract(q, w2, out=w2)
        self.w = w = np.abs(w2)
        np.sqrt(w, out=w)
        inv_c3 = 1.0 / c3
        self.inv_w = np.divide(1.0, w)
        K = np.multiply(A, s, out=work)
        np.subtract(n1, K, out=K)
        t = r - h
        t *= C
        K += t
        np.multiply(self.inv_w, inv_c3, out=t)
        K *= t
        self.K = K                                 # (E - C h) / (c3 w)
        self.A3, self.C3 = A * inv_c3, (0.5 * inv_c3) * C
        self.r, self.s, self.q = r, s, q
        self.real = ~(w2 > 0)
        self.any_real = bool(np.any(self.real))
        self.pole_free = A == 0  # the numerator shares the root (Delta = 0 with V = r = 0)
        self.any_pole_free = bool(np.any(self.pole_free))

    def part(self, i):
        """The antiderivative of the rows ``[i]`` of every coefficient array."""
        out = object.__new__(type(self))
        for k, v in vars(self).items():
            out.__dict__[k] = v[i] if isinstance(v, np.ndarray) else v
        out.any_real = bool(np.any(out.real))
        out.any_pole_free = bool(np.any(out.pole_free))
        return out

    def put(self, idx, other):
        """Set the rows ``idx`` of every array to ``other``'s (an antiderivative of those
        rows alone), in place."""
        for k, v in vars(other).items():
            if isinstance(v, np.ndarray):
                getattr(self, k)[idx] = v
        self.any_real = bool(np.any(self.real))
        self.any_pole_free = bool(np.any(self.pole_free))

    def __call__(self, V):
        # pole + C3 ln|V^2 + sV + q| + tail, evaluated in place in three arrays
        u = V + self.h
        if self.any_real:  # a real pair of roots: the logarithmic form
            log_tail = 0.5 * self.K * np.log(np.abs((u - self.w) / (u + self.w)))
        tail = np.multiply(u, self.inv_w, out=u)
        np.arctan(tail, out=tail)
        tail *= self.K
        if self.any_real:
            tail = np.where(self.real, log_tail, tail)
        pole = V - self.r
        np.abs(pole, out=pole)
        np.log(pole, out=pole)
        pole *= self.A3
        if self.any_pole_free:
            pole = np.where(self.pole_free, 0.0, pole)
        quad = V + self.s
        quad *= V
        quad += self.q
        np.abs(quad, out=quad)
        np.log(quad, out=quad)
        quad *= self.C3
        pole += quad
        pole += tail
        return pole

    def between(self, V_hi, V_lo):
        """G(V_hi) - G(V_lo), free of the cancellation of a difference of two values.

        Each logarithm of the difference is ``log1p`` of a ratio's excess
        over 1 (V_hi - V_lo factored out), and the arctangents' difference is
        ``arctan2(x_hi - x_lo, 1 + x_hi x_lo)``, x = (V + s/2)/w, which is
        exact on every branch.  Where the drag's dynamic term is tiny (B V^2
        << F0) the quadratic's roots are far out and G itself is huge, so
        G(V_hi) - G(V_lo) would lose every digit (B = 1e-10 N s^2/m^2: 1e-5
        relative); this keeps the depth to rounding.  Same interval rule as
        G: no root of the cubic in [V_lo, V_hi]; where there is one (a row the
        soil cannot stop, flagged by ``ok``), the logarithms are of absolute
        values, as in G, so the result is finite (and meaningless).
        """
        d = V_hi - V_lo
        pole = V_lo - self.r
        np.divide(d, pole, out=pole)
        np.log1p(_abs_excess(pole), out=pole)
        pole *= self.A3
        if self.any_pole_free:
            pole = np.where(self.pole_free, 0.0, pole)
        quad = V_lo + self.s                       # Q(V_lo) = V_lo^2 + s V_lo + q
        quad *= V_lo
        quad += self.q
        step = (V_hi + V_lo) + self.s
        step *= d                                  # Q(V_hi) - Q(V_lo)
        np.divide(step, quad, out=quad)
        np.log1p(_abs_excess(quad), out=quad)
        quad *= self.C3
        x_lo = V_lo + self.h
        x_lo *= self.inv_w
        x_hi = V_hi + self.h
        x_hi *= self.inv_w
        step = np.multiply(d, self.inv_w, out=step)
        x_hi *= x_lo
        x_hi += 1.0
        tail = np.arctan2(step, x_hi, out=step)
        tail *= self.K
        if self.any_real:  # real roots: the logarithmic form, as in __call__
            u_hi, u_lo = V_hi + self.h, V_lo + self.h
            log_tail = 0.5 * self.K * np.log(np.abs((u_hi - self.w) * (u_lo + self.w)
                                                    / ((u_hi + self.w) * (u_lo - self.w))))
            tail = np.where(self.real, log_tail, tail)
        pole += quad
        pole += tail
        return pole


def _abs_excess(z):
    """z', with 1 + z' = |1 + z|: log1p(z') is log|1 + z|, finite where the ratio
    1 + z is negative (an interval holding a root).  ``z`` itself when no row is."""
    neg = z < -1.0
    if neg.any():
        z = np.where(neg, -2.0 - z, z)
    return z


def rational_antiderivative(n2, n1, n0, c3, r, s, q):
    """G(V), an antiderivative of N(V) / (c3 (V - r)(V^2 + s V + q)): see
    :class:`RationalAntiderivative`; r, s, q from :func:`cubic_factor`."""
    return RationalAntiderivative(n2, n1, n0, c3, r, s, q)


def log1p_ratio(z):
    """log(1 + z) / z with its limit 1 at z = 0, elementwise [-]."""
    z = np.asarray(z, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.log1p(z) / z  # log1p keeps tiny z accurate; only z = 0 is 0/0
    return np.where(z == 0, 1.0, out)
