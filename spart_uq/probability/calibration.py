"""Bayesian calibration of simulate's inputs to penetration tests: the posterior.

A :class:`CalibrationProblem` holds the tests (per-test inputs and observed
outputs), the measurement errors and the priors; :class:`LogPosterior` turns an
(n_walkers, d) array of parameter values into their log-posteriors with ONE
vectorised :func:`~spart_uq.simulate` (or :func:`~spart_uq.spin_gain`, where G
is observed) call over n_walkers x n_tests rows.  A walker whose prior density
is 0, whose values leave an input's range, or one of whose tests has a status
other than 'ok' (or a non-finite output) gets -inf, and is counted.

The sampler is in :mod:`.mcmc`, the importance-sampling check in
:mod:`.importance`; :func:`posterior_rows` draws joint rows of a posterior
file for the forward studies.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.special import gammaln, ndtr

from .. import model
from ..numerics import INPUTS, OUTPUTS
from ..numerics.simulate import simulate_arrays
from .distributions import PARAMETERS, Distribution
from .gain import GAS_INPUTS, spin_gain

LIKELIHOODS = ("normal", "student_t")
SIGMA = "sigma_"  # prefix of a measurement error's name: sigma_<output>
#: Outputs that can be observed: every simulate column, and the spin gain G.
OBSERVABLE = tuple(OUTPUTS) + ("G",)
_LOG_2PI = np.log(2 * np.pi)
_PURPOSE = 16  # spawn key of the calibration's streams (sampling.py uses 0-4)


# -- priors ---------------------------------------------------------------------

def log_prior(dist: Distribution, x):
    """Log density of ``dist`` at x [1/unit of x], -inf outside its support.

    Closed forms (scipy's frozen laws cost ~50 us a call, twice per sampler
    step and parameter); tests/test_calibration.py checks them against scipy.
    """
    x = np.asarray(x, dtype=float)
    p = dict(zip(PARAMETERS[dist.name], dist.params))
    with np.errstate(divide="ignore", invalid="ignore"):
        if dist.name == "uniform":
            out = np.full(x.shape, -np.log(p["high"] - p["low"]))
        elif dist.name == "triangular":
            lo, c, hi = p["low"], p["mode"], p["high"]
            # at the mode the peak itself: (hi - x) / (hi - c) is 0/0 there when c == hi
            up = np.where(x < c, (x - lo) / (c - lo),
                          np.where(x > c, (hi - x) / (hi - c), 1.0))
            out = np.log(2 * np.clip(up, 0, None) / (hi - lo))
        elif dist.name in ("normal", "truncnorm"):
            z = (x - p["mean"]) / p["sd"]
            out = -0.5 * z * z - np.log(p["sd"]) - 0.5 * _LOG_2PI
            if dist.name == "truncnorm":
                out = out - np.log(_normal_mass(p))
        else:  # lognormal: ln X ~ Normal(mu, sigma)
            lx = np.log(np.where(x > 0, x, np.nan))
            z = (lx - p["mu"]) / p["sigma"]
            out = -0.5 * z * z - np.log(p["sigma"]) - 0.5 * _LOG_2PI - lx
            out = np.where(x > 0, out, -np.inf)
    lo, hi = support(dist)
    return np.where((x >= lo) & (x <= hi), out, -np.inf)


def _normal_mass(p):
    a, b = (p["low"] - p["mean"]) / p["sd"], (p["high"] - p["mean"]) / p["sd"]
    return ndtr(b) - ndtr(a)


def support(dist: Distribution):
    """(low, high) of the distribution's support (infinite for normal tails)."""
    p = dict(zip(PARAMETERS[dist.name], dist.params))
    if dist.bounded:
        return p["low"], p["high"]
    return (0.0 if dist.name == "lognormal" else -np.inf), np.inf


