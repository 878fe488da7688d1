"""The accuracy contract's check, shared by test_accuracy and test_edge_regimes.

Every depth and time of ``simulate`` within 1e-6 (relative) of the solve_ivp
reference (DOP853, rtol 1e-11, event location), row by row.
"""
import pytest

from spart_uq import simulate
from spart_uq.numerics.reference import reference_mission

DEPTHS = ["L_in", "L_vopt", "L_ps", "L_v0", "L_tot", "T_ps"]


def check(points, spin, engine, **kw):
    """simulate(points, spin=, engine=, **kw) against the reference; returns its output."""
    out = simulate(points, spin=spin, engine=engine, **kw)
    for i in range(len(points)):
        ref = reference_mission(points.iloc[i].to_dict(), V_opt=out.V_opt.iloc[i], spin=spin,
                                engine=engine, gravity=kw.get("gravity", True))
        assert out.status.iloc[i] == "ok"
        for k in DEPTHS:
            assert out[k].iloc[i] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), (i, k)
    return out
