"""spart_uq.model pinned: the nominal values, every input's allowed range with
its open or closed ends, and each equation at one point against its formula
written out with plain numbers.

Written from the survivors of mutation testing (docs/mutation.md): a changed
nominal value, a bound turned from open to closed, or a sign flipped in an
equation that the solver does not use (it has its own forms) passed every
other test.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from spart_uq import model

#: MODEL.md's "Symbols", as stored numbers (not read from the module under test)
NOMINAL = {
    "D": 0.1524, "beta_deg": 36.0, "M0": 533.0, "M_ch": 18.0, "V_ent": 280.2, "omega0": 350.0,
    "theta_deg": 90.0, "F0": 27514.68, "B": 11.087, "mu0": 0.2, "a": 0.23, "b": 0.2,
    "Delta": 599.32, "alpha": 0.0, "b1": 0.0, "omega1": 0.0, "I_sp": 2620.0, "k_rot": 0.03,
    "R": 50.3e3,
}
NOMINAL_GAS = {"k_gas": 1.25, "nu": 0.585, "alpha_crit": 0.125}
INF = math.inf
#: input -> (low, high, low end allowed, high end allowed), docs/glossary.md
RANGES = {
    "D": (0.0, INF, False, False), "beta_deg": (0.0, 90.0, False, False),
    "M0": (0.0, INF, False, False), "M_ch": (0.0, INF, True, False),
    "V_ent": (0.0, INF, True, False), "omega0": (0.0, INF, True, False),
    "theta_deg": (-90.0, 90.0, True, True), "F0": (0.0, INF, False, False),
    "B": (0.0, INF, False, False), "mu0": (0.0, INF, True, False), "a": (0.0, INF, True, False),
    "b": (0.0, INF, True, False), "Delta": (0.0, INF, True, False),
    "alpha": (0.0, INF, True, False), "b1": (0.0, INF, True, False),
    "omega1": (0.0, INF, True, False), "I_sp": (0.0, INF, False, False),
    "k_rot": (0.0, 1.0, True, False), "R": (0.0, INF, True, False),
    "I": (0.0, INF, False, False), "k_gas": (1.0, INF, False, False),
    "nu": (0.0, 1.0, True, False), "alpha_crit": (0.0, INF, True, False),
}


def test_nominal_values_are_model_md_s():
    assert model.NOMINAL == NOMINAL
    assert model.NOMINAL_GAS == NOMINAL_GAS
    assert model.G_EARTH == 9.81
    assert model.OPTIONAL == ("I",)


def test_every_input_has_its_documented_range():
    assert model.BOUNDS == RANGES


def accepted(name, value):
    try:
        model._check_range(name, value)
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("name", sorted(RANGES))
def test_range_ends_are_open_or_closed_as_documented(name):
    lo, hi, lo_in, hi_in = RANGES[name]
    assert accepted(name, lo) is lo_in
    assert accepted(name, np.nextafter(lo, -INF)) is False
    assert accepted(name, np.nextafter(lo, INF)) is True
    if math.isfinite(hi):
        assert accepted(name, hi) is hi_in
        assert accepted(name, np.nextafter(hi, INF)) is False
        assert accepted(name, np.nextafter(hi, -INF)) is True
    for bad in (math.nan, INF, -INF):
        assert accepted(name, bad) is False
        assert accepted(name, np.array([np.nextafter(lo, INF), bad])) is False
    assert accepted(name, np.array([], float)) is True


def test_range_message_names_the_input_the_interval_and_the_row():
    with pytest.raises(ValueError) as info:
        model._check_range("k_rot", np.array([0.5, 0.0, 1.0, 2.0]))
    assert str(info.value) == "input 'k_rot' must be finite and in [0, 1); row 2 is 1.0"
    with pytest.raises(ValueError) as info:
        model._check_range("beta_deg", 0.0)
    assert str(info.value) == "input 'beta_deg' must be finite and in (0, 90); got 0.0"
    with pytest.raises(ValueError) as info:
        model._check_range("theta_deg", math.nan)
    assert str(info.value) == "input 'theta_deg' must be finite and in [-90, 90]; got nan"


def test_range_check_reads_values_as_floats():
    """None is NaN, a closed end inside a bad array is not the bad row."""
    with pytest.raises(ValueError, match=r"input 'M0' must be finite and in \(0, inf\); row 1 is nan"):
        model._check_range("M0", [500.0, None])
    with pytest.raises(ValueError, match=r"row 1 is 91.0"):
        model._check_range("theta_deg", np.array([90.0, 91.0]))
    with pytest.raises(ValueError, match=r"row 1 is 0.0"):
        model._check_range("beta_deg", np.array([90.0 - 1e-9, 0.0, 90.0]))


def test_optional_head_and_soil_terms_default_to_nothing():
    """alpha, b1, omega1 left out are 0: each default alone, the others given."""
    args = (10.0, 4.0, 2.0, 2.0, 3.0, 0.5, 0.25, 6.0)
    assert model.spin_drag(*args) == model.spin_drag(*args, alpha=0.0, b1=0.0, omega1=0.0)
    assert model.spin_drag(*args, b1=2.0) == model.spin_drag(*args, b1=2.0, omega1=0.0)
    assert model.spin_drag(*args, omega1=3.0) == model.spin_drag(*args, b1=0.0, omega1=3.0)
    f = (10.0, 4.0, 0.5, 0.25, 6.0)
    assert model.spin_factor(*f, b1=2.0) == model.spin_factor(*f, b1=2.0, omega1=0.0)
    assert model.spin_factor(*f, omega1=3.0) == model.spin_factor(*f, b1=0.0, omega1=3.0)


def test_thrust_loss_ratio_is_a_float_for_any_number_type():
    r = model.thrust_loss_ratio(k_gas=Fraction(5, 4), nu=Fraction(1, 2), alpha_crit=Fraction(1, 10))
    assert r.dtype == np.float64 and r == pytest.approx(1.1025, rel=1e-15)


def test_each_equation_at_one_point():
    """Plain numbers in, the formula of the docstring written out."""
    assert model.friction_arm(0.5, 0.2, 0.0) == math.pi / 4 * 0.5 * 0.2 / 2.0
    assert model.poncelet_drag(10.0, 2.0, 3.0) == 302.0
    assert model.attenuation(2.0, 0.5) == 2.0 - math.exp(-1.0)
    assert model.spin_factor(10.0, 4.0, 0.5, 0.25, 6.0, 2.0, 3.0) == \
        pytest.approx(16.0 / (10.0 + 6.0 + 0.25 * (10.0 + 2.0) + 6.0), rel=1e-15)
    assert model.spin_drag(10.0, 4.0, 2.0, 2.0, 3.0, 0.5, 0.25, 6.0, alpha=0.5, b1=2.0,
                           omega1=3.0) == pytest.approx(
        302.0 * (2.0 - math.exp(-1.0)) * 16.0 / 25.0, rel=1e-15)
    assert model.braking_moment(7.0, 0.5) == 3.5
    assert model.spin_moment(1000.0, 0.03, 0.2) == pytest.approx(3.0, rel=1e-15)
    assert model.routh_omega(10.0, 4.0, 2.0, 0.5) == 10.0
    assert model.default_inertia(0.5, 0.25, 8.0) == 1.0
    assert model.translational_acceleration(2.0, 10.0, 4.0, 0.1, 0.5) == \
        pytest.approx((0.9 * 10.0 - 4.0) / 2.0 + 0.5, rel=1e-15)
    assert model.spin_acceleration(2.0, 4.0, 1000.0, 0.5, 0.03, 0.2) == \
        pytest.approx((3.0 - 2.0) / 2.0, rel=1e-12)
    assert model.v_opt_poncelet(400.0, 4.0) == 10.0


def test_thrust_loss_ratio_takes_the_nominal_gas_by_default():
    expected = (1.0 + 1.25 / 0.25 * 0.125**2) ** (1.0 / (1.0 - 0.585))
    assert model.thrust_loss_ratio() == pytest.approx(expected, rel=1e-15)
    assert model.thrust_loss_ratio(k_gas=1.5, nu=0.5, alpha_crit=0.2) == \
        pytest.approx((1.0 + 3.0 * 0.04) ** 2.0, rel=1e-15)
