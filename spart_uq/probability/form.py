"""FORM: the first-order reliability method in the standard normal space of the inputs.

The inputs are independent, so the map to standard normal u is one
dimension at a time: x_j = F_j^-1(Phi(u_j)) with the input's
:meth:`~.distributions.Distribution.ppf`.  The design point u* is the point
of the failure domain g(u) <= 0 nearest the origin; beta = |u*| with the
sign of g(0), P_f ~ Phi(-beta), and alpha = -grad g / |grad g| at u* gives the
importance factors alpha_j^2 (they sum to 1).

The search is the improved HL-RF iteration of Zhang and Der Kiureghian [1]:
HL-RF's step [2] with a backtracking line search on the merit function
0.5 |u|^2 + c |g(u)|, which keeps it from cycling where g is not linear.
Gradients are central finite differences, all 2d + 1 points in one call of
the vectorised limit-state function.

References
----------
[1] Zhang, Y., Der Kiureghian, A. (1995), Two improved algorithms for
    reliability analysis, in Reliability and Optimization of Structural
    Systems, Springer, 297-304.
[2] Rackwitz, R., Fiessler, B. (1978), Computers & Structures 9, 489-494.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats


@dataclass(frozen=True)
class FormResult:
    """What :func:`form` found.

    beta [-], p_f = Phi(-beta) [-]; u_star (d,) [-] and x_star (d,) in the
    inputs' units; alpha (d,) unit vector (importance factors alpha^2);
    converged, iterations, evaluations (limit-state values computed) and a
    one-line ``message``.
    """

    names: tuple
    beta: float
    p_f: float
    u_star: np.ndarray
    x_star: np.ndarray
    alpha: np.ndarray
    g_star: float
    converged: bool
    iterations: int
    evaluations: int
    message: str

    def design_point(self):
        """Tidy table: parameter, x_star (physical units), u_star, alpha, importance."""
        return pd.DataFrame({"parameter": list(self.names), "x_star": self.x_star,
                             "u_star": self.u_star, "alpha": self.alpha,
                             "importance": self.alpha**2})


def to_physical(u, dists):
    """(n, d) standard normal points -> (n, d) input values, column j through dists[j]."""
    u = np.atleast_2d(np.asarray(u, float))
    p = stats.norm.cdf(u)
    return np.column_stack([d.ppf(p[:, j]) for j, d in enumerate(dists)])


def _value_and_gradient(g_u, u, h):
    """g(u) and its central-difference gradient from one call at 2d + 1 points."""
    d = u.size
    pts = np.repeat(u[None, :], 2 * d + 1, axis=0)
    pts[1:d + 1] += h * np.eye(d)
    pts[d + 1:] -= h * np.eye(d)
    g = np.asarray(g_u(pts), float)
    return g[0], (g[1:d + 1] - g[d + 1:]) / (2 * h)


def form(g, dists, *, names=None, u0=None, tol=1e-6, max_iter=100, h=1e-3, method="hlrf"):
    """FORM by improved HL-RF (or SLSQP) on a vectorised limit-state function.

    Parameters
    ----------
    g : callable -- ``g(X) -> (n,)`` for (n, d) input values in physical units;
        failure where g <= 0.  Called with many rows at once.
    dists : sequence of :class:`~.distributions.Distribution`, length d.
    names : sequence of str, optional -- the inputs' names, for the table.
    u0 : (d,) array_like, optional -- start point in standard normal space (origin).
    tol : float -- convergence on the step |u_k+1 - u_k| and on |g(u*)| / |g(0)|.
    max_iter : int -- iterations before giving up (the result then says so).
    h : float -- finite-difference step in standard normal units.
    method : {'hlrf', 'slsqp'} -- improved HL-RF, or scipy's SLSQP minimising |u|^2 / 2
        subject to g(u) = 0 (the same gradients).  HL-RF zigzags, converging linearly,
        where two inputs' transforms are curved alike (uniform inputs); SLSQP's
        quasi-Newton steps do not.

    Returns
    -------
    FormResult
    """
    d = len(dists)
    names = tuple(names) if names is not None else tuple(f"x{j}" for j in range(d))
    if method not in ("hlrf", "slsqp"):
        raise ValueError(f"method: must be 'hlrf' or 'slsqp'; got {method!r}")
    g_u = lambda U: g(to_physical(U, dists))  # noqa: E731
    u = np.zeros(d) if u0 is None else np.asarray(u0, float).copy()
    search = _slsqp if method == "slsqp" else _hlrf
    u, gv, grad, g0_sign, converged, it, evals, message = search(g_u, u, tol, max_iter, h)
    if u0 is not None:   # beta's sign is g's at the origin, not at the start
        g0_sign = np.sign(g_u(np.zeros((1, d)))[0])
        evals += 1
    return _finish(names, dists, u, gv, grad, g0_sign, converged, it, evals, message)


def _hlrf(g_u, u, tol, max_iter, h):
    """Improved HL-RF from ``u``: (u, g, grad, sign of g at the start, converged,
    iterations, evaluations, message)."""
    gv, grad = _value_and_gradient(g_u, u, h)
    evals, scale, g0_sign = 2 * u.size + 1, max(abs(gv), 1e-300), np.sign(gv)
    converged, message, it = False, "", 0
    for it in range(1, max_iter + 1):
        if not (np.isfinite(gv) and np.all(np.isfinite(grad))):
            message = "the model gave no value (NaN) at an iterate: no design point"
            break
        norm2 = grad @ grad
        if norm2 == 0:
            message = "zero gradient: the limit state does not depend on the inputs here"
            break
        step = (grad @ u - gv) / norm2 * grad - u
        c = 2.0 * np.linalg.norm(u) / np.sqrt(norm2) + 10.0
        lam, n_tries = _backtrack(g_u, u, step, 0.5 * u @ u + c * abs(gv), c)
        evals += n_tries
        u_new = u + lam * step
        gv, grad = _value_and_gradient(g_u, u_new, h)
        evals += 2 * u.size + 1
        moved = np.linalg.norm(u_new - u)
        u = u_new
        if moved < tol * max(1.0, np.linalg.norm(u)) and abs(gv) < max(tol * scale, 1e-12):
            converged, message = True, f"converged in {it} iterations"
            break
    else:
        message = f"did not converge in {max_iter} iterations (|g| = {abs(gv):.3g})"
    return u, gv, grad, g0_sign, converged, it, evals, message


def _backtrack(g_u, u, step, merit, c, tries=10):
    """The step length (halved until the merit 0.5|u|^2 + c|g| falls) and the
    limit-state values it cost."""
    lam = 1.0
    for k in range(1, tries + 1):
        trial = u + lam * step
        g_trial = float(g_u(trial[None, :])[0])
        if np.isfinite(g_trial) and 0.5 * trial @ trial + c * abs(g_trial) < merit:
            return lam, k
        lam /= 2
    return lam, tries


def _finish(names, dists, u, gv, grad, g0_sign, converged, it, evals, message):
    """The FormResult at the last iterate: beta signed by g(0), alpha from the gradient."""
    norm = np.linalg.norm(grad)
    alpha = (-grad / norm if norm > 0 and np.all(np.isfinite(grad))
             else np.full(len(dists), np.nan))
    beta = float(np.linalg.norm(u) * (g0_sign if g0_sign != 0 else 1.0))
    return FormResult(names, beta, float(stats.norm.cdf(-beta)), u,
                      to_physical(u, dists)[0], alpha, float(gv), converged, it, evals, message)


def _slsqp(g_u, u0, tol, max_iter, h):
    """min |u|^2 / 2 subject to g(u) = 0 by SLSQP; value and gradient from one batched call."""
    from scipy.optimize import minimize
    cache, count = {}, [0]

    def vg(u):
        key = u.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = _value_and_gradient(g_u, np.asarray(u, float), h)
            count[0] += 2 * u.size + 1
        return cache[key]
    g0, grad0 = vg(u0)
    scale = max(abs(g0), 1e-300)
    # the constraint scaled to order one, so that SLSQP's tolerance is relative
    res = minimize(lambda u: 0.5 * u @ u, u0, jac=lambda u: u, method="SLSQP",
                   constraints={"type": "eq", "fun": lambda u: vg(u)[0] / scale,
                                "jac": lambda u: vg(u)[1] / scale},
                   options={"maxiter": max_iter, "ftol": tol**2})
    u = np.asarray(res.x, float)
    gv, grad = vg(u)
    finite = np.isfinite(gv) and np.all(np.isfinite(grad))
    converged = bool(res.success) and finite and abs(gv) < max(np.sqrt(tol) * scale, 1e-12)
    if not finite:
        message = "the model gave no value (NaN) at an iterate: no design point"
    elif converged:
        message = f"converged in {res.nit} iterations (SLSQP)"
    else:
        message = f"did not converge (SLSQP: {res.message}; |g| = {abs(gv):.3g})"
    return u, gv, grad, np.sign(g0), converged, int(res.nit), count[0], message
