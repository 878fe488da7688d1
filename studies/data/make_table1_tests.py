"""Write studies/data/table1_tests.csv: the paper's Table 1, rows 1-5, as penetration tests.

Each row is a test (M0, M_ch, V_ent of the row; omega0 = 350 rad/s, the paper's).  The
observed depths are the paper's L_in, L_vopt, L_ps and L_tot; row 4's L_in (6.4 m, a
misprint: the column's trend and the model give about 65 m) is left empty, and L_v0 is
left out (no single rule matches the paper's few metres across rows: MODEL.md).  Row 1
has no engine phases (M_ch = 0): only L_in and L_tot.  The measurement error of each
cell is given as 3 % of the paper's value (columns sigma_<output>): the paper prints
three or four digits, and 3 % stands for the paper's own approximations, half the 7 %
tolerance of the Table 1 check.

    python studies/data/make_table1_tests.py
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from spart_uq.studies.config import TABLE1_ROWS
from spart_uq.studies.table1 import PAPER

OUTPUTS = ("L_in", "L_vopt", "L_ps", "L_tot")
REL_ERROR = 0.03


def make():
    rows = [1, 2, 3, 4, 5]
    t = pd.DataFrame({"test": [f"row{r}" for r in rows]})
    for k, j in (("M0", 0), ("M_ch", 1), ("V_ent", 2)):
        t[k] = [TABLE1_ROWS[r][j] for r in rows]
    for o in OUTPUTS:
        v = PAPER.loc[rows, o].to_numpy(float).copy()
        if o == "L_in":
            v[rows.index(4)] = np.nan   # the misprint
        t[o] = v
        t[f"sigma_{o}"] = np.round(REL_ERROR * v, 3)
    return t


if __name__ == "__main__":
    out = Path(__file__).with_name("table1_tests.csv")
    make().to_csv(out, index=False)
    print(f"wrote {out}")
