"""Pinned behaviour of spin_gain's edges (docs/mutation.md, target ``probability``, gain.py).

The twin's depth of 0 (an entry speed of 0 without propellant) takes the path where
G has no finite value: it must be NaN with its own status, and say nothing on the
way (numpy's warnings are silenced there on purpose, so a warning is an error here).
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from spart_uq.numerics.rows import NON_FINITE
from spart_uq.probability.gain import spin_gain

COLUMNS = ["L_spin", "L_twin", "G", "twin_status", "L_in", "L_vopt", "L_ps", "L_v0", "L_tot",
           "T_ps", "V_opt", "omega_end", "status"]


def test_no_twin_depth_gives_nan_with_its_own_status_and_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = spin_gain({"V_ent": np.array([0.0, 280.0]), "M_ch": 0.0})
    assert list(out.columns) == COLUMNS
    assert out["L_spin"].tolist()[0] == 0.0 and out["L_twin"].tolist()[0] == 0.0
    assert np.isnan(out["G"].iloc[0]) and out["status"].tolist() == [NON_FINITE, "ok"]
    assert out["twin_status"].tolist() == ["ok", "ok"]
    # the other row is untouched: its G is the ratio of its depths
    assert out["G"].iloc[1] == out["L_spin"].iloc[1] / out["L_twin"].iloc[1] - 1.0
    assert out["G"].iloc[1] == pytest.approx(0.028516, abs=1e-6)


@pytest.mark.parametrize("s", ["a", None, True, -0.01, 1.0])
def test_spinup_speed_loss_that_is_not_a_share_is_a_value_error(s):
    with pytest.raises(ValueError, match=r"^option 'spinup_speed_loss' must be a number in "
                                         r"\[0, 1\); got "):
        spin_gain({"V_ent": 280.0}, spinup_speed_loss=s)
