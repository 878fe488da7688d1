"""Tier 1: the physics functions of spart_uq.model against hand-computed values."""
import math

import numpy as np
import pytest

from spart_uq import model


def test_friction_arm_matches_paper_rounding():
    # Eq. (3): mu = (pi/4) mu0 D / (2 cos beta); the paper writes 0.39 mu0 D / cos beta.
    mu = model.friction_arm(0.2, 0.1524, math.radians(36))
    assert mu == pytest.approx(math.pi / 8 * 0.2 * 0.1524 / math.cos(math.radians(36)), rel=1e-15)
    # pi/8 = 0.3927 against the paper's 0.39: 0.7 % apart.
    assert mu == pytest.approx(0.39 * 0.2 * 0.1524 / math.cos(math.radians(36)), rel=8e-3)


def test_spin_factor_is_not_one_without_spin():
    # MODEL.md "Known faults": (V + Delta)/(V + bV + Delta) is 0.985 at 50 m/s, 0.92 at 485 m/s.
    f = model.spin_factor(np.array([50.0, 485.0]), 0.0, 0.23, 0.2, 599.32)
    # MODEL.md quotes them to the digits shown, so half a unit of the last digit.
    assert abs(f[0] - 0.985) <= 5e-4 and abs(f[1] - 0.92) <= 5e-3


def test_star_head_lowers_drag():
    F8 = model.spin_drag(100.0, 350.0, 0.0, 27514.68, 11.087, 0.23, 0.2, 599.32)
    F9 = model.spin_drag(100.0, 350.0, 0.0, 27514.68, 11.087, 0.23, 0.2, 599.32, b1=0.1, omega1=300.0)
    assert F9 < F8
    expected = (27514.68 + 11.087e4) * 699.32 / (100 + 30 + 0.2 * (100 + 80.5) + 599.32)
    assert F9 == pytest.approx(expected, rel=1e-14)


def test_attenuation_factor():
    assert model.attenuation(10.0, 0.0) == 1.0
    assert model.attenuation(1e9, 0.1) == pytest.approx(2.0)


def test_routh_with_default_inertia_is_V_over_a():
    mu = model.friction_arm(0.2, 0.1524, math.radians(36))
    I = model.default_inertia(0.23, mu, 533.0)
    assert model.routh_omega(50.0, 533.0, I, mu) == pytest.approx(50.0 / 0.23, rel=1e-14)


def test_thrust_loss_ratio_over_the_stated_ranges():
    # Eq. (7) over nu 0.5-0.67, alpha_crit 0.1-0.15: with k = 1.25 the corners are 1.10 and
    # 1.38 (the paper says 1.1-1.36); MODEL.md's upper 1.47 is the k = 1.2 corner.
    assert model.thrust_loss_ratio(1.25, 0.5, 0.1) == pytest.approx(1.1025, rel=1e-12)
    assert model.thrust_loss_ratio(1.25, 0.67, 0.15) == pytest.approx(
        (1 + 5 * 0.0225) ** (1 / 0.33), rel=1e-12)
    assert 1.37 < model.thrust_loss_ratio(1.25, 0.67, 0.15) < 1.39
    assert 1.46 < model.thrust_loss_ratio(1.2, 0.67, 0.15) < 1.48
    assert model.thrust_loss_ratio(1.25, 0.6, 0.0) == 1.0


@pytest.mark.parametrize("field, kwargs", [("nu", dict(nu=1.0)), ("k_gas", dict(k_gas=1.0)),
                                           ("alpha_crit", dict(alpha_crit=-0.1))])
def test_thrust_loss_ratio_rejects_bad_values(field, kwargs):
    with pytest.raises(ValueError, match=field):
        model.thrust_loss_ratio(**kwargs)


def test_spin_stops_fast_with_paper_numbers():
    # MODEL.md: I omega0 ~ 0.72 kN m s against mu F ~ 11 kN m at 260 m/s.
    mu = model.friction_arm(0.2, 0.1524, math.radians(36))
    I = model.default_inertia(0.23, mu, 612.0)
    F = model.poncelet_drag(260.3, 27514.68, 11.087)
    assert I * 350 == pytest.approx(720, rel=0.02)
    assert model.braking_moment(F, mu) == pytest.approx(11.4e3, rel=0.03)
    # k_rot = 0.03 cannot hold the spin during the burn: ~0.16 would be needed.
    k_need = 1 / (1 + 0.1524 / 2 / mu)
    assert 0.15 < k_need < 0.17