def prior_moments(dist: Distribution):
    """(mean, sd) of the prior, in the input's unit (scipy's frozen law)."""
    from scipy import stats
    p = dict(zip(PARAMETERS[dist.name], dist.params))
    if dist.name == "uniform":
        law = stats.uniform(p["low"], p["high"] - p["low"])
    elif dist.name == "triangular":
        w = p["high"] - p["low"]
        law = stats.triang((p["mode"] - p["low"]) / w, p["low"], w)
    elif dist.name == "normal":
        law = stats.norm(p["mean"], p["sd"])
    elif dist.name == "truncnorm":
        law = stats.truncnorm((p["low"] - p["mean"]) / p["sd"], (p["high"] - p["mean"]) / p["sd"],
                              p["mean"], p["sd"])
    else:
        law = stats.lognorm(p["sigma"], scale=np.exp(p["mu"]))
    return float(law.mean()), float(law.std())


# -- the problem -------------------------------------------------------------------

@dataclass(frozen=True)
class CalibrationProblem:
    """Tests, measurement errors and priors of one calibration.

    Attributes
    ----------
    names : tuple of str -- the calibrated parameters, in sampler order: inputs of
        simulate (or the gas inputs, with G), then unknown errors ``sigma_<output>``.
    priors : tuple of Distribution -- one per name.
    tests : dict of name -> (n_tests,) float -- inputs that differ between tests.
    fixed : dict of name -> float -- inputs shared by every test ([fixed]).
    observed : dict of output -> (n_tests,) float -- NaN where not observed [unit].
    sigma : dict of output -> (n_tests,) float or str -- known error [unit of the
        output] per test, or the name of its unknown parameter ``sigma_<output>``.
    likelihood : {'normal', 'student_t'}; nu : float -- Student's t degrees of freedom.
    model : dict -- simulate's options (spin, engine, v_opt, gravity).
    gain : dict or None -- spin_gain's options, used where G is observed.
    """

    names: tuple
    priors: tuple
    tests: dict
    fixed: dict
    observed: dict
    sigma: dict
    likelihood: str = "normal"
    nu: float = 4.0
    model: dict = field(default_factory=dict)
    gain: dict | None = None

    @property
    def n_tests(self):
        return len(next(iter(self.observed.values())))

    @property
    def model_names(self):
        return tuple(n for n in self.names if not n.startswith(SIGMA))


def make_problem(priors, tests, observed, sigma, *, fixed=None, likelihood="normal", nu=4.0,
                 model_options=None, gain=None):
    """A checked :class:`CalibrationProblem`.

    Parameters
    ----------
    priors : dict of name -> Distribution -- calibrated inputs and unknown errors.
    tests : dict of name -> (n,) array_like -- per-test inputs.
    observed : dict of output -> (n,) array_like -- NaN: not observed in that test.
    sigma : dict of output -> float, (n,) array_like, or 'sigma_<output>' (a prior).
    fixed, likelihood, nu, model_options, gain : see :class:`CalibrationProblem`.

    Raises
    ------
    ValueError, TypeError naming the field: an output that cannot be observed or
    has no data, a test with no observation, a non-positive or missing sigma, an
    input outside its range, a name both calibrated and given per test, too few tests.
    """
    fixed = dict(fixed or {})
    if likelihood not in LIKELIHOODS:
        raise ValueError(f"likelihood: must be one of {', '.join(LIKELIHOODS)}; "
                         f"got {likelihood!r}")
    if isinstance(nu, bool) or not isinstance(nu, (int, float)) or not nu > 0:
        raise ValueError(f"nu: must be a number > 0; got {nu!r}")
    obs = _observations(observed)
    n = len(next(iter(obs.values())))
    tests = _test_inputs(tests, n, priors, fixed)
    sig = {o: _sigma(o, sigma.get(o), obs[o], priors) for o in obs}
    for name in priors:
        if name.startswith(SIGMA) and name[len(SIGMA):] not in obs:
            raise ValueError(f"inputs.{name}: no observed output {name[len(SIGMA):]!r} "
                             "to be its measurement error")
        elif not name.startswith(SIGMA) and name not in INPUTS + GAS_INPUTS:
            raise ValueError(f"inputs.{name}: not an input of simulate")
    names = tuple(k for k in priors if not k.startswith(SIGMA)) + tuple(
        k for k in priors if k.startswith(SIGMA))
    if not names:
        raise ValueError("inputs: name at least one input to calibrate, e.g. [inputs.F0]")
    return CalibrationProblem(names, tuple(priors[k] for k in names), tests, fixed, obs, sig,
                              likelihood, float(nu), dict(model_options or {}),
                              dict(gain) if gain is not None else None)


