"""The public solver: :func:`simulate` -- inputs checked, broadcast, solved in chunks."""
from __future__ import annotations

import sys
from collections.abc import Mapping
from numbers import Real

import numpy as np

from .. import model
from .mission import OUTPUTS, STATUS, solve, v_opt_numeric
from .rows import Law, Rows

SPIN_LAWS = ("none", "constant", "routh", "dynamic")
ENGINES = ("matched", "constant_thrust")
V_OPT_RULES = ("poncelet", "numeric")
INPUTS = tuple(model.NOMINAL) + model.OPTIONAL


def is_pandas(value, kind="DataFrame"):
    """Whether ``value`` is a pandas ``kind`` (DataFrame, Series), without importing
    pandas: whoever made one imported it.  The workers of a study make none, and
    are forked without pandas (:mod:`spart_uq.runner.worker_preload`)."""
    pd = sys.modules.get("pandas")
    return pd is not None and isinstance(value, getattr(pd, kind))


#: Rows solved per internal block: small enough for the work arrays to stay in cache.
CHUNK = 8192


def simulate(inputs, *, spin="constant", engine="matched", v_opt="poncelet", gravity=True,
             chunk_size=CHUNK):
    """Penetration depths of many SPART trajectories (MODEL.md), one row per trajectory.

    Parameters
    ----------
    inputs : mapping of name -> scalar or (n,) array_like, or pandas.DataFrame
        Any of ``D`` [m], ``beta_deg`` [deg], ``M0`` [kg], ``M_ch`` [kg],
        ``V_ent`` [m/s], ``omega0`` [rad/s], ``theta_deg`` [deg], ``F0`` [N],
        ``B`` [N s^2/m^2], ``mu0`` [-], ``a`` [m], ``b`` [-], ``Delta`` [m/s],
        ``alpha`` [1/m], ``b1`` [m], ``omega1`` [rad/s], ``I_sp`` [N s/kg],
        ``k_rot`` [-], ``R`` [N], ``I`` [kg m^2] (optional, for all rows or
        none: default a mu M with the current mass; NaN is an error, as in
        every input).  Values broadcast
        together; a name left out takes its nominal value
        (:data:`spart_uq.model.NOMINAL`).  Values must be int or float:
        booleans, strings, dates and durations are a TypeError.  The result
        keeps a DataFrame's index (a DataFrame without columns gives that many
        nominal rows), or that of pandas Series in the mapping, which must all
        have the same index: values are paired by position, not aligned.
    spin : {'none', 'constant', 'routh', 'dynamic'}, keyword-only
        Spin law: no spin (Poncelet drag F_V), omega = omega0, Routh's (5), or
        Eq. (2) integrated through every phase.
    engine : {'matched', 'constant_thrust'}, keyword-only
        Thrust throttled to hold V_opt, or fixed thrust R ignited at V_opt.
    v_opt : {'poncelet', 'numeric'} or float, keyword-only
        sqrt(F0/B), the argmax of V/F with the full drag law, or a speed [m/s].
    gravity : bool, keyword-only
        Include M g sin(theta) in (1).
    chunk_size : int, keyword-only
        Rows per internal block; results do not depend on it.

    Returns
    -------
    pandas.DataFrame, (n, 9)
        ``L_in, L_vopt, L_ps, L_v0, L_tot`` [m], ``T_ps`` [s], ``V_opt`` [m/s],
        ``omega_end`` [rad/s] and ``status`` ('ok' or why no depth exists;
        such rows hold NaN depths).

    Raises
    ------
    ValueError, TypeError
        Unknown name or option, non-finite value, a value outside its range,
        M_ch >= M0, arrays that do not broadcast, or R = 0 where a matched engine
        must climb to V_opt (entry below V_opt with propellant).  Every check is
        made before any row is solved.
    """
    import pandas as pd

    values, codes, index = _solve_checked(inputs, spin, engine, v_opt, gravity, chunk_size)
    frame = pd.DataFrame(values.T, columns=list(OUTPUTS), index=index, copy=False)
    frame["status"] = pd.Categorical.from_codes(codes, categories=list(STATUS))
    return frame


def simulate_arrays(inputs, *, spin="constant", engine="matched", v_opt="poncelet",
                    gravity=True, chunk_size=CHUNK):
    """:func:`simulate` without the result table: the same checks, the same numbers.

    For callers that make many small calls (a calibration's sampler makes two a
    step), where building and reading the DataFrame would cost more than the
    rows.  Parameters as :func:`simulate`.

    Returns
    -------
    dict of output -> (n,) float array [unit of the output], and ``status``,
    an (n,) int8 array of codes into :data:`~.mission.STATUS` (0: 'ok').
    Each array equals ``simulate(...)[k].to_numpy()`` bit for bit
    (tests/test_calibration_speed.py).
    """
    values, codes, _ = _solve_checked(inputs, spin, engine, v_opt, gravity, chunk_size)
    out = dict(zip(OUTPUTS, values))
    out["status"] = codes
    return out


