"""Input distributions of a study: the five SALib supports, mapped from the unit cube.

Samplers (SALib's Sobol' and Morris designs, random and Latin hypercube)
draw points u in [0, 1)^d; :meth:`Distribution.ppf` maps each column to its
distribution.  The same transform is used for every method, so a sample can
be re-analysed with SALib on the unit cube (``u_`` columns of samples.parquet).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Distribution name -> its parameters, in the order SALib's ``bounds`` take them.
PARAMETERS = {
    "uniform": ("low", "high"),
    "triangular": ("low", "mode", "high"),
    "normal": ("mean", "sd"),
    "truncnorm": ("mean", "sd", "low", "high"),
    "lognormal": ("mu", "sigma"),   # ln X ~ Normal(mu, sigma)
}
#: SALib's code for each distribution.
SALIB_NAME = {"uniform": "unif", "triangular": "triang", "normal": "norm",
              "truncnorm": "truncnorm", "lognormal": "lognorm"}
_EDGE = 1e-12  # u is kept in [EDGE, 1 - EDGE] so that unbounded tails stay finite


@dataclass(frozen=True)
class Distribution:
    """One uncertain input: ``name`` of :data:`PARAMETERS` and its parameter values."""

    name: str
    params: tuple

    @property
    def bounded(self):
        return self.name in ("uniform", "triangular", "truncnorm")

    def ppf(self, u):
        """Quantile function: (n,) unit values -> (n,) input values."""
        u = np.clip(np.asarray(u, dtype=float), _EDGE, 1.0 - _EDGE)
        p = dict(zip(PARAMETERS[self.name], self.params))
        if self.name == "uniform":
            return p["low"] + u * (p["high"] - p["low"])
        from scipy import stats  # only the non-uniform laws need it
        if self.name == "triangular":
            width = p["high"] - p["low"]
            return stats.triang.ppf(u, (p["mode"] - p["low"]) / width, p["low"], width)
        if self.name == "normal":
            return p["mean"] + p["sd"] * stats.norm.ppf(u)
        if self.name == "truncnorm":
            a, b = (p["low"] - p["mean"]) / p["sd"], (p["high"] - p["mean"]) / p["sd"]
            return stats.truncnorm.ppf(u, a, b, loc=p["mean"], scale=p["sd"])
        return np.exp(p["mu"] + p["sigma"] * stats.norm.ppf(u))

    def salib(self):
        """(dist, bounds) in SALib's problem convention, for the report."""
        p = dict(zip(PARAMETERS[self.name], self.params))
        if self.name == "triangular":
            width = p["high"] - p["low"]
            return "triang", [p["low"], p["high"], (p["mode"] - p["low"]) / width]
        if self.name == "truncnorm":
            return "truncnorm", [p["low"], p["high"], p["mean"], p["sd"]]
        return SALIB_NAME[self.name], list(self.params)

    def describe(self):
        return f"{self.name}(" + ", ".join(
            f"{k}={v:g}" for k, v in zip(PARAMETERS[self.name], self.params)) + ")"


def make_distribution(field, spec):
    """Build a :class:`Distribution` from a mapping like ``{"dist": "uniform", "low": 1, ...}``.

    ``field`` names the input in error messages.  Raises ValueError/TypeError
    for an unknown distribution, a missing or extra parameter, a non-number,
    low >= high, a mode outside [low, high], or sd/sigma <= 0.
    """
    if not isinstance(spec, dict):
        raise TypeError(f"{field}: must be a table with 'dist' and its parameters")
    name = spec.get("dist")
    if name not in PARAMETERS:
        raise ValueError(f"{field}.dist: unknown distribution {name!r}; allowed: "
                         f"{', '.join(PARAMETERS)}")
    want = PARAMETERS[name]
    extra = sorted(set(spec) - set(want) - {"dist", "why"})
    if extra:
        raise ValueError(f"{field}.{extra[0]}: unknown key for {name}; allowed: {', '.join(want)}")
    values = []
    for key in want:
        if key not in spec:
            raise ValueError(f"{field}.{key}: missing; {name} needs {', '.join(want)}")
        v = spec[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise TypeError(f"{field}.{key}: must be a finite number; got {v!r}")
        values.append(float(v))
    p = dict(zip(want, values))
    if "low" in p and not p["low"] < p["high"]:
        raise ValueError(f"{field}: low must be < high; got low={p['low']:g}, high={p['high']:g}")
    if "mode" in p and not p["low"] <= p["mode"] <= p["high"]:
        raise ValueError(f"{field}.mode: must lie in [low, high]; got {p['mode']:g}")
    for key in ("sd", "sigma"):
        if key in p and not p[key] > 0:
            raise ValueError(f"{field}.{key}: must be > 0; got {p[key]:g}")
    return Distribution(name, tuple(values))
