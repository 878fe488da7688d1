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
    """
    from SALib.sample import sobol as salib_sobol
    problem = unit_problem(names)
    if groups is not None:
        problem["groups"] = list(groups)

    def one(r):
        key = (_SOBOL,) if r == 0 else (_SOBOL, r)
        return salib_sobol.sample(problem, N, calc_second_order=second_order,
                                  scramble=True, seed=_int_seed(seed, *key))
    if replicates == 1:
        return one(0)
    return np.concatenate([one(r) for r in range(replicates)])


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
