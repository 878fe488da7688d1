"""Events of a study file: 0/1 outputs defined by an output and an interval.

``[events.NAME]`` with ``output`` and ``min`` and/or ``max`` (inclusive)
defines the output NAME, 1 where min <= output <= max and 0 elsewhere (NaN
where the output has no value), e.g. ``output = "G"``, ``min = 0.08``,
``max = 0.10`` (the paper's band) or ``output = "L_tot"``, ``max = 120.0``
(falling short of 120 m).  Any method can name an event in
``study.outputs``: its mean is the event's probability, its Sobol' indices
those of the probability (the variance of the indicator).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Event:
    """``min <= output <= max``; None for an open end."""

    name: str
    output: str
    min: float | None = None
    max: float | None = None

    def indicator(self, y):
        """(n,) float: 1.0 inside, 0.0 outside, NaN where ``y`` is NaN."""
        y = np.asarray(y, float)
        inside = np.ones(y.shape, bool)
        if self.min is not None:
            inside &= y >= self.min
        if self.max is not None:
            inside &= y <= self.max
        return np.where(np.isfinite(y), inside.astype(float), np.nan)

    def limit_state(self, y):
        """Signed distance to the event in the output's units: <= 0 inside, > 0 outside
        (the limit-state function of FORM and subset simulation when the event is the
        failure).  NaN where ``y`` is NaN."""
        y = np.asarray(y, float)
        lo = y - self.min if self.min is not None else np.inf
        hi = self.max - y if self.max is not None else np.inf
        return -np.minimum(lo, hi)

    def describe(self):
        if self.min is not None and self.max is not None:
            return f"{self.min:g} <= {self.output} <= {self.max:g}"
        if self.min is not None:
            return f"{self.output} >= {self.min:g}"
        return f"{self.output} <= {self.max:g}"

    def spec(self):
        """JSON data of the event, for fingerprints."""
        return [self.output, self.min, self.max]


def parse_events(raw, computed, names_taken):
    """The ``[events]`` table of a study file: name -> :class:`Event`, in file order.

    Parameters
    ----------
    raw : dict -- the TOML table ``events`` (one sub-table per event).
    computed : sequence of str -- the outputs the study computes (an event's
        ``output`` must be one of them).
    names_taken : sequence of str -- names an event may not take (the outputs).

    Raises ValueError/TypeError naming ``events.NAME.key``.
    """
    if not isinstance(raw, dict):
        raise TypeError("events: must be tables [events.NAME]")
    out = {}
    for name, t in raw.items():
        where = f"events.{name}"
        if not isinstance(t, dict):
            raise TypeError(f"{where}: must be a table with output, min and/or max")
        if not name or not all(c.isalnum() or c == "_" for c in name):
            raise ValueError(f"{where}: an event's name is letters, digits and '_'")
        if name in names_taken:
            raise ValueError(f"{where}: {name!r} is already an output's name")
        for k in t:
            if k not in ("output", "min", "max", "why"):
                raise ValueError(f"{where}.{k}: unknown key; allowed: output, min, max, why")
        out[name] = _event(name, t, where, computed)
    return out


def _event(name, t, where, computed):
    if "output" not in t:
        raise ValueError(f"{where}.output: missing; name the output the event is on")
    output = t["output"]
    if output not in computed:
        raise ValueError(f"{where}.output: {output!r} is not an output this study computes; "
                         f"allowed: {', '.join(computed)} (G, L_spin and L_twin need one of "
                         "them in study.outputs)")
    ends = {}
    for k in ("min", "max"):
        if k in t:
            v = t[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise TypeError(f"{where}.{k}: must be a finite number; got {v!r}")
            ends[k] = float(v)
    if not ends:
        raise ValueError(f"{where}: give min and/or max (inclusive)")
    if "min" in ends and "max" in ends and not ends["min"] <= ends["max"]:
        raise ValueError(f"{where}: min must be <= max; got min={ends['min']:g}, "
                         f"max={ends['max']:g}")
    return Event(name, output, ends.get("min"), ends.get("max"))
