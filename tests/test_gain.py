"""spin_gain: the twin, the switches of MODEL.md and their validation."""
import numpy as np
import pandas as pd
import pytest

from spart_uq import model, simulate, spin_gain

ROW2 = {"M0": 533.0, "M_ch": 18.0, "V_ent": np.array([260.0, 280.2, 320.0])}


def test_gain_is_pairwise_ratio_against_the_twin():
    g = spin_gain(ROW2)
    spin = simulate(ROW2)
    twin = simulate({**ROW2, "omega0": 0.0, "k_rot": 0.0, "V_ent": ROW2["V_ent"] / 0.95},
                    spin="none")
    np.testing.assert_array_equal(g.L_spin, spin.L_tot)
    np.testing.assert_array_equal(g.L_twin, twin.L_tot)
    np.testing.assert_array_equal(g.G, spin.L_tot / twin.L_tot - 1)
    assert list(g.columns[:4]) == ["L_spin", "L_twin", "G", "twin_status"]
    assert set(simulate(ROW2).columns) <= set(g.columns)


def test_same_law_twin_uses_eq8_at_zero_spin():
    g = spin_gain(ROW2, twin_drag="same_law", spinup_speed_loss=0.0)
    twin = simulate({**ROW2, "omega0": 0.0, "k_rot": 0.0}, spin="constant")
    np.testing.assert_array_equal(g.L_twin, twin.L_tot)
    # (8) at omega = 0 is below F_V, so this twin goes deeper than the Poncelet one.
    assert np.all(g.L_twin > spin_gain(ROW2, spinup_speed_loss=0.0).L_twin)


def test_thrust_loss_divides_the_spinning_isp_only():
    base = spin_gain(ROW2)
    lossy = spin_gain({**ROW2, "k_gas": 1.25, "nu": 0.585, "alpha_crit": 0.125},
                      thrust_loss=True)
    ratio = model.thrust_loss_ratio(1.25, 0.585, 0.125)
    direct = simulate({**ROW2, "I_sp": model.NOMINAL["I_sp"] / ratio})
    np.testing.assert_array_equal(lossy.L_spin, direct.L_tot)
    np.testing.assert_array_equal(lossy.L_twin, base.L_twin)
    assert np.all(lossy.G < base.G)
    # With alpha_crit = 0 the ratio is 1 and nothing changes.
    same = spin_gain({**ROW2, "alpha_crit": 0.0}, thrust_loss=True)
    np.testing.assert_array_equal(same.G, base.G)


def test_no_spin_and_no_speed_cost_gives_zero_gain_for_the_same_law():
    g = spin_gain({**ROW2, "omega0": 0.0, "k_rot": 0.0}, twin_drag="same_law",
                  spinup_speed_loss=0.0)
    np.testing.assert_array_equal(g.G, np.zeros(3))


def test_dataframe_index_kept_and_failed_rows_nan():
    df = pd.DataFrame({"M0": [533.0, 9000.0], "M_ch": [18.0, 18.0]}, index=[10, 20])
    g = spin_gain(df)
    assert list(g.index) == [10, 20]
    assert np.isfinite(g.G.loc[10]) and np.isnan(g.G.loc[20])
    assert g.status.loc[20].startswith("no stop")


@pytest.mark.parametrize("kw, field", [(dict(twin_drag="rigid"), "twin_drag"),
                                       (dict(thrust_loss="yes"), "thrust_loss"),
                                       (dict(spinup_speed_loss=1.0), "spinup_speed_loss"),
                                       (dict(spinup_speed_loss=-0.1), "spinup_speed_loss"),
                                       (dict(spin="fast"), "spin")])
def test_bad_options(kw, field):
    with pytest.raises((ValueError, TypeError), match=field):
        spin_gain(ROW2, **kw)


def test_bad_gas_input_names_field():
    with pytest.raises(ValueError, match="nu"):
        spin_gain({**ROW2, "nu": 1.2}, thrust_loss=True)


def test_gas_inputs_alone_give_one_row_each():
    # nu the only array (a study whose only uncertain input is a gas one):
    # the twin was one row against the spinning SPART's two, and pandas raised.
    out = spin_gain({"nu": np.array([0.5, 0.585, 0.67])}, thrust_loss=True)
    assert len(out) == 3 and out.L_twin.nunique() == 1
    # a higher nu, a larger loss ratio (7) (1.16, 1.20, 1.26), a weaker motor
    assert out.L_spin.is_monotonic_decreasing and out.L_spin.nunique() == 3
    I_sp = model.NOMINAL["I_sp"] / model.thrust_loss_ratio(nu=0.67)
    assert out.L_spin.iloc[2] == simulate({"I_sp": I_sp}).L_tot.iloc[0]


def test_inputs_are_checked_as_simulate_checks_them():
    # helper-13: a list of inputs raised AttributeError, a string a bare float
    # conversion error, mismatched lengths numpy's broadcast message.
    with pytest.raises(TypeError, match="'inputs' must be a mapping"):
        spin_gain([1.0, 2.0])
    with pytest.raises(TypeError, match="input 'V_ent' must be numeric"):
        spin_gain({"V_ent": "abc"})
    with pytest.raises(ValueError, match="do not broadcast: lengths {'V_ent': 2, 'M0': 3}"):
        spin_gain({"V_ent": [1.0, 2.0], "M0": [500.0, 510.0, 520.0]})
    with pytest.raises(ValueError, match=r"lengths {'nu': 3} against 2 rows"):
        spin_gain({"nu": [0.5, 0.6, 0.7], "V_ent": [280.0, 290.0]}, thrust_loss=True)
    out = spin_gain(pd.DataFrame({"V_ent": [280.0, 300.0]}, index=[7, 9]),
                    spinup_speed_loss=np.float32(0.05))
    assert list(out.index) == [7, 9] and out.shape == (2, 13)