def _observations(observed):
    if not observed:
        raise ValueError("study.outputs: name at least one observed output")
    obs = {}
    for o, v in observed.items():
        if o not in OBSERVABLE:
            raise ValueError(f"study.outputs: {o!r} cannot be observed; allowed: "
                             f"{', '.join(OBSERVABLE)}")
        a = np.asarray(v, dtype=float)
        if a.ndim != 1 or a.size == 0:
            raise ValueError("data: no tests (no data rows)")
        if not np.isfinite(a).any():
            raise ValueError(f"data.{o}: output {o!r} has no observation in any test; "
                             "give it a column with values or remove it from study.outputs")
        obs[o] = a
    lengths = {a.size for a in obs.values()}
    if len(lengths) > 1:
        raise ValueError(f"data: observed outputs have different lengths {sorted(lengths)}")
    seen = np.zeros(lengths.pop(), bool)
    for a in obs.values():
        seen |= np.isfinite(a)
    if not seen.all():
        raise ValueError(f"data: test {int(np.argmin(seen)) + 1} has no observation of "
                         f"{', '.join(obs)}; remove it or give a value")
    return obs


def _test_inputs(tests, n, priors, fixed):
    out = {}
    for k, v in tests.items():
        if k not in INPUTS + GAS_INPUTS:
            raise ValueError(f"data.{k}: not an input of simulate nor an observed output")
        if k in priors:
            raise ValueError(f"data.{k}: also a calibrated input [inputs.{k}]; an input is "
                             "measured per test or calibrated, not both")
        a = np.asarray(v, dtype=float)
        if a.shape != (n,) or not np.isfinite(a).all():
            raise ValueError(f"data.{k}: needs a finite number in each of the {n} tests")
        if k in model.BOUNDS:
            try:
                model._check_range(k, a)
            except ValueError as e:
                raise ValueError(f"data.{k}: test {_first_outside(k, a) + 1}: {e}") from None
        out[k] = a
    M0 = out.get("M0", fixed.get("M0", model.NOMINAL["M0"]))
    M_ch = out.get("M_ch", fixed.get("M_ch", model.NOMINAL["M_ch"]))
    bad = np.flatnonzero(np.broadcast_to(np.asarray(M_ch) >= np.asarray(M0), (n,)))
    if bad.size:
        raise ValueError(f"data.M_ch: test {bad[0] + 1}: M_ch must be below M0 "
                         "(the propellant is part of the mass)")
    return out


def _first_outside(k, a):
    lo, hi, lo_inc, hi_inc = model.BOUNDS[k]
    ok = ((a >= lo) if lo_inc else (a > lo)) & ((a <= hi) if hi_inc else (a < hi))
    return int(np.argmin(ok))


def _sigma(o, s, obs, priors):
    name, n = SIGMA + o, obs.size
    if name in priors:
        if s is not None and not isinstance(s, str):
            raise ValueError(f"data.{name}: given, and also [inputs.{name}]; give one")
        lo, _ = support(priors[name])
        if not lo >= 0:
            raise ValueError(f"inputs.{name}: a measurement error must be > 0; its prior "
                             f"{priors[name].describe()} reaches {lo:g}; use lognormal, "
                             "uniform or truncnorm on positive values")
        return name
    if s is None:
        raise ValueError(f"data.{name}: the measurement error of {o} is missing; give "
                         f"sigma_{o} in [data] (a number or a column) or [inputs.{name}]")
    a = np.broadcast_to(np.asarray(s, dtype=float), (n,)).copy()
    bad = np.isfinite(obs) & ~(np.isfinite(a) & (a > 0))  # only where it is observed
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"data.{name}: test {i + 1}: a measurement error must be a number "
                         f"> 0 [unit of {o}]; got {a[i]:g}")
    return np.where(np.isfinite(obs), a, 1.0)


