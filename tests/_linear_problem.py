"""The linear test problem of the calibration tests, y = t0 + t1 x + N(0, noise^2).

Its log posterior is vectorised over rows of parameters, as the sampler and the
importance check call it, and its exact answers are known: the conjugate
posterior under normal priors, and the least-squares fit where the priors are
flat over the likelihood.  The defaults are the sampler tests' problem.
"""
from __future__ import annotations

import numpy as np

from spart_uq.probability import calibration as cal
from spart_uq.probability.distributions import make_distribution as md

X = np.linspace(-1.0, 1.0, 8)   # the design
NOISE = 0.5
PRIOR = (md("t0", {"dist": "normal", "mean": 0.0, "sd": 2.0}),
         md("t1", {"dist": "normal", "mean": 1.0, "sd": 2.0}))


class Linear:
    """log p(t | y) of y = t0 + t1 x + N(0, noise^2), with its log prior."""

    def __init__(self, y, x=X, noise=NOISE, prior=PRIOR):
        self.y, self.x, self.noise, self.prior = y, x, noise, prior

    def log_prior(self, t):
        t = np.atleast_2d(t)
        return sum(cal.log_prior(p, t[:, j]) for j, p in enumerate(self.prior))

    def __call__(self, t):
        t = np.atleast_2d(t)
        r = (self.y[None, :] - t[:, :1] - t[:, 1:] * self.x[None, :]) / self.noise
        return self.log_prior(t) - 0.5 * (r * r).sum(axis=1)

    def _design(self):
        return np.column_stack([np.ones_like(self.x), self.x])

    def exact(self):
        """The conjugate posterior under normal priors: (mean (2,), cov (2, 2))."""
        mean, sd = (np.array([p.params[k] for p in self.prior]) for k in (0, 1))
        A = self._design()
        cov = np.linalg.inv(A.T @ A / self.noise**2 + np.diag(1.0 / sd**2))
        return cov @ (A.T @ self.y / self.noise**2 + mean / sd**2), cov

    def least_squares(self):
        """(mean, cov) of the likelihood: the posterior where the priors are flat
        over it."""
        A = self._design()
        return (np.linalg.solve(A.T @ A, A.T @ self.y),
                np.linalg.inv(A.T @ A) * self.noise**2)
