"""Switches located as end points: the spin stopping or restarting, the penetrator
coming to rest or moving again.

Where the motion switches regime inside an interval, the switch is made an
end point of the fixed-step RK4 (:func:`rk4_until`, :func:`switching`) rather
than a kink inside a step, as the reference's events do
(:mod:`.reference`).
"""
from __future__ import annotations

import numpy as np

from .integrate import rk4

ROOT_ITERATIONS = 12  # Illinois steps placing a switch inside its RK4 step
MAX_SWITCHES = 8      # passes a row may take through the regimes of a phase


def rk4_until(rhs, s0, s1, y0, n, switches, observe=None):
    """RK4 in s from s0 to s1 (n equal steps), ended where a switch g(s, y) turns positive.

    The step in which some g of ``switches`` turns positive is redone as one
    RK4 step over the fraction of it where that g reaches 0 (found by the
    Illinois variant of regula falsi, ROOT_ITERATIONS steps; the earliest
    where several do), so the switch is an end point, not a kink inside a
    step.  Every g must be <= 0 at s0.  ``observe(y, fired)``, if given, sees
    the state at every step end.  Returns (s, y, which): which is -1 where no
    switch fired (s = s1, y there), else the index of the one that did (s and
    y at the switch).
    """
    h = (s1 - s0) / n
    y, last, s_last = tuple(y0), [np.array(v, dtype=float) for v in y0], np.array(s0, dtype=float)
    fired = np.zeros(np.shape(s0), bool)
    for i in range(n):
        s = s0 + i * h
        y_new = rk4(rhs, s, s + h, y, 1)
        now = np.zeros(fired.shape, bool)
        for g in switches:
            now |= g(s + h, y_new) > 0
        now &= ~fired
        if now.any():   # keep the state at the start of the step that fired
            idx = np.flatnonzero(now)
            for a, b in zip(last, y):
                a[idx] = b[idx]
            s_last[idx] = s[idx]
            fired |= now
        if observe is not None:
            observe(y_new, fired)
        y = y_new
        if fired.all():
            break
    last = tuple(last)
    which = np.full(fired.shape, -1)
    if not fired.any():
        return s1, y, which
    # every row takes the root search (rhs and switches are the block's), the
    # rows that fired keep its result
    theta = np.full(fired.shape, np.inf)
    for j, g in enumerate(switches):
        th = _switch_fraction(rhs, g, s_last, last, h)
        which[fired & (th < theta)] = j
        theta = np.minimum(theta, th)
    theta = np.where(fired, theta, 1.0)
    y_s = rk4(rhs, s_last, s_last + theta * h, last, 1)
    return (np.where(fired, s_last + theta * h, s1),
            tuple(np.where(fired, a, b) for a, b in zip(y_s, y)), which)


def _switch_fraction(rhs, g, s, y, h):
    """Fraction theta in [0, 1] of an RK4 step of length h from (s, y) where g = 0.

    inf where g stays <= 0 over the step.  The Illinois variant of regula falsi
    on g(theta) = g after one RK4 step of length theta h: bracketed, and
    superlinear where g is smooth.
    """
    def value(th):
        return g(s + th * h, rk4(rhs, s, s + th * h, y, 1))

    lo, hi = np.zeros_like(s), np.ones_like(s)
    g_lo, g_hi = np.minimum(g(s, y), 0.0), value(hi)
    crosses = g_hi > 0
    side = np.zeros(s.shape, np.int8)
    th = hi.copy()
    for _ in range(ROOT_ITERATIONS):
        span = g_hi - g_lo
        th = np.where(span > 0, (lo * g_hi - hi * g_lo) / np.where(span > 0, span, 1.0), hi)
        g_th = value(th)
        left = g_th <= 0
        g_hi = np.where(left & (side < 0), 0.5 * g_hi, g_hi)   # Illinois: the kept end halved
        g_lo = np.where(~left & (side > 0), 0.5 * g_lo, g_lo)
        lo, g_lo = np.where(left, th, lo), np.where(left, g_th, g_lo)
        hi, g_hi = np.where(left, hi, th), np.where(left, g_hi, g_th)
        side = np.where(left, -1, 1).astype(np.int8)
    return np.where(crosses, th, np.inf)


