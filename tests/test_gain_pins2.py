"""Pinned defaults of ``spin_gain_arrays`` (docs/mutation.md, fifth session, gain.py).

``spin_gain`` hands every option to ``spin_gain_arrays`` explicitly, so the
defaults of ``spin_gain_arrays`` itself (called bare by a study's chunks through
``Evaluator.table``) were reached by no test: a changed default twin, thrust loss
or spin-up loss survived.  Here it is called bare and its depths are compared with
stored values (recorded 2026-12-18 from the current code, which the nominal
SPART's depths of ``tests/test_numerics_pins.py`` check against solve_ivp).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from spart_uq.probability.gain import STATUS_COLUMNS, as_frame, spin_gain, spin_gain_arrays

V_ENT = np.array([280.2, 150.0])
#: the defaults (a Poncelet twin, no thrust loss, 5 % of entry speed lost to spin-up)
L_SPIN = [140.6343652891994, 109.97945333831836]
L_TWIN = [137.45082547495565, 108.72549793890389]
G = [0.02316130007399475, 0.011533222870306892]
#: with thrust_loss=True (the nominal gas): the spinning SPART alone is shorter
L_SPIN_LOSS = [132.7247959634848, 102.06988401260378]


def test_the_bare_call_takes_the_documented_defaults():
    arrays, index = spin_gain_arrays({"V_ent": V_ENT})
    assert index is None
    np.testing.assert_allclose(arrays["L_spin"], L_SPIN, rtol=1e-12)
    np.testing.assert_allclose(arrays["L_twin"], L_TWIN, rtol=1e-12)
    np.testing.assert_allclose(arrays["G"], G, rtol=1e-10)
    assert arrays["status"].dtype == np.int8 and arrays["twin_status"].dtype == np.int8
    assert arrays["status"].tolist() == [0, 0] and arrays["twin_status"].tolist() == [0, 0]


def test_the_bare_call_is_spin_gain_with_its_defaults_written_out():
    arrays, _ = spin_gain_arrays({"V_ent": V_ENT})
    out = spin_gain({"V_ent": V_ENT}, twin_drag="poncelet", thrust_loss=False,
                    spinup_speed_loss=0.05)
    frame = as_frame(arrays)
    assert list(frame.columns) == list(out.columns)
    for k in out.columns:
        if k in STATUS_COLUMNS:
            assert frame[k].tolist() == out[k].tolist()
        else:
            np.testing.assert_array_equal(frame[k].to_numpy(), out[k].to_numpy())


def test_thrust_loss_shortens_only_the_spinning_depth():
    arrays, _ = spin_gain_arrays({"V_ent": V_ENT}, thrust_loss=True)
    np.testing.assert_allclose(arrays["L_spin"], L_SPIN_LOSS, rtol=1e-12)
    np.testing.assert_allclose(arrays["L_twin"], L_TWIN, rtol=1e-12)


def test_a_frame_of_gas_inputs_alone_keeps_its_index():
    """A DataFrame whose only columns are gas inputs: its rows and index are the
    table's (the frame path; a mapping of its columns would give a RangeIndex)."""
    frame = pd.DataFrame({"k_gas": [1.2, 1.3], "nu": [0.585, 0.6]}, index=[10, 20])
    out = spin_gain(frame, thrust_loss=True)
    assert out.index.tolist() == [10, 20]
    np.testing.assert_allclose(out["L_spin"], [131.3684809154799, 133.42641907412676],
                               rtol=1e-12)
    np.testing.assert_allclose(out["L_twin"], L_TWIN[:1] * 2, rtol=1e-12)


def test_a_frames_rows_are_the_tables_rows_even_of_nominal_values():
    """A DataFrame's rows are the result's: three rows and no columns are three
    nominal SPARTs (entry at 280.2 m/s), and one row gives arrays of one row, not
    scalars."""
    arrays, index = spin_gain_arrays(pd.DataFrame(index=[10, 11, 12]))
    assert index.tolist() == [10, 11, 12]
    np.testing.assert_allclose(arrays["L_spin"], [L_SPIN[0]] * 3, rtol=1e-12)
    arrays, index = spin_gain_arrays(pd.DataFrame({"V_ent": [150.0]}, index=[7]))
    assert arrays["L_spin"].shape == (1,) and arrays["G"].shape == (1,)
    assert index.tolist() == [7]
    np.testing.assert_allclose(arrays["L_spin"], L_SPIN[1:], rtol=1e-12)
    np.testing.assert_allclose(arrays["G"], G[1:], rtol=1e-10)
