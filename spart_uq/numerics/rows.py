"""Rows, state and the drag law in the solver's terms, shared by every phase.

The phases (:mod:`.coast`, :mod:`.spin_down`, :mod:`.burn`, :mod:`.thrust`)
take a :class:`Rows` of parameters (one entry per trajectory) and a
:class:`State` where they start, and return where they end.  Here also: the
status messages of rows without a depth (NO_STOP, NEG_THRUST, NON_FINITE), the drag and
spin rules of each law, and the spin rate of Eqs. (2)-(4).  Step counts are
functions of each row alone (never of the other rows of a block):
:func:`step_groups` groups the rows that share one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import model

NO_STOP = "no stop: the soil drag at low speed does not exceed the weight M g sin(theta)"
NEG_THRUST = "negative thrust: holding V_opt would need R < 0 (drag below the weight)"
NON_FINITE = ("non-finite: a depth, time or speed overflows float64 (inputs too extreme "
              "to compute)")


def where_rows(mask):
    """Index of the True rows: a slice (views, no copies) when all are True."""
    return slice(None) if mask.all() else np.flatnonzero(mask)


def step_groups(steps):
    """(rows, n) for each distinct per-row step count n, rows as :func:`where_rows`.

    Step counts are functions of a row alone, so grouping rows by them keeps
    every result independent of the other rows of the block.
    """
    for n in np.unique(steps):
        yield where_rows(steps == n), int(n)


class Rows(dict):
    """Per-trajectory parameters: name -> (m,) float array, with attribute access.

    ``mu``, the friction arm of Eq. (3), is derived from mu0, D and beta_deg on
    first use (the fixed-spin closed forms never need it).
    """

    __getattr__ = dict.__getitem__

    def __missing__(self, key):
        if key != "mu":
            raise KeyError(key)
        mu = self["mu"] = model.friction_arm(self["mu0"], self["D"], np.deg2rad(self["beta_deg"]))
        return mu

    def take(self, idx):
        return Rows({k: v[idx] for k, v in self.items()})


@dataclass
class State:
    """Kinematic state of m trajectories: speed [m/s], time [s], depth [m], spin [rad/s]."""

    V: np.ndarray
    t: np.ndarray
    x: np.ndarray
    omega: np.ndarray

    def take(self, idx):
        return State(self.V[idx], self.t[idx], self.x[idx], self.omega[idx])

    def copy(self):
        return State(self.V.copy(), self.t.copy(), self.x.copy(), self.omega.copy())

    def put(self, idx, other):
        for f in ("V", "t", "x", "omega"):
            getattr(self, f)[idx] = getattr(other, f)


@dataclass(frozen=True)
class Law:
    """The model options of one call: the spin law and whether gravity acts."""

    spin: str       # none | constant | routh | dynamic
    gravity: bool


def inertia(P, M):
    """I [kg m^2]: the given one, else a mu M with the current mass (MODEL.md)."""
    return np.where(np.isnan(P.I), model.default_inertia(P.a, P.mu, M), P.I)


def spin_of(law, P, V, M, omega_state):
    """Spin rate seen by the drag law [rad/s] for the law's rule (MODEL.md)."""
    if law.spin == "constant":
        return P.omega0
    if law.spin == "routh":
        return model.routh_omega(V, M, inertia(P, M), P.mu)   # Eq. (5)
    return omega_state  # dynamic (or unused for none)


def drag(law, P, V, omega, x):
    """Soil drag [N]: F_V (2 - e^(-alpha x)) for spin 'none', else Eq. (8)/(9)."""
    if law.spin == "none":
        return model.poncelet_drag(V, P.F0, P.B) * model.attenuation(x, P.alpha)
    return model.spin_drag(V, omega, x, P.F0, P.B, P.a, P.b, P.Delta,
                           P.alpha, P.b1, P.omega1)


def rational_coefficients(law, P, M, omega):
    """(p, c) with F = F_V (V + Delta)/(p V + c) when alpha = 0 and omega is fixed.

    constant spin or dynamic spin frozen at ``omega``: p = 1 + b,
    c = Delta + b a omega + b1 omega1; Routh (5): omega = mu M V / I, so
    p = 1 + b + b a mu M / I and c = Delta + b1 omega1.
    """
    if law.spin == "routh":
        p = 1.0 + P.b + P.b * P.a * P.mu * M / inertia(P, M)
        return p, P.Delta + P.b1 * P.omega1
    return 1.0 + P.b, P.Delta + P.b * P.a * omega + P.b1 * P.omega1  # constant, dynamic


def spin_rate(law, P, I, F, R, omega):
    """d omega/dt of Eq. (2)-(4) for dynamic spin, held at 0 once the spin has stopped."""
    if law.spin != "dynamic":
        return np.zeros_like(F)
    acc = model.spin_acceleration(I, F, R, P.mu, P.k_rot, P.D)
    return np.where((omega <= 0) & (acc < 0), 0.0, acc)


def motor_arm(P):
    """kappa = k_rot D / (2 (1 - k_rot)) [m]: the motor's moment is kappa (F - M g s) in a
    matched burn, Eqs. (1), (4)."""
    return P.k_rot * P.D / (2.0 * (1.0 - P.k_rot))


def spin_after(law, P, V, M, w):
    """Spin at the end of a segment for the law's rule [rad/s]."""
    if law.spin == "dynamic":
        return np.maximum(w, 0.0)
    if law.spin == "none":
        return np.zeros_like(V)
    return spin_of(law, P, V, M, w) * np.ones_like(V)
