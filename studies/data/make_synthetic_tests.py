"""Write studies/data/synthetic_tests.csv: 20 penetration tests from stated true values.

The truth (what studies/calibrate_synthetic.toml should recover):
F0 = 25000 N, B = 12.0 N s^2/m^2, a = 0.26 m, b = 0.17, Delta = 650 m/s, every other
input at the paper's nominal value, constant spin, the matched engine.  The tests vary
M0, M_ch, V_ent and omega0; the measured total depth L_tot carries normal noise of sd
1.5 m (unknown to the study, which calibrates sigma_L_tot), and the burn time T_ps,
measured on the 14 powered tests only, normal noise of sd 0.02 s (given in the study).

    python studies/data/make_synthetic_tests.py     # seed 20261217, the shipped file
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from spart_uq import simulate

TRUTH = {"F0": 25000.0, "B": 12.0, "a": 0.26, "b": 0.17, "Delta": 650.0}
SD_L_TOT, SD_T_PS = 1.5, 0.02   # measurement noise [m], [s]
N_TESTS, N_INERT = 20, 6         # tests; the first N_INERT carry no propellant
SEED = 20261217


def make(seed=SEED):
    rng = np.random.default_rng(seed)
    M0 = np.round(rng.uniform(150.0, 620.0, N_TESTS), 1)
    M_ch = np.where(np.arange(N_TESTS) < N_INERT, 0.0,
                    np.round(M0 * rng.uniform(0.03, 0.6, N_TESTS), 1))
    tests = pd.DataFrame({
        "test": [f"T{i + 1:02d}" for i in range(N_TESTS)], "M0": M0, "M_ch": M_ch,
        "V_ent": np.round(rng.uniform(250.0, 490.0, N_TESTS), 1),
        "omega0": np.round(rng.choice([0.0, 150.0, 350.0, 500.0], N_TESTS), 1)})
    true = simulate({**{k: tests[k].to_numpy() for k in ("M0", "M_ch", "V_ent", "omega0")},
                     **TRUTH}, spin="constant")
    tests["L_tot"] = np.round(true["L_tot"].to_numpy() + rng.normal(0, SD_L_TOT, N_TESTS), 2)
    t_ps = true["T_ps"].to_numpy() + rng.normal(0, SD_T_PS, N_TESTS)
    tests["T_ps"] = np.where(M_ch > 0, np.round(t_ps, 3), np.nan)   # empty: not observed
    return tests


if __name__ == "__main__":
    out = Path(__file__).with_name("synthetic_tests.csv")
    make().to_csv(out, index=False)
    print(f"wrote {out}")
