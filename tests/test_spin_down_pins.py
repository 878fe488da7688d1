"""spin_down's own choices (docs/mutation.md, target ``numerics``): the tier taken from
the state where the coast starts, rows without a tier on the last one, and
spin_down_is_smooth's arguments.  ``tests/test_fast_paths.py`` checks the numbers
against RK4, from the entry; these start part-way, where the entry's tier is not the
state's.
"""
from __future__ import annotations

import numpy as np

from spart_uq.numerics import kernels
from spart_uq.numerics.rows import State
from test_fast_paths import wide_rows
from spart_uq.numerics.spin_down import SPIN_TIERS, spin_down, spin_down_is_smooth, spin_down_tier


def rows(seed=7, n=400):
    """Wide random rows around the nominal SPART, as test_fast_paths' spin-down tests use."""
    return wide_rows(seed, n)


def part_way(P):
    n = len(P.F0)
    return State(P.V_ent * 0.7, np.full(n, 0.3), np.full(n, 2.0), P.omega0 * 0.4)


def test_tier_is_taken_from_the_state_where_the_coast_starts():
    P = rows()
    st = part_way(P)
    from_state = spin_down_tier(P, P.M0, -np.inf, st.V, st.omega)
    from_entry = spin_down_tier(P, P.M0, -np.inf)
    assert (from_state != from_entry).any()          # the two choices differ on some rows
    # the start given is the one the kernel sees; without one, the entry
    np.testing.assert_array_equal(from_state, kernels.spin_tier(P, P.M0, -np.inf, st.V, st.omega))
    np.testing.assert_array_equal(from_entry,
                                  kernels.spin_tier(P, P.M0, -np.inf, P.V_ent, P.omega0))
    np.testing.assert_array_equal(np.stack(spin_down(P, P.M0, st)),
                                  np.stack(spin_down(P, P.M0, st, from_state)))
    assert not np.array_equal(np.stack(spin_down(P, P.M0, st)),
                              np.stack(spin_down(P, P.M0, st, from_entry)))


def test_rows_without_a_tier_take_the_last():
    P = rows()
    st = part_way(P)
    n = len(P.F0)
    tier = np.where(np.arange(n) % 3 == 0, -1, 0).astype(np.int8)
    last = np.where(tier < 0, len(SPIN_TIERS) - 1, tier)
    np.testing.assert_array_equal(np.stack(spin_down(P, P.M0, st, tier)),
                                  np.stack(spin_down(P, P.M0, st, last)))
    assert not np.array_equal(np.stack(spin_down(P, P.M0, st, tier)),
                              np.stack(spin_down(P, P.M0, st, np.zeros(n, np.int8))))


def test_smooth_is_any_tier_with_the_given_start():
    P = rows()
    st = part_way(P)
    V_stop = P.V_opt
    tier = spin_down_tier(P, P.M0, V_stop, st.V, st.omega)
    assert {-1, 0} <= set(np.unique(tier))
    smooth = spin_down_is_smooth(P, P.M0, V_stop, st.V, st.omega)
    np.testing.assert_array_equal(smooth, tier >= 0)
    assert not np.array_equal(smooth, spin_down_is_smooth(P, P.M0, V_stop))