# -- the posterior -------------------------------------------------------------------

def predict(problem: CalibrationProblem, theta):
    """The model's outputs for every parameter row and test, in one vectorised call.

    Parameters
    ----------
    problem : CalibrationProblem
    theta : (m, d) array -- parameter rows, columns in ``problem.names`` order
        (the sigma_ columns are not used here).

    Returns
    -------
    dict of output -> (m, n_tests) float [unit of the output], and ``ok``, an
    (m, n_tests) bool: the row's status (and the twin's, for G) is 'ok'.
    """
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    m, n = theta.shape[0], problem.n_tests
    inputs = dict(problem.fixed)
    inputs.update({k: np.tile(v, m) for k, v in problem.tests.items()})
    for j, k in enumerate(problem.names):
        if not k.startswith(SIGMA):
            inputs[k] = np.repeat(theta[:, j], n)
    if "V_ent" not in inputs:  # rows to broadcast against where nothing varies
        inputs["V_ent"] = np.full(m * n, model.NOMINAL["V_ent"])
    if problem.gain is not None and "G" in problem.observed:
        res = spin_gain(inputs, **problem.gain, **problem.model)
        ok = (res["status"].to_numpy() == "ok") & (res["twin_status"].to_numpy() == "ok")
        res = {k: res[k].to_numpy(float) for k in problem.observed}
    else:  # simulate's checks and numbers without its result table (2 calls a step)
        res = simulate_arrays({k: v for k, v in inputs.items() if k not in GAS_INPUTS},
                              **problem.model)
        ok = res["status"] == 0
    out = {o: res[o].reshape(m, n) for o in problem.observed}
    out["ok"] = ok.reshape(m, n)
    return out


def log_likelihood(problem: CalibrationProblem, theta, pred):
    """(m,) log-likelihood of the observed outputs given ``predict``'s values.

    Unobserved cells (NaN) are left out; a test whose row is not 'ok', or whose
    predicted value is not finite where it is observed, makes the row -inf.
    """
    theta = np.atleast_2d(theta)
    total = np.zeros(theta.shape[0])
    bad = np.zeros(theta.shape[0], bool)
    for o, y in problem.observed.items():
        seen = np.isfinite(y)
        s = problem.sigma[o]
        sd = theta[:, [problem.names.index(s)]] if isinstance(s, str) else s[None, :]
        r = (y[None, :] - pred[o]) / sd
        bad |= (~np.isfinite(r) | ~pred["ok"])[:, seen].any(axis=1)
        total += np.where(seen, _log_density(r, problem) - np.log(sd), 0.0).sum(axis=1)
    return np.where(bad, -np.inf, total)


def _log_density(r, problem):
    """Log density of a standardised residual r [-] under the likelihood."""
    if problem.likelihood == "normal":
        return -0.5 * r * r - 0.5 * _LOG_2PI
    nu = problem.nu
    return (gammaln((nu + 1) / 2) - gammaln(nu / 2) - 0.5 * np.log(nu * np.pi)
            - (nu + 1) / 2 * np.log1p(r * r / nu))