def switching(P, s, y, s_end, n, spec):
    """Rows through the regimes of ``spec`` up to s_end, each switch an end point.

    ``spec.vars``: indices into y of the switch variables (the spin, the
    speed), each free or held at 0; ``spec.rates(P, s, y, held)``: dy/ds in
    the regime ``held`` (a bool per variable); ``spec.release(P, s, y, j)``:
    what releases variable j held at 0 once positive (the net moment at
    omega = 0, the net force at V = 0); ``spec.still(held)``: True where y
    does not change in that regime and every switch test is linear in s
    (then located exactly, without steps).  As the reference's events: a free
    variable that reaches 0 is held there where release <= 0; a held one is
    released the instant release turns positive (:func:`rk4_until`; a pass
    takes n steps (a power of 2, per row) over the whole of [s, s_end], fewer,
    by powers of 2, over what is left of it after a switch).  Returns (s, y,
    done); done is False where a row took more than MAX_SWITCHES passes (the
    caller's fallback).  Each row's path depends on that row alone.
    """
    s, y = np.array(s, dtype=float), [np.array(v, dtype=float) for v in y]
    held = np.array([(y[v] <= 0) & (spec.release(P, s, tuple(y), j) <= 0)
                     for j, v in enumerate(spec.vars)])
    active, done = np.ones(s.shape, bool), np.zeros(s.shape, bool)
    weights = (1 << np.arange(len(spec.vars)))[:, None]
    span = s_end - s
    for _ in range(MAX_SWITCHES):
        if not active.any():
            break
        left = np.where(span != 0, (s_end - s) / np.where(span != 0, span, 1.0), 1.0)
        # (a NaN row, whose integration already failed, takes one step)
        steps = np.minimum(2 ** np.ceil(np.log2(np.clip(np.nan_to_num(n * left, nan=1.0), 1.0, None))),
                           n).astype(int)
        code = (held * weights).sum(axis=0) + (1 << len(spec.vars)) * steps
        for c in np.unique(code[active]):
            sub = np.flatnonzero(active & (code == c))
            regime = tuple(bool(c >> j & 1) for j in range(len(spec.vars)))
            which = _switching_pass(P.take(sub), s, y, sub, s_end[sub],
                                    int(c >> len(spec.vars)), spec, regime)
            done[sub[which < 0]] = True
            active[sub[which < 0]] = False
            for j, v in enumerate(spec.vars):
                rows = sub[which == j]
                if regime[j]:
                    held[j, rows] = False          # released
                elif rows.size:                    # reached 0: held if nothing releases it
                    y[v][rows] = 0.0
                    held[j, rows] = spec.release(P.take(rows), s[rows],
                                                 tuple(u[rows] for u in y), j) <= 0
    return s, tuple(y), done


def _switching_pass(Ps, s, y, sub, s_end, n, spec, regime):
    """One pass of :func:`switching` on rows ``sub`` in ``regime``: s, y updated in place."""
    def rhs(s_, y_):
        return spec.rates(Ps, s_, y_, regime)

    def stop(v):        # a free variable reaching 0
        return lambda s_, y_: -y_[v]

    def release(j):     # a held variable released
        return lambda s_, y_: spec.release(Ps, s_, y_, j)

    switches = [release(j) if regime[j] else stop(v) for j, v in enumerate(spec.vars)]
    y0 = tuple(v[sub] for v in y)
    if spec.still(regime):
        s[sub], which = _still_pass(switches, s[sub], s_end, y0)
        return which
    s1, y1, which = rk4_until(rhs, s[sub], s_end, y0, n, switches)
    s[sub] = s1
    for v, v1 in zip(y, y1):
        v[sub] = v1
    return which


def _still_pass(switches, s0, s1, y):
    """A regime in which nothing moves (y constant) and every switch is linear in s.

    Returns (s at the first switch or s1, which), see :func:`rk4_until`.
    """
    which, frac = np.full(s0.shape, -1), np.full(s0.shape, np.inf)
    for j, g in enumerate(switches):
        g0, g1 = np.minimum(g(s0, y), 0.0), g(s1, y)
        th = np.where(g1 > 0, g0 / np.where(g1 > 0, g0 - g1, 1.0), np.inf)
        which[th < frac] = j
        frac = np.minimum(frac, th)
    return np.where(which >= 0, s0 + np.where(which >= 0, frac, 0.0) * (s1 - s0), s1), which