def _solve_checked(inputs, spin, engine, v_opt, gravity, chunk_size):
    """(values (len(OUTPUTS), n), status codes (n,), index) of :func:`simulate`."""
    law, rule = _check_options(spin, engine, v_opt, gravity, chunk_size)
    cols, n, index = _broadcast(inputs)
    _check_values(cols, law, engine, given_I=_has_I(inputs))
    _derive(cols, law)
    values = np.empty((len(OUTPUTS), n))
    codes = np.empty(n, dtype=np.int8)
    # scalar columns as one read-only view of a block's length, sliced per block
    views = {k: (v if v.ndim else np.broadcast_to(v, (min(chunk_size, n),)))
             for k, v in cols.items()}
    blocks = [(i, min(i + chunk_size, n)) for i in range(0, n, chunk_size)]

    def block(i, j):
        return Rows({k: (v[i:j] if v.shape[0] == n else v[:j - i]) for k, v in views.items()})

    # V_opt first (a function of each row alone), so that the inputs it decides
    # about are checked before any mission is solved
    v_opt = values[list(OUTPUTS).index("V_opt")]
    for i, j in blocks:
        v_opt[i:j] = _v_opt(law, rule, block(i, j))
    _check_climb_thrust(cols, v_opt, engine)
    for i, j in blocks:
        P = block(i, j)
        P["V_opt"] = v_opt[i:j]
        with np.errstate(all="ignore"):
            res = solve(law, engine, P)
        for row, k in enumerate(OUTPUTS):
            values[row, i:j] = res[k]
        codes[i:j] = res["status"]
    return values, codes, index


def _derive(cols, law):
    """Add g sin(theta), derived from the inputs alone, as a whole column.

    It is elementwise in theta, so computing it before the split into blocks
    changes no row's value, and the usual nominal (scalar) theta costs one
    evaluation instead of one per row.
    """
    cols["gs"] = (model.G_EARTH * np.sin(np.deg2rad(cols["theta_deg"])) if law.gravity
                  else np.zeros_like(cols["F0"]))


def _v_opt(law, rule, P):
    """V_opt [m/s] of a block by the chosen rule (the friction arm mu, Eq. (3), of
    :class:`~.rows.Rows` is derived where first needed)."""
    if isinstance(rule, float):
        return np.full_like(P.F0, rule)
    if rule == "numeric":
        with np.errstate(all="ignore"):
            return v_opt_numeric(law, P)
    return model.v_opt_poncelet(P.F0, P.B)


def _check_climb_thrust(cols, v_opt, engine):
    """A matched engine climbs to V_opt at full thrust R where entry is slower:
    such rows with propellant need R > 0 (R = 0 would burn for ever)."""
    if engine != "matched":
        return
    M_ch, V_ent, R = (np.broadcast_to(cols[k], v_opt.shape) for k in ("M_ch", "V_ent", "R"))
    bad = (M_ch > 0) & (V_ent < v_opt) & ~(R > 0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"input 'R' must be > 0 where a row enters below V_opt with "
                         f"propellant (engine='matched' climbs to V_opt at thrust R); "
                         f"row {i}: V_ent={float(V_ent[i])!r} < V_opt={float(v_opt[i])!r}, "
                         f"R={float(R[i])!r}")


def _check_options(spin, engine, v_opt, gravity, chunk_size):
    if spin not in SPIN_LAWS:
        raise ValueError(f"option 'spin' must be one of {SPIN_LAWS}; got {spin!r}")
    if engine not in ENGINES:
        raise ValueError(f"option 'engine' must be one of {ENGINES}; got {engine!r}")
    if isinstance(v_opt, str):
        if v_opt not in V_OPT_RULES:
            raise ValueError(f"option 'v_opt' must be one of {V_OPT_RULES} or a speed [m/s]; "
                             f"got {v_opt!r}")
        rule = v_opt
    elif isinstance(v_opt, Real) and not isinstance(v_opt, bool):
        if not (np.isfinite(v_opt) and v_opt > 0):
            raise ValueError(f"option 'v_opt' as a speed must be finite and > 0 m/s; got {v_opt!r}")
        rule = float(v_opt)
    else:
        raise TypeError(f"option 'v_opt' must be a string or a number; got {type(v_opt).__name__}")
    if not isinstance(gravity, (bool, np.bool_)):
        raise TypeError(f"option 'gravity' must be True or False; got {gravity!r}")
    if not isinstance(chunk_size, (int, np.integer)) or isinstance(chunk_size, bool) \
            or chunk_size < 1:
        raise ValueError(f"option 'chunk_size' must be a positive integer; got {chunk_size!r}")
    return Law(spin, bool(gravity)), rule


