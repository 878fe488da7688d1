"""The paper's Table 1 beside the model, cell by cell (method 'table1')."""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..numerics import simulate
from .config import TABLE1_ROWS

QUANTITIES = ("L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps")
#: The paper's Table 1 (NaN where it prints a dash).
PAPER = pd.DataFrame(
    [(1, 102.4, np.nan, np.nan, np.nan, 102.4, 0.0),
     (2, 94.8, 75.8, 46.5, 17.6, 139.9, 0.94),
     (3, 83.3, 67.9, 93.9, 14.3, 176.1, 1.89),
     (4, 6.4, 56.1, 158.3, 9.8, 224.2, 3.19),
     (5, 41.14, 34.9, 319.3, 2.4, 356.6, 6.38),
     (6, 0.0, 0.0, 108.5, 4.29, 112.7, 2.145)],
    columns=["row", *QUANTITIES]).set_index("row")
TOLERANCE = 0.07  # the check: within 7 % of the paper


def check_kind(row, quantity):
    """'check' (must be within 7 %), 'misprint' (row 4's L_in) or 'reported'.

    Cells where the paper prints a dash are 'no paper value', and a 0 (no relative
    deviation exists) 'paper is 0' (see :func:`table1`).
    """
    if row == 4 and quantity == "L_in":
        return "misprint"
    if row == 6 or quantity == "L_v0":
        return "reported"
    return "check"


def table1(model_options, fixed=None):
    """Model values for every cell of Table 1, beside the paper's.

    Returns a tidy DataFrame: row, M0, M_ch, V_ent, quantity, paper, model,
    rel_dev (model / paper - 1; NaN where the paper has a dash or a zero),
    kind (see :func:`check_kind`) and within_tol.
    """
    rows = np.array(sorted(TABLE1_ROWS))
    M0, M_ch, V_ent = (np.array([TABLE1_ROWS[r][i] for r in rows]) for i in range(3))
    res = simulate({**(fixed or {}), "M0": M0, "M_ch": M_ch, "V_ent": V_ent}, **model_options)
    out = []
    for i, r in enumerate(rows):
        for q in QUANTITIES:
            paper, mod = PAPER.loc[r, q], float(res[q].iloc[i])
            dev = mod / paper - 1 if np.isfinite(paper) and paper != 0 else np.nan
            kind = (check_kind(int(r), q) if np.isfinite(dev)
                    else "paper is 0" if paper == 0 else "no paper value")
            ok = bool(abs(dev) <= TOLERANCE) if np.isfinite(dev) else np.nan
            out.append((int(r), M0[i], M_ch[i], V_ent[i], q, paper, mod, dev, kind, ok))
    return pd.DataFrame(out, columns=["row", "M0", "M_ch", "V_ent", "quantity", "paper", "model",
                                      "rel_dev", "kind", "within_tol"]), res


def run_table1(study, result):
    """Method 'table1': the table, written as table1.csv, kept in result.tables."""
    table, res = table1(study.model, study.fixed)
    table.to_csv(result.out_dir / "table1.csv", index=False)
    result.tables["table1"] = table
    rows = sorted(TABLE1_ROWS)
    result.tables["table1_runs"] = res.assign(
        row=rows, **{k: [TABLE1_ROWS[r][i] for r in rows]
                     for i, k in enumerate(("M0", "M_ch", "V_ent"))})
