"""Given-data sensitivity indices: any sample of inputs and outputs, independent or not.

Wrappers of SALib's estimators that need no special design, so that they can
reuse the runs of a Monte Carlo study, including one with dependent inputs:

- ``delta``: Borgonovo's moment-independent delta [1] with Plischke et al.'s
  bias-reduced given-data estimator [2] (SALib.analyze.delta, its
  ``delta_balanced``), with bootstrap intervals;
- ``pawn``: PAWN [3] (SALib.analyze.pawn): the median over ``S`` conditioning
  slices of the Kolmogorov-Smirnov distance between the conditional and the
  unconditional output CDF (index ``PAWN``), and its maximum (``PAWN_max``);
- ``rbd_fast``: the first-order index S1 of RBD-FAST [4] (SALib.analyze.rbd_fast),
  which reorders the given sample along each input.

Under dependence these indices measure how much knowing one input (with what
it says about the inputs correlated with it) changes the output; they are not
shares of a variance that sum to one.

SALib's delta and pawn seed the global NumPy state (``np.random.seed``), and
delta changes the global warning filters and prints notices; the state and the
filters are restored after the call and the notices dropped.

References
----------
.. [1] Borgonovo, E. (2007). A new uncertainty importance measure. Reliability
   Engineering & System Safety 92(6), 771-784. doi:10.1016/j.ress.2006.04.015
.. [2] Plischke, E., Borgonovo, E. and Smith, C. L. (2013). Global sensitivity
   measures from given data. European Journal of Operational Research 226(3),
   536-550. doi:10.1016/j.ejor.2012.11.047
.. [3] Pianosi, F. and Wagener, T. (2015). A simple and efficient method for
   global sensitivity analysis based on cumulative distribution functions.
   Environmental Modelling & Software 67, 1-11. doi:10.1016/j.envsoft.2015.01.004
.. [4] Tarantola, S., Gatelli, D. and Mara, T. A. (2006). Random balance
   designs for the estimation of first order global sensitivity indices.
   Reliability Engineering & System Safety 91(6), 717-727.
   doi:10.1016/j.ress.2005.06.003
"""
from __future__ import annotations

import contextlib
import io
import threading
import warnings

import numpy as np
import pandas as pd

METHODS = ("delta", "pawn", "rbd_fast")
COLUMNS = ["output", "parameter", "parameter_2", "index", "value", "conf"]


_SALIB = threading.Lock()   # one SALib call at a time: its side effects are the process's


@contextlib.contextmanager
def _salib_side_effects():
    """Restore the global NumPy random state and warning filters after a SALib call.

    Those, and the standard output redirected, are one for the whole process: a
    study's analyses may run in two threads at once (``studies.methods._common``),
    so the calls take turns."""
    with _SALIB:
        state = np.random.get_state()
        try:   # delta also prints notices from inside the computation
            with warnings.catch_warnings(record=True), \
                    contextlib.redirect_stdout(io.StringIO()):
                warnings.simplefilter("ignore")
                yield
        finally:
            np.random.set_state(state)


def given_data_indices(names, X, Y, *, output, methods=METHODS, num_resamples=20,
                       conf_level=0.95, slices=10, seed):
    """Given-data indices of one output, as a tidy table.

    Parameters
    ----------
    names : sequence of str (d,)
    X : array_like (n, d)
        Input values of the runs, any units (the estimators use ranks or classes).
    Y : array_like (n,)
        The output of each run; must be finite.
    output : str
        Name of the output, for the table.
    methods : sequence of {'delta', 'pawn', 'rbd_fast'}
    num_resamples : int
        Bootstrap resamples of delta's and RBD-FAST's intervals (>= 2).
    conf_level : float in (0, 1)
    slices : int
        PAWN's conditioning slices S, and RBD-FAST's harmonics M.
    seed : numpy.random.Generator or int
        Source of the positive integer seeds handed to SALib.

    Returns
    -------
    DataFrame with columns output, parameter, parameter_2 (None), index
    ('delta', 'PAWN', 'PAWN_max', 'S1_RBD'), value [-], conf [-] (half-width
    at ``conf_level``; NaN for PAWN, which has none).
    """
    X, Y = np.asarray(X, float), np.asarray(Y, float)
    names = list(names)
    if X.ndim != 2 or X.shape != (Y.shape[0], len(names)) or Y.ndim != 1:
        raise ValueError(f"X must be (n, {len(names)}) and Y (n,); got {X.shape} and {Y.shape}")
    if not np.isfinite(Y).all():
        raise ValueError(f"output {output!r}: {int((~np.isfinite(Y)).sum())} values are NaN or "
                         "infinite; given-data indices need a finite output for every run")
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"methods: unknown {m!r}; allowed: {', '.join(METHODS)}")
    rng = np.random.default_rng(seed)
    problem = {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}
    rows = []
    for m in methods:
        sub_seed = int(rng.integers(1, 2**31 - 1))   # never 0: SALib's `if seed:` skips it
        with _salib_side_effects():
            rows += _ESTIMATORS[m](problem, X, Y, num_resamples, conf_level, slices, sub_seed)
    df = pd.DataFrame(rows, columns=COLUMNS[1:])
    df.insert(0, "output", output)
    return df


def _delta(problem, X, Y, num_resamples, conf_level, slices, seed):
    from SALib.analyze import delta
    r = delta.analyze(problem, X, Y, num_resamples=num_resamples, conf_level=conf_level,
                      seed=seed, method="delta")
    return [(n, None, "delta", float(v), float(c)) for n, v, c in
            zip(problem["names"], r["delta_balanced"], r["delta_balanced_conf"])]


def _pawn(problem, X, Y, num_resamples, conf_level, slices, seed):
    from SALib.analyze import pawn
    r = pawn.analyze(problem, X, Y, S=slices, seed=seed)
    return ([(n, None, "PAWN", float(v), np.nan) for n, v in zip(problem["names"], r["median"])]
            + [(n, None, "PAWN_max", float(v), np.nan)
               for n, v in zip(problem["names"], r["maximum"])])


def _rbd_fast(problem, X, Y, num_resamples, conf_level, slices, seed):
    from SALib.analyze import rbd_fast
    r = rbd_fast.analyze(problem, X, Y, M=slices, num_resamples=num_resamples,
                         conf_level=conf_level, seed=seed)
    return [(n, None, "S1_RBD", float(v), float(c)) for n, v, c in
            zip(problem["names"], r["S1"], r["S1_conf"])]


_ESTIMATORS = {"delta": _delta, "pawn": _pawn, "rbd_fast": _rbd_fast}
