"""emcee's ensemble sampler, seeded, checkpointed, run to convergence.

Its moves (:mod:`.moves`) are named by ``[calibration] moves``.

Every random number comes from child streams of the study seed: the start
(:func:`start_walkers`) from one, emcee's own RandomState (MT19937) from
another, so the same problem and seed give bitwise the same chain.  The chain
is run in segments of :data:`SEGMENT` steps; after each, the segment (its
positions, log-posteriors, acceptances and the generator's state) is written
atomically to the checkpoint folder, so a killed run resumes at its last
segment and the resumed chain equals an uninterrupted one
(tests/test_calibration_sampler.py).

The convergence rule, checked after every segment on the chain after burn-in
(the first ceil(3 tau_max) steps, at most half), for every parameter:
the kept chain is at least 50 tau long (emcee's integrated autocorrelation
time), the rank-normalised split R-hat (walkers as chains, arviz) is < 1.01 and
the bulk ESS >= ``target_ess``.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .moves import MOVES, independence_move, make_moves, snooker_move  # noqa: F401 (re-exported)

SEGMENT = 250         # steps between convergence checks and checkpoints
TAU_FACTOR = 50       # the chain must be this many autocorrelation times long
RHAT_MAX = 1.01
BURN_TAUS = 3         # burn-in, in autocorrelation times
_PURPOSE = 16         # spawn key shared with calibration.py
_START, _EMCEE = 0, 1  # child streams


@dataclass
class Chain:
    """A finished (or stopped) run: (steps, walkers, d) positions and what was decided.

    ``diagnostics`` is a table per parameter (tau, r_hat, ess_bulk, ess_tail,
    mcse_mean, mcse_sd) on the kept chain, positions[burn:].
    """

    names: tuple
    positions: np.ndarray
    log_prob: np.ndarray
    accepted: np.ndarray   # (walkers,) accepted proposals over the whole chain
    burn: int
    converged: bool
    diagnostics: pd.DataFrame
    resumed_at: int = 0    # steps read back from the checkpoint
    coords: np.ndarray | None = None  # the sampler's own coordinates, where not positions

    @property
    def steps(self):
        return self.positions.shape[0]

    @property
    def acceptance(self):
        return float(self.accepted.mean() / max(self.steps, 1))


# -- the start -------------------------------------------------------------------------

def start_walkers(logpost, priors, walkers, *, seed, candidates=None):
    """(walkers, d) starting positions around the posterior mode.

    The best of ``candidates`` prior draws is polished by L-BFGS-B in units of
    the prior's spread, with central-difference gradients made in one
    vectorised call; the walkers are drawn from the Laplace approximation there
    (its Hessian, also one call), each direction's variance capped at the prior's.
    Starting near the posterior keeps the burn-in short; a second mode far from
    this one would be missed, which the importance-sampling check exposes.

    Raises ValueError where no prior draw has a finite posterior density.
    """
    from scipy.optimize import minimize
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_PURPOSE, _START)))
    d = len(priors)
    center = np.array([p.ppf([0.5])[0] for p in priors])
    scale = np.array([(p.ppf([0.8413])[0] - p.ppf([0.1587])[0]) / 2 for p in priors])
    x_of = lambda z: center + scale * z  # noqa: E731
    n_c = candidates or max(2048, 64 * walkers)
    u = rng.random((n_c, d))
    x = np.column_stack([p.ppf(u[:, j]) for j, p in enumerate(priors)])
    lp = _blocks(logpost, x)
    if not np.isfinite(lp).any():
        raise ValueError(f"inputs: none of {n_c} draws of the priors gives a finite "
                         "likelihood (every model run failed or left a range); check the "
                         "priors, the data and the measurement errors")
    z0 = (x[np.argmax(lp)] - center) / scale
    h = 1e-4
    bounds = [((lo - c) / s + 2 * h, (hi - c) / s - 2 * h)
              for (lo, hi), c, s in zip((_support(p) for p in priors), center, scale)]

    def f(z):
        pts = np.vstack([z, z + h * np.eye(d), z - h * np.eye(d)])
        v = -logpost(x_of(pts))
        if not np.isfinite(v[0]):
            return 1e300, np.zeros(d)
        g = (v[1:d + 1] - v[d + 1:]) / (2 * h)
        return v[0], np.where(np.isfinite(g), g, 0.0)
    res = minimize(f, z0, jac=True, method="L-BFGS-B", bounds=bounds,
                   options={"maxiter": 200})
    z_map = res.x if res.fun < -lp.max() else z0
    cov = _laplace_cov(logpost, x_of, z_map, d)
    return _draw_ball(logpost, x_of, z_map, cov, walkers, rng)


def _support(p):
    from .calibration import support
    return support(p)


def _blocks(logpost, x, rows=4096):
    return np.concatenate([logpost(x[i:i + rows]) for i in range(0, len(x), rows)])


def _laplace_cov(logpost, x_of, z, d, h=1e-3):
    """Covariance (in prior-spread units) of the Laplace approximation at z: the
    inverse Hessian of -log p, each eigen-direction's variance capped at 1."""
    E = np.eye(d) * h
    pts = [z]
    for i in range(d):
        for j in range(d):
            pts += [z + E[i] + E[j], z + E[i] - E[j], z - E[i] + E[j], z - E[i] - E[j]]
    with np.errstate(invalid="ignore"):  # inf - inf where a step leaves a support
        v = -logpost(x_of(np.array(pts)))
        H = np.empty((d, d))
        for k, (i, j) in enumerate((i, j) for i in range(d) for j in range(d)):
            pp, pm, mp, mm = v[1 + 4 * k: 5 + 4 * k]
            H[i, j] = (pp - pm - mp + mm) / (4 * h * h)
    bad = ~np.isfinite(H).all(axis=1)  # a step left a support: the prior's spread there
    H[bad, :], H[:, bad] = 0.0, 0.0
    H[bad, bad] = 1.0
    lam, V = np.linalg.eigh((H + H.T) / 2)
    return (V / np.maximum(lam, 1.0)) @ V.T


