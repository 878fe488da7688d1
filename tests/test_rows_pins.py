"""The row helpers of spart_uq.numerics.rows against their definitions (docs/mutation.md,
target ``numerics``): the spin at a segment's end for each spin law, Eq. (2)-(4)'s spin
rate held at 0 once the spin has stopped, and Rows' derived friction arm.
"""
from __future__ import annotations

import numpy as np
import pytest

from spart_uq import model
from spart_uq.numerics.rows import Law, Rows, spin_after, spin_of, spin_rate

N = 4


def rows():
    P = Rows({k: np.full(N, float(v)) for k, v in model.NOMINAL.items()})
    P.update(I=np.full(N, np.nan), omega0=np.array([100.0, 200.0, 300.0, 400.0]))
    return P


V = np.array([50.0, 80.0, 120.0, 200.0])
M = np.full(N, 500.0)
W = np.array([-3.0, 0.0, 12.0, 40.0])


def test_spin_after_a_segment_for_each_law():
    P = rows()
    np.testing.assert_array_equal(spin_after(Law("dynamic", True), P, V, M, W),
                                  [0.0, 0.0, 12.0, 40.0])
    none = spin_after(Law("none", True), P, V, M, W)
    np.testing.assert_array_equal(none, np.zeros(N))
    np.testing.assert_array_equal(spin_after(Law("constant", True), P, V, M, W), P.omega0)
    routh = spin_after(Law("routh", True), P, V, M, W)
    np.testing.assert_array_equal(routh, spin_of(Law("routh", True), P, V, M, W))
    np.testing.assert_array_equal(routh, model.routh_omega(V, M, model.default_inertia(
        P.a, P.mu, M), P.mu))
    # a scalar spin is spread over the rows
    Q = Rows(P, omega0=np.float64(7.0))
    out = spin_after(Law("constant", False), Q, V, M, W)
    assert out.shape == (N,) and np.all(out == 7.0)


def test_spin_rate_is_held_at_zero_once_the_spin_has_stopped():
    P = rows()
    I = np.full(N, 2.0)
    R = np.full(N, 1e4)
    omega = np.array([0.0, 0.0, 0.5, -0.1])
    F = np.array([1e6, 1.0, 1e6, 1.0])          # braking wins in rows 0 and 2 only
    acc = model.spin_acceleration(I, F, R, P.mu, P.k_rot, P.D)
    assert acc[0] < 0 and acc[1] > 0 and acc[2] < 0 and acc[3] > 0
    rate = spin_rate(Law("dynamic", True), P, I, F, R, omega)
    np.testing.assert_array_equal(rate, [0.0, acc[1], acc[2], acc[3]])
    for spin in ("none", "constant", "routh"):
        out = spin_rate(Law(spin, True), P, I, F, R, omega)
        np.testing.assert_array_equal(out, np.zeros(N))
        assert out.shape == F.shape


def test_a_small_spin_up_from_rest_is_not_held():
    P = rows()
    I = np.full(N, 2.0)
    F = np.full(N, 10.0)
    # the motor's moment a little above the braking one: 0 < acc < 1 rad/s^2 at omega = 0
    R = (np.array([0.5, 0.01, 0.9, 0.2]) * I + model.braking_moment(F, P.mu)) / (P.k_rot * P.D / 2)
    acc = model.spin_acceleration(I, F, R, P.mu, P.k_rot, P.D)
    assert np.all((acc > 0) & (acc < 1))
    np.testing.assert_array_equal(spin_rate(Law("dynamic", True), P, I, F, R, np.zeros(N)), acc)


def test_rows_derive_the_friction_arm_once_and_name_a_missing_key():
    P = rows()
    assert "mu" not in P
    mu = P.mu
    np.testing.assert_array_equal(mu, model.friction_arm(P.mu0, P.D, np.deg2rad(P.beta_deg)))
    assert P["mu"] is mu and sorted(k for k in P if k.lower() == "mu") == ["mu"]
    with pytest.raises(KeyError) as info:
        P["nope"]
    assert info.value.args == ("nope",)