def _has_I(inputs):
    return "I" in (inputs.columns if is_pandas(inputs) else inputs)


def _broadcast(inputs):
    """Inputs -> (dict of (n,) or 0-d float arrays with nominal values filled in, n,
    the index of the result or None).

    The index is a DataFrame's, or that of the pandas Series among the mapping's
    values (they must agree: values are paired by position, not aligned).
    """
    index, n_rows = None, ()
    if is_pandas(inputs):
        index, n_rows = inputs.index, (len(inputs.index),)   # no columns: nominal rows
        inputs = {c: inputs[c].to_numpy() for c in inputs.columns}
    if not isinstance(inputs, Mapping):
        raise TypeError(f"'inputs' must be a mapping or a pandas.DataFrame; "
                        f"got {type(inputs).__name__}")
    unknown = [k for k in inputs if k not in INPUTS]
    if unknown:
        raise ValueError(f"unknown input {unknown[0]!r}; allowed: {', '.join(INPUTS)}")
    arrays = {k: _numeric(k, v) for k, v in inputs.items()}
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays.values()), n_rows)
    except ValueError:
        sizes = {k: a.shape[0] for k, a in arrays.items() if a.ndim == 1}
        raise ValueError(f"input arrays do not broadcast: lengths {sizes}") from None
    n = shape[0] if shape else 1
    if index is None:
        index = _series_index(inputs, n)
    # a length-1 array broadcasts like a scalar: held as 0-d, like the nominal values
    cols = {k: arrays[k].reshape(()) if k in arrays and arrays[k].shape == (1,)
            else arrays.get(k, np.asarray(model.NOMINAL.get(k, np.nan), dtype=float))
            for k in INPUTS}
    return cols, n, index


def _numeric(name, value):
    """``value`` as a float array of at most one dimension, or TypeError/ValueError
    naming the input: booleans, strings, dates and durations are not numbers here,
    and a masked array with masked entries is refused (its mask would be lost)."""
    if np.ma.isMaskedArray(value) and np.ma.getmaskarray(value).any():
        raise TypeError(f"input {name!r} is a masked array with "
                        f"{int(np.ma.getmaskarray(value).sum())} masked entries, which would be "
                        "computed as if unmasked; fill them (numpy.ma.filled) or drop those rows")
    raw = np.asarray(value)
    kind = raw.dtype.kind
    if kind == "O":
        if not all(isinstance(x, Real) and not isinstance(x, (bool, np.bool_))
                   for x in raw.ravel()):
            kind = "?"
    if kind not in "iufO":
        raise TypeError(f"input {name!r} must be numeric (int or float); got "
                        f"{value!r:.60} of dtype {raw.dtype}")
    a = np.asarray(raw, dtype=float)   # no copy of a float64 array
    if a.ndim > 1:
        raise ValueError(f"input {name!r} must be a scalar or 1-D array; got shape {a.shape}")
    return a


def _series_index(inputs, n):
    """The common index of the pandas Series of length n among ``inputs``' values."""
    found = [(k, v.index) for k, v in inputs.items() if is_pandas(v, "Series") and len(v) == n]
    for k, idx in found[1:]:
        if not idx.equals(found[0][1]):
            raise ValueError(f"inputs {found[0][0]!r} and {k!r} are pandas Series with different "
                             "indexes; values are paired by position, so align them first "
                             "(or pass one DataFrame)")
    return found[0][1] if found else None


def _check_values(cols, law, engine, given_I):
    for k, v in cols.items():
        if k == "I" and not given_I:
            continue  # NaN marks "not given": the default a mu M is used
        model._check_range(k, v)
    M_ch, M0 = np.broadcast_arrays(cols["M_ch"], cols["M0"])
    bad = np.atleast_1d(M_ch >= M0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        m_ch, m0 = np.atleast_1d(M_ch)[i], np.atleast_1d(M0)[i]
        raise ValueError(f"input 'M_ch' must be < M0 (propellant is part of the mass); "
                         f"row {i}: M_ch={float(m_ch)!r}, M0={float(m0)!r}")
    if law.spin in ("routh", "dynamic"):
        no_I = np.isnan(cols["I"]) & ((cols["a"] <= 0) | (cols["mu0"] <= 0))
        if np.any(no_I):
            raise ValueError(f"spin {law.spin!r} needs a moment of inertia: give 'I' > 0 or "
                             "'a' > 0 and 'mu0' > 0 (I = a mu M)")
    if law.spin == "dynamic" and np.any(cols["mu0"] <= 0):
        raise ValueError("spin 'dynamic' needs 'mu0' > 0 (friction is what brakes the spin)")
    if engine == "constant_thrust" and np.any((cols["M_ch"] > 0) & (cols["R"] <= 0)):
        raise ValueError("input 'R' must be > 0 with engine='constant_thrust' and M_ch > 0 "
                         "(the burn lasts M_ch I_sp / R)")
