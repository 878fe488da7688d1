"""Designs on the unit cube, from one root seed through numpy's SeedSequence.

SALib and scipy.stats.qmc are imported by the design functions that use them,
so that model-evaluating workers stay light.  Every random stream is a child
``SeedSequence(seed, spawn_key=(purpose, ...))`` so that the same study and
seed give the same points however the run is
split: plain Monte Carlo draws fixed blocks of :data:`MC_BLOCK` rows, each
from its own child stream, so any chunk of rows can be generated alone.
"""
from __future__ import annotations

import numpy as np

MC_BLOCK = 4096  # rows per independent Monte Carlo stream
_SOBOL, _MORRIS, _LHS, _MC, _BOOT = range(5)  # spawn keys of the streams


def child_seed(seed, *key):
    """The child SeedSequence of ``seed`` for a purpose ``key``."""
    return np.random.SeedSequence(seed, spawn_key=tuple(key))


def _int_seed(seed, *key):
    """A positive int for SALib/scipy seeds (never 0, which SALib mistreats)."""
    return int(child_seed(seed, *key).generate_state(1, np.uint32)[0]) | 1


def unit_problem(names):
    """A SALib problem on the unit cube for ``names``."""
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def sobol_design(names, N, *, second_order, seed, replicates=1, groups=None):
    """SALib's Saltelli/Sobol' design: (N (2d + 2), d) or (N (d + 2), d) unit points.

    ``replicates`` R > 1: R independently scrambled designs of N base points
    each, stacked, (R N (2d + 2), d) or (R N (d + 2), d).  The first is the
    design of R = 1.  ``groups`` (one group name per input, SALib's
    ``problem['groups']``): a group's columns move together, and d in the row
    counts is the number of groups.

    The points are those of ``SALib.sample.sobol.sample`` (scrambled, unit
    bounds), bit for bit (tests/test_sobol_design.py): scipy's scrambled
    Sobol' base sequence (:func:`~.sobol_sequence.scrambled_sobol`, its points
    without scipy.stats' import), crossed by whole-array selections where
    SALib loops in Python over every row and column: the parent makes the
    design before any worker can start, so that loop, and that import, were on
    every Sobol' study's critical path (``benchmarks/bench_design.py``).
    """
    from .sobol_sequence import scrambled_sobol
    members = _group_members(list(names), groups)

    def one(r):
        key = (_SOBOL,) if r == 0 else (_SOBOL, r)
        base = scrambled_sobol(2 * len(names), N, _int_seed(seed, *key))
        return _saltelli(base, members, second_order)
    if replicates == 1:
        return one(0)
    return np.concatenate([one(r) for r in range(replicates)])


def _group_members(names, groups):
    """(g, d) bool: row k marks the inputs that move with group k, the groups in
    their order of first appearance; one input per group without groups (as
    SALib, also where every input is in one group or each in its own)."""
    if not groups or list(groups) == names or len(set(groups)) == 1:
        return np.eye(len(names), dtype=bool)
    return np.array([[g == k for g in groups] for k in dict.fromkeys(groups)])


def _saltelli(base, members, second_order):
    """Saltelli's rows from a base sequence (N, 2d) = [A | B]: per base point A,
    A with group k's columns from B for each k, with second order B with group
    k's from A for each k, then B."""
    d = members.shape[1]
    A, B = base[:, :d], base[:, d:]
    blocks = [A, *(np.where(m, B, A) for m in members)]
    if second_order:
        blocks += [np.where(m, A, B) for m in members]
    blocks.append(B)
    return np.stack(blocks, axis=1).reshape(-1, d)


def morris_design(names, trajectories, *, levels, seed):
    """SALib's Morris design: (trajectories (d + 1), d) unit points on a ``levels`` grid."""
    from SALib.sample import morris as salib_morris
    return salib_morris.sample(unit_problem(names), trajectories, num_levels=levels,
                               seed=_int_seed(seed, _MORRIS))


def lhs_design(d, N, *, seed):
    """A Latin hypercube of N points in [0, 1)^d (scipy.stats.qmc)."""
    from scipy.stats import qmc
    rng = np.random.default_rng(child_seed(seed, _LHS))
    return qmc.LatinHypercube(d, seed=rng).random(N)


def random_rows(d, start, stop, *, seed):
    """Rows start..stop-1 of an endless plain Monte Carlo design in [0, 1)^d.

    Row i belongs to block i // MC_BLOCK, drawn from its own child stream, so
    the rows are the same whatever range is asked for.
    """
    first, last = start // MC_BLOCK, (stop - 1) // MC_BLOCK
    blocks = [np.random.default_rng(child_seed(seed, _MC, b)).random((MC_BLOCK, d))
              for b in range(first, last + 1)]
    rows = np.concatenate(blocks) if blocks else np.zeros((0, d))
    off = start - first * MC_BLOCK
    return rows[off:off + (stop - start)]


def bootstrap_rng(seed, *key):
    """Generator for bootstrap resampling of analysis ``key``."""
    return np.random.default_rng(child_seed(seed, _BOOT, *key))
