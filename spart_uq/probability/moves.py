"""The ensemble moves of a calibration's sampler ([calibration] moves), by name.

emcee moves one half of the walkers at a time while the other half is held
(its red-blue scheme); a move's proposal may use the held half.  Besides
emcee's own moves, two of ours: an independence move fitted to the held half
(the default, :func:`independence_move`) and a correct snooker update
(:func:`snooker_move`).  Every move draws from the sampler's own generator only,
so the chain stays seeded (:mod:`.mcmc`).
"""
from __future__ import annotations

import numpy as np

#: The ensemble moves a calibration may use ([calibration] moves), by name.
MOVES = ("independence", "de", "de-snooker", "stretch", "kde")


def make_moves(name):
    """emcee's moves for ``name`` of :data:`MOVES`.

    'independence' (:func:`independence_move`) proposes from a Student t fitted to
    the other half of the ensemble; 'de' is differential evolution (ter Braak
    2006; Nelson et al. 2013); 'de-snooker' mixes it half and half with the
    snooker update of ter Braak and Vrugt (2008) (:func:`snooker_move`);
    'stretch' is emcee's default, Goodman and Weare's stretch move; 'kde'
    proposes from a kernel density estimate of the other half.  Each draws only
    from the sampler's own generator, so the chain stays seeded.

    Raises ValueError naming the allowed values.
    """
    import emcee
    mv = emcee.moves
    table = {"independence": independence_move,
             "stretch": lambda: mv.StretchMove(),
             "de-snooker": lambda: [(mv.DEMove(), 0.5), (snooker_move(), 0.5)],
             "de": lambda: mv.DEMove(),
             "kde": lambda: mv.KDEMove()}
    if name not in table:
        raise ValueError(f"calibration.moves: must be one of {', '.join(MOVES)}; got {name!r}")
    return table[name]()


def independence_move(nu=5.0, scale=1.0):
    """An independence Metropolis-Hastings move for emcee, fitted to the ensemble.

    While one half of the walkers moves, the other half is held (emcee's red-blue
    scheme), so a proposal fitted to it is a fixed proposal for the moving half:
    each walker proposes a multivariate Student t draw (``nu`` degrees of
    freedom, the held half's mean and ``scale`` x its covariance), whatever its
    own position, with the Hastings factor log q(x) - log q(x').  Where the
    posterior is near to a (heavy-tailed) normal, one accepted proposal forgets
    the walker's past, and tau falls to tens of steps; where it is not, the
    acceptance falls and the convergence rule says so.  The held half needs more
    points than parameters for a covariance of full rank: a study's walkers are
    at least 2 (d + 2) with these moves.
    """
    from emcee.moves.red_blue import RedBlueMove

    class IndependenceMove(RedBlueMove):
        def get_proposal(self, s, c, random):
            c = np.concatenate(c, axis=0)
            ns, d = s.shape
            m = c.mean(axis=0)
            cov = np.cov(c.T).reshape(d, d) * scale**2
            try:
                L = np.linalg.cholesky(cov + 1e-12 * np.trace(cov) / d * np.eye(d))
            except np.linalg.LinAlgError:  # a collapsed half: stay (a valid, null move)
                return s.copy(), np.zeros(ns)
            e = random.randn(ns, d)
            g = random.chisquare(nu, size=ns)
            q = m + (e @ L.T) / np.sqrt(g / nu)[:, None]

            def log_q(x):
                y = np.linalg.solve(L, (x - m).T).T
                return -0.5 * (nu + d) * np.log1p((y * y).sum(axis=1) / nu)
            return q, log_q(s) - log_q(q)

    return IndependenceMove()


def snooker_move(gamma=1.7):
    """ter Braak and Vrugt's (2008) snooker update as an emcee move, vectorised.

    For each walker x of the half being moved, three distinct walkers z, z1, z2
    of the other half are drawn; x moves along the line through z by gamma times
    the projection of z1 - z2 on it, with the Hastings factor
    (d - 1) log(|x' - z| / |x - z|).  emcee 3.1.6's own DESnookerMove does not
    normalise that direction and halves the factor (fixed upstream in emcee's
    pull request 531, not released), and it splits the ensemble in four, which
    costs four model calls a step instead of two.
    """
    from emcee.moves.red_blue import RedBlueMove

    class SnookerMove(RedBlueMove):
        def get_proposal(self, s, c, random):
            c = np.concatenate(c, axis=0)
            ns, d = s.shape
            pick = np.argsort(random.rand(ns, c.shape[0]), axis=1)[:, :3]
            z, z1, z2 = c[pick[:, 0]], c[pick[:, 1]], c[pick[:, 2]]
            delta = s - z
            norm = np.linalg.norm(delta, axis=1)
            u = delta / norm[:, None]
            q = s + u * (gamma * np.sum(u * (z1 - z2), axis=1))[:, None]
            return q, (d - 1.0) * (np.log(np.linalg.norm(q - z, axis=1)) - np.log(norm))

    return SnookerMove()