class LogPosterior:
    """The unnormalised log-posterior, vectorised over parameter rows (emcee's
    ``vectorize=True`` convention): (m, d) -> (m,).

    Counters (walker evaluations): ``n_evals``; ``n_outside`` (zero prior density
    or an input outside its range: no model run); ``n_failed`` (a test's row not
    'ok' or not finite); ``n_rows``, the model runs made.
    """

    def __init__(self, problem: CalibrationProblem):
        self.problem = problem
        self.n_evals = self.n_outside = self.n_failed = self.n_rows = 0

    def log_prior(self, theta):
        """(m,) sum of the priors' log densities; -inf outside a support or an input's range."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        lp = np.zeros(theta.shape[0])
        for j, (k, d) in enumerate(zip(self.problem.names, self.problem.priors)):
            lp += log_prior(d, theta[:, j])
            if k in model.BOUNDS:
                lo, hi, lo_inc, hi_inc = model.BOUNDS[k]
                x = theta[:, j]
                inside = ((x >= lo) if lo_inc else (x > lo)) & ((x <= hi) if hi_inc else (x < hi))
                lp[~inside] = -np.inf
        return lp

    def __call__(self, theta):
        ll, lp = self.likelihood_and_prior(theta)
        return lp + ll

    def log_likelihood(self, theta):
        """(m,) log-likelihood alone; -inf where the prior density is 0 or an input
        leaves its range (no model run there), as in the posterior."""
        return self.likelihood_and_prior(theta)[0]

    def likelihood_and_prior(self, theta):
        """((m,) log-likelihood, (m,) log-prior), counted as one evaluation."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        lp = self.log_prior(theta)
        live = np.isfinite(lp)
        ll = np.full(theta.shape[0], -np.inf)
        self.n_evals += theta.shape[0]
        self.n_outside += int((~live).sum())
        if live.any():
            sel = theta[live]
            ll[live] = log_likelihood(self.problem, sel, predict(self.problem, sel))
            self.n_rows += sel.shape[0] * self.problem.n_tests
            self.n_failed += int((~np.isfinite(ll[live])).sum())
        return ll, lp

    def counts(self):
        """The counters as a dict, for the report."""
        return {"walker evaluations": self.n_evals, "outside the prior or a range": self.n_outside,
                "failed model runs (status not ok)": self.n_failed, "model runs": self.n_rows}


# -- feeding forward -------------------------------------------------------------------

def posterior_rows(path, names, start, stop, *, seed):
    """Rows start..stop-1 of an endless seeded resampling of a posterior's joint draws.

    Draws are picked with replacement, so their correlation is kept.  Row i
    belongs to block i // 4096 with its own child stream of ``seed``, so any
    range can be drawn alone (as :func:`~.sampling.random_rows`), whatever the
    chunking.

    Parameters
    ----------
    path : str or Path -- a calibration's posterior.parquet.
    names : sequence of str -- its columns to return (calibrated inputs).
    start, stop : int -- row range.
    seed : int -- the forward study's seed.

    Returns
    -------
    (stop - start, len(names)) float array.

    Raises
    ------
    ValueError naming the file: unreadable, no draws, or a name it does not hold.
    """
    return resample_rows(read_posterior(path, names), start, stop, seed=seed)


def resample_rows(draws, start, stop, *, seed):
    """Rows start..stop-1 of the endless seeded resampling of ``draws`` (n_draws, k):
    :func:`posterior_rows` on an array already read."""
    block = 4096
    first, last = start // block, max(stop - 1, start) // block
    parts = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_PURPOSE, 9, b)))
             .integers(0, draws.shape[0], block) for b in range(first, last + 1)]
    idx = np.concatenate(parts)[start - first * block: stop - first * block]
    return draws[idx]


def read_posterior(path, names=None):
    """(n_draws, k) float array of ``names`` (default: every calibrated column) of a
    posterior.parquet; ValueError naming the file and the column where it cannot."""
    import pyarrow.parquet as pq
    try:
        schema = pq.read_schema(path)
    except (OSError, ValueError) as e:
        raise ValueError(f"posterior.file: cannot read {path}: {e}") from None
    cols = [c for c in schema.names if c not in ("walker", "step", "log_posterior")]
    names = list(cols if names is None else names)
    missing = [k for k in names if k not in cols]
    if missing:
        raise ValueError(f"posterior.file: {path} has no draws of {missing[0]!r}; it holds "
                         f"{', '.join(cols)}")
    data = pq.read_table(path, columns=names).to_pandas().to_numpy(float)
    if data.shape[0] == 0:
        raise ValueError(f"posterior.file: {path} holds no draws")
    return data