def _draw_ball(logpost, x_of, z, cov, walkers, rng):
    L = np.linalg.cholesky(cov + 1e-12 * np.eye(len(z)))
    out = np.empty((walkers, len(z)))
    todo, shrink = np.arange(walkers), 1.0
    for _ in range(50):  # redraw those that fall outside a support, shrinking the ball
        pts = x_of(z + shrink * rng.standard_normal((todo.size, len(z))) @ L.T)
        ok = np.isfinite(logpost(pts))
        out[todo[ok]] = pts[ok]
        todo = todo[~ok]
        if not todo.size:
            return out
        shrink *= 0.7
    raise ValueError("inputs: cannot place the walkers around the posterior mode inside "
                     "the priors' supports")


def emcee_random_state(seed):
    """The state of emcee's RandomState, from the study seed's child stream."""
    ss = np.random.SeedSequence(seed, spawn_key=(_PURPOSE, _EMCEE))
    return np.random.RandomState(np.random.MT19937(ss)).get_state()


# -- convergence -------------------------------------------------------------------------

def burn_in(positions):
    """Steps to discard: ceil(BURN_TAUS x the largest tau of the whole chain), at most half."""
    n = positions.shape[0]
    if n < 4:
        return 0
    tau = _tau(positions)
    return int(min(n // 2, np.ceil(BURN_TAUS * np.nanmax(tau))))


def _tau(positions):
    import emcee
    with np.errstate(invalid="ignore"):  # a walker not yet moved: NaN, never "converged"
        return emcee.autocorr.integrated_time(positions, c=5, tol=0, quiet=True)


def _arviz():
    import warnings
    with warnings.catch_warnings():  # arviz 0.23 announces its refactor on import
        warnings.simplefilter("ignore", FutureWarning)
        import arviz
    return arviz


def diagnose(names, positions, burn, target_ess, *, full=True):
    """(table, converged): tau, r_hat, ess_bulk, ess_tail, mcse_mean, mcse_sd per
    parameter on positions[burn:], and whether the convergence rule holds.

    With ``full=False`` the criteria are computed in order of cost (tau, then
    R-hat, then the rest) and the first that fails ends it, the later columns
    left NaN: the verdict is the same, and a long chain far from convergence
    is not ranked three times over at every check.
    """
    kept = positions[burn:]
    d = len(names)
    nan = np.full(d, np.nan)
    table = pd.DataFrame({"parameter": list(names), "tau": _tau(kept), "r_hat": nan,
                          "ess_bulk": nan, "ess_tail": nan, "mcse_mean": nan, "mcse_sd": nan})
    table["steps_over_tau"] = kept.shape[0] / table["tau"]
    if not full and not (table["steps_over_tau"] >= TAU_FACTOR).all():
        return table, False
    az = _arviz()
    ds = az.convert_to_dataset({k: kept[:, :, j].T for j, k in enumerate(names)})
    get = lambda f, **kw: f(ds, **kw).to_array().to_numpy()  # noqa: E731
    table["r_hat"] = get(az.rhat, method="rank")
    if not full and not (table["r_hat"] < RHAT_MAX).all():
        return table, False
    table["ess_bulk"] = get(az.ess, method="bulk")
    table["ess_tail"] = get(az.ess, method="tail")
    table["mcse_mean"] = get(az.mcse, method="mean")
    table["mcse_sd"] = _mcse_sd(kept)
    ok = ((table["steps_over_tau"] >= TAU_FACTOR) & (table["r_hat"] < RHAT_MAX)
          & (table["ess_bulk"] >= target_ess))
    return table, bool(ok.all())


# -- the run -------------------------------------------------------------------------------

def run_chain(logpost, names, initial, *, seed, max_steps, target_ess, folder=None,
              fingerprint=None, progress=True, desc="calibration", to_x=None, moves="stretch"):
    """Run emcee from ``initial`` until the convergence rule holds or ``max_steps``.

    Parameters
    ----------
    logpost : callable (m, d) -> (m,) -- e.g. :class:`~.calibration.LogPosterior`.
    names : sequence of str -- the d parameters.
    initial : (walkers, d) array, or a callable returning it -- starting positions
        (:func:`start_walkers`); a callable is not called when the chain resumes.
    seed : int -- the study seed (emcee's RandomState is a child stream of it).
    max_steps, target_ess : int -- see the module docstring.
    folder : path, optional -- checkpoint folder; its segments are resumed.
    fingerprint : dict, optional -- what the chain depends on; a folder holding
        another's chain raises :class:`CheckpointMismatch`.
    progress : bool -- a tqdm bar on stderr: steps, acceptance fraction, tau.
    to_x : callable, optional -- maps the sampler's coordinates (e.g. the normal
        scores of :class:`PriorTransform`) to the parameters: the diagnostics and
        the returned positions are in those; the checkpoint keeps the sampler's.
    moves : str or emcee moves -- a name of :data:`MOVES` (:func:`make_moves`), or
        emcee's own move objects.

    Returns
    -------
    Chain
    """
    to_x = to_x or (lambda z: z)
    import emcee
    store = Checkpoint(folder, fingerprint) if folder is not None else None
    pos, lp, acc, rstate = store.load() if store else (None, None, None, None)
    if pos is None:
        initial = initial() if callable(initial) else np.asarray(initial, float)
        walkers, d = initial.shape
        pos, lp = np.empty((0, walkers, d)), np.empty((0, walkers))
        acc, rstate = np.zeros(walkers), emcee_random_state(seed)
        state = emcee.State(initial, random_state=rstate)
    else:
        walkers, d = pos.shape[1:]
        state = emcee.State(pos[-1], log_prob=lp[-1], random_state=rstate)
    resumed = pos.shape[0]
    sampler = emcee.EnsembleSampler(walkers, d, logpost, vectorize=True,
                                    moves=make_moves(moves) if isinstance(moves, str) else moves)
    bar = _bar(progress, max_steps, resumed, desc)
    parts_pos, parts_lp = [pos], [lp]
    n = resumed
    converged, burn, table = (_check(names, to_x(pos), target_ess) if n
                              else (False, 0, None))
    try:
        while n < max_steps and not converged:
            k = min(SEGMENT - n % SEGMENT, max_steps - n)
            sampler.reset()
            for state in sampler.sample(state, iterations=k, store=True):
                bar.update(1)
            acc = acc + sampler.backend.accepted
            parts_pos.append(sampler.get_chain())
            parts_lp.append(sampler.get_log_prob())
            if store:
                store.save(n, parts_pos[-1], parts_lp[-1], sampler.backend.accepted,
                           state.random_state)
            n += k
            pos, lp = np.concatenate(parts_pos), np.concatenate(parts_lp)
            parts_pos, parts_lp = [pos], [lp]
            converged, burn, table = _check(names, to_x(pos), target_ess)
            bar.set_postfix(acc=f"{acc.mean() / n:.2f}", tau=f"{table['tau'].max():.0f}")
    finally:
        bar.close()
    x = to_x(pos)
    if n and not converged:  # the checks stopped at the first failed criterion
        table, _ = diagnose(names, x, burn, target_ess)
    return Chain(tuple(names), x, lp, acc, burn, converged, table, resumed,
                 None if x is pos else pos)


def _mcse_sd(kept):
    """Monte Carlo error of each sd: sd sqrt((kurtosis - 1) / (4 ESS)), the ESS of
    the squared deviations (arviz 0.23's mcse(method='sd') fails on numpy 2)."""
    az = _arviz()
    dev = kept - kept.mean(axis=(0, 1))
    sq = dev * dev
    var = sq.mean(axis=(0, 1))
    kurt = (sq * sq).mean(axis=(0, 1)) / var ** 2
    ess = np.array([az.ess(sq[:, :, j].T, method="mean") for j in range(kept.shape[2])])
    return np.sqrt(var) * np.sqrt(np.maximum(kurt - 1, 0) / (4 * ess))


def _check(names, pos, target_ess):
    burn = burn_in(pos)
    table, ok = diagnose(names, pos, burn, target_ess, full=False)
    return ok, burn, table


def _bar(progress, total, initial, desc):
    from tqdm.auto import tqdm
    return tqdm(total=total, initial=initial, desc=desc, unit="step", disable=not progress,
                leave=False)


class CheckpointMismatch(ValueError):
    """The checkpoint folder holds the chain of another calibration."""


class Checkpoint:
    """Segments of a chain on disk: ``manifest.json`` and ``segment-<first step>.npz``.

    Each segment is written to a temporary file and renamed into place, so a
    killed run leaves only whole segments; loading stops at the first missing or
    unreadable one, and the run goes on from there.
    """

    def __init__(self, folder, fingerprint):
        self.folder = Path(folder)
        self.fingerprint = json.loads(json.dumps(fingerprint or {}, default=str))
        self.sha = hashlib.sha256(json.dumps(self.fingerprint, sort_keys=True)
                                  .encode()).hexdigest()

    def load(self):
        """(positions, log_prob, accepted, random_state) of the stored steps, or Nones."""
        man = self.folder / "manifest.json"
        if not man.is_file():
            return None, None, None, None
        try:
            found = json.loads(man.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            found = None
        if not isinstance(found, dict) or found.get("sha256") != self.sha:
            raise CheckpointMismatch(f"{self.folder} holds the chain of another calibration "
                                     "(other data, priors, walkers, model or seed); use "
                                     "--fresh to start over or another --out")
        pos, lp, acc, rstate, n = [], [], None, None, 0
        while True:
            f = self.folder / f"segment-{n:08d}.npz"
            try:
                with np.load(f) as z:
                    seg = {k: z[k] for k in z.files}
            except (OSError, ValueError, KeyError, EOFError):
                break
            pos.append(seg["positions"])
            lp.append(seg["log_prob"])
            acc = seg["accepted"] if acc is None else acc + seg["accepted"]
            rstate = ("MT19937", seg["rs_key"], int(seg["rs_pos"]), int(seg["rs_gauss"]),
                      float(seg["rs_cached"]))
            n += seg["positions"].shape[0]
        if not pos:
            return None, None, None, None
        return np.concatenate(pos), np.concatenate(lp), acc, rstate

    def save(self, first, positions, log_prob, accepted, random_state):
        """Write one segment, steps first .. first + len(positions) - 1."""
        self.folder.mkdir(parents=True, exist_ok=True)
        man = self.folder / "manifest.json"
        if not man.is_file():
            _atomic(man, json.dumps({"sha256": self.sha, "fingerprint": self.fingerprint},
                                    indent=1).encode())
        _, key, p, g, c = random_state
        import io
        buf = io.BytesIO()
        np.savez(buf, positions=positions, log_prob=log_prob, accepted=accepted,
                 rs_key=np.asarray(key, np.uint32), rs_pos=p, rs_gauss=g, rs_cached=c)
        _atomic(self.folder / f"segment-{first:08d}.npz", buf.getvalue())


def _atomic(path, data):
    tmp = path.with_name(path.name + f".tmp-{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


# -- sampling in the priors' normal scores -----------------------------------------------

class PriorTransform:
    """The posterior in the priors' normal scores z_j = Phi^-1(F_j(x_j)), as a
    vectorised log density for emcee: log L(x(z)) + sum log phi(z_j).

    The change of variables is exact (the prior times the Jacobian of x(z) is the
    standard normal density), and it removes the priors' hard walls: a parameter
    the data do not inform is a plain N(0, 1) in z, and a uniform prior's edge is
    no longer a boundary the walkers keep proposing past.  The chain is stored in
    x (:meth:`to_x`).  ``logpost`` needs ``log_prior`` (:class:`~.calibration.LogPosterior`).
    """

    def __init__(self, logpost, priors):
        self.logpost, self.priors = logpost, tuple(priors)

    def to_x(self, z):
        """(..., d) normal scores -> (..., d) parameter values."""
        z = np.asarray(z, dtype=float)
        return np.stack([_from_score(p, z[..., j]) for j, p in enumerate(self.priors)],
                        axis=-1)

    def __call__(self, z):
        z = np.atleast_2d(np.asarray(z, dtype=float))
        x = self.to_x(z)
        if hasattr(self.logpost, "log_likelihood"):  # not log p - log prior: exact, cheaper
            ll = self.logpost.log_likelihood(x)
        else:
            with np.errstate(invalid="ignore"):
                ll = self.logpost(x) - self.logpost.log_prior(x)
        ll = np.where(np.isnan(ll), -np.inf, ll)
        return ll - 0.5 * (z * z).sum(axis=1)

    def log_prior(self, z):
        z = np.atleast_2d(z)
        return -0.5 * (z * z).sum(axis=1)

    def standard_priors(self):
        """N(0, 1) for each score, for :func:`start_walkers`."""
        from .distributions import Distribution
        return tuple(Distribution("normal", (0.0, 1.0)) for _ in self.priors)


def _from_score(dist, z):
    """x of normal score z for one prior: closed forms for the normal laws (no
    round trip through Phi and its inverse: ~50 us a call, twice a step), the
    quantile function of Phi(z) for the others."""
    from scipy.special import ndtr

    from .distributions import PARAMETERS
    p = dict(zip(PARAMETERS[dist.name], dist.params))
    if dist.name == "normal":
        return p["mean"] + p["sd"] * z
    if dist.name == "lognormal":
        return np.exp(p["mu"] + p["sigma"] * z)
    return dist.ppf(ndtr(z).ravel()).reshape(z.shape)
