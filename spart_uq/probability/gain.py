"""Spin gain G = L_tot(spinning) / L_tot(non-spinning twin) - 1 (MODEL.md, "Spin gain")."""
from __future__ import annotations

from collections.abc import Mapping
from numbers import Real

import numpy as np

from .. import model
from ..numerics.mission import STATUS
from ..numerics.rows import NON_FINITE
from ..numerics.simulate import (  # and its input checks
    _broadcast, _numeric, is_pandas, simulate_arrays)

TWIN_DRAGS = ("poncelet", "same_law")
GAS_INPUTS = tuple(model.NOMINAL_GAS)  # k_gas, nu, alpha_crit of Eq. (7)


def spin_gain(inputs, *, twin_drag="poncelet", thrust_loss=False, spinup_speed_loss=0.05,
              **simulate_options):
    """Depth of a spinning SPART beside its non-spinning twin, pairwise on the same inputs.

    The twin is the same SPART with omega0 = 0, k_rot = 0 and the entry speed it
    would have without spin-up, V_ent / (1 - spinup_speed_loss) (common random
    numbers: both runs see the same soil, friction and launch values).

    Parameters
    ----------
    inputs : mapping or DataFrame -- as :func:`spart_uq.simulate`, plus the gas
        inputs ``k_gas``, ``nu``, ``alpha_crit`` of Eq. (7) (used with thrust_loss).
    twin_drag : {'poncelet', 'same_law'}, keyword-only
        The twin's drag: F_V (spin 'none', as the paper's non-rotating case) or
        Eq. (8) at omega = 0 (isolates the effect of omega alone).
    thrust_loss : bool, keyword-only
        Divide the spinning motor's I_sp by P0/P_rot of Eq. (7).
    spinup_speed_loss : float, keyword-only
        Share s of entry speed that spinning up costs, 0 <= s < 1 (paper: 5 %).
    **simulate_options : spin, engine, v_opt, gravity -- for the spinning SPART;
        the twin shares engine, v_opt and gravity.

    Returns
    -------
    DataFrame (n, 13): ``L_spin``, ``L_twin`` [m], ``G`` [-], ``twin_status``, then
    the columns of :func:`spart_uq.simulate` for the spinning SPART.  G is NaN
    where either run has no depth.

    Raises
    ------
    ValueError, TypeError
        An unknown option or one outside its range (twin_drag, thrust_loss,
        spinup_speed_loss), inputs that are not a mapping or DataFrame, a gas
        input that is not a number, and everything :func:`spart_uq.simulate`
        refuses, checked before any row is solved.
    """
    arrays, index = spin_gain_arrays(inputs, twin_drag=twin_drag, thrust_loss=thrust_loss,
                                     spinup_speed_loss=spinup_speed_loss, **simulate_options)
    return as_frame(arrays, index)


#: the columns of :func:`spin_gain_arrays` (and of a study's chunk) that hold status
#: codes into :data:`~spart_uq.numerics.mission.STATUS`
STATUS_COLUMNS = ("twin_status", "status")


def as_frame(arrays, index=None):
    """The DataFrame of arrays as :func:`spin_gain_arrays` (or ``simulate_arrays``) gives
    them, name -> (n,) array: the :data:`STATUS_COLUMNS` as categoricals of their codes."""
    import pandas as pd

    categories = list(STATUS)
    return pd.DataFrame({k: (pd.Categorical.from_codes(v, categories=categories)
                             if k in STATUS_COLUMNS else v) for k, v in arrays.items()},
                        index=index)


def spin_gain_arrays(inputs, *, twin_drag="poncelet", thrust_loss=False,
                     spinup_speed_loss=0.05, **simulate_options):
    """:func:`spin_gain` without the result table: the same checks, the same numbers.

    For the chunks of a study, which go to Arrow and parquet without a DataFrame
    (:meth:`spart_uq.studies.evaluate.Evaluator.table`).  Parameters as
    :func:`spin_gain`.

    Returns
    -------
    (dict, index)
        Output name -> (n,) array, in :func:`spin_gain`'s column order, with
        ``twin_status`` and ``status`` as int8 codes into
        :data:`~spart_uq.numerics.mission.STATUS`; and the index :func:`spin_gain`
        gives its table (None: a RangeIndex).
    """
    if twin_drag not in TWIN_DRAGS:
        raise ValueError(f"option 'twin_drag' must be one of {TWIN_DRAGS}; got {twin_drag!r}")
    if not isinstance(thrust_loss, (bool, np.bool_)):
        raise TypeError(f"option 'thrust_loss' must be True or False; got {thrust_loss!r}")
    s = spinup_speed_loss
    if isinstance(s, (bool, np.bool_)) or not isinstance(s, Real) or not 0 <= s < 1:
        raise ValueError(f"option 'spinup_speed_loss' must be a number in [0, 1); got {s!r}")
    if not (isinstance(inputs, Mapping) or is_pandas(inputs)):
        raise TypeError(f"'inputs' must be a mapping or a pandas.DataFrame; "
                        f"got {type(inputs).__name__}")
    gas_names = [k for k in GAS_INPUTS if k in inputs]
    gas = {k: _numeric(k, inputs[k]) for k in gas_names}
    # simulate's checks and conversions (names, numbers, lengths, index) for the rest
    rest = (inputs.drop(columns=gas_names) if is_pandas(inputs)
            else {k: v for k, v in inputs.items() if k not in GAS_INPUTS})
    cols, n, index = _broadcast(rest)
    rows = (n,) if is_pandas(inputs) or any(cols[k].ndim for k in rest) else ()
    try:  # the gas inputs may be the only arrays
        shape = np.broadcast_shapes(rows, *(a.shape for a in gas.values()))
    except ValueError:
        lengths = {k: a.shape[0] for k, a in gas.items() if a.ndim}
        raise ValueError(f"input arrays do not broadcast: lengths {lengths} against "
                         f"{n} rows of the other inputs") from None
    spin_in = {k: cols[k] for k in rest}
    spin_in["V_ent"] = np.broadcast_to(cols["V_ent"], shape)
    twin_in = dict(spin_in, omega0=0.0, k_rot=0.0, V_ent=spin_in["V_ent"] / (1 - s))
    if thrust_loss:
        ratio = model.thrust_loss_ratio(**gas)
        spin_in["I_sp"] = np.asarray(spin_in.get("I_sp", model.NOMINAL["I_sp"]), float) / ratio
    twin_opts = dict(simulate_options, spin="none" if twin_drag == "poncelet" else "constant")
    spinning = simulate_arrays(spin_in, **simulate_options)
    twin = simulate_arrays(twin_in, **twin_opts)
    L_spin, L_twin = spinning["L_tot"], twin["L_tot"]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        G = L_spin / L_twin - 1.0
    # two depths, yet no finite G (a twin depth of 0, or an overflow): NaN and its
    # own status, never 'ok' (GH issue 20)
    odd = ~np.isfinite(G) & np.isfinite(L_spin) & np.isfinite(L_twin)
    if odd.any():
        G = np.where(odd, np.nan, G)
        spinning["status"] = np.where(odd, np.int8(STATUS.index(NON_FINITE)),
                                      spinning["status"])
    return {"L_spin": L_spin, "L_twin": L_twin, "G": G, "twin_status": twin["status"],
            **spinning}, index
