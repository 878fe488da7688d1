"""The dynamic spin-down's numbers, pinned: tier, entry spin-down and the collocations
from a mid-coast state, on wide rows, by numba and by numpy.

The stored digests are of the numbers the numpy implementation gave before the
spin-down became one per-row definition (_spin_kernel_gen.py) for both paths:
the move changed no bit.  Where this test fails, the spin-down's numbers moved.
"""
from __future__ import annotations

import hashlib

import numpy as np
import pytest

from spart_uq.numerics import kernels
from spart_uq.numerics.rows import State
from spart_uq.numerics.spin_down import SPIN_TIERS, _spin_down, spin_down_tier
from test_kernels import rows

PINNED = {
    "tier": "4be4bd69915ba64d27fa35f03dbac833",
    "entry": "63add2efa69f893bed9e62507fc25c7a",
    "collocation_5_2": "2457337def3813edcdc8e292fe28597e",
    "collocation_6_3": "6080a572d4dadad97155f5d1d235ffef",
    "tier_mid_coast": "5d800f11c1555eab986aa36e84f8d476",
}


def digest(a):
    a = np.asarray(a)
    if a.dtype.kind == "f":
        a = np.where(np.isfinite(a), a, -1.0)    # NaN's payload is not a number
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:32]


def numbers():
    P = rows(11, 60_000)
    n = P.F0.shape[0]
    rng = np.random.default_rng(3)
    st = State(P.V_ent * 0.9, rng.uniform(0, 1, n), rng.uniform(0, 5, n), P.omega0 * 0.7)
    with np.errstate(all="ignore"):
        tier, V, x = kernels.spin_down_at_entry(P)
        used = (P.omega0 <= 0) | (tier >= 0)
        out = {"tier": tier, "entry": np.stack([V[used], x[used]]),
               "tier_mid_coast": spin_down_tier(P, P.M0, -np.inf, st.V, st.omega)}
        for nodes, sweeps, *_ in SPIN_TIERS:
            out[f"collocation_{nodes}_{sweeps}"] = np.stack(
                _spin_down(P, P.M0 * 0.95, st, nodes, sweeps))
    return {k: digest(v) for k, v in out.items()}


@pytest.mark.slow   # 60,000 wide rows, both paths
@pytest.mark.parametrize("use_numba", [True, False])
def test_spin_down_numbers_are_pinned(use_numba, monkeypatch):
    monkeypatch.setattr(kernels, "USE_NUMBA", use_numba)
    assert kernels.available() is use_numba
    assert numbers() == PINNED
