"""Study files' dependent inputs: the ``[dependence]`` section and ``inputs.NAME.group``.

``[dependence]`` is a Gaussian copula over named inputs
(:mod:`spart_uq.probability.dependence`), given either as pairs::

    [dependence]
    spearman = { "F0,B" = 0.7 }

or as a full Spearman matrix over listed inputs::

    [dependence]
    names = ["F0", "B"]
    matrix = [[1.0, 0.7], [0.7, 1.0]]

``group = "soil"`` in ``[inputs.F0]`` and ``[inputs.B]`` makes a sobol study
estimate the indices of the group (SALib's ``groups``); an input without a group
is a group of its own.  Which methods accept what, and why, is in
:data:`DEPENDENCE` and :func:`parse`.
"""
from __future__ import annotations

import numpy as np

#: Methods that sample dependent inputs, and how: 'any' correlated inputs, or
#: 'within groups' (sobol: group indices stay valid only when the groups are
#: independent of each other).
DEPENDENCE = {"montecarlo": "any", "shapley": "any", "sobol": "within groups",
              "reliability": "any"}
#: Why the other methods refuse [dependence].
REFUSED = {
    "morris": "elementary effects move one input at a time on a grid of independent levels, "
              "which a copula would break",
    "table1": "it is deterministic and has no uncertain inputs",
}


def without_group(spec):
    """An input's table without its ``group`` key (the distribution's own keys)."""
    if isinstance(spec, dict) and "group" in spec:
        return {k: v for k, v in spec.items() if k != "group"}
    return spec


def choice_list(v, where, allowed):
    """A list of distinct names, each one of ``allowed`` (a list-typed method setting)."""
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise TypeError(f"{where}: must be a list of names from {', '.join(allowed)}; "
                        f"got {v!r}")
    for x in v:
        if x not in allowed:
            raise ValueError(f"{where}: unknown {x!r}; allowed: {', '.join(allowed)}")
    if len(set(v)) != len(v):
        raise ValueError(f"{where}: a name is listed twice; got {v!r}")
    return list(v)


def parse(raw, study):
    """The study's ``dependence`` (GaussianCopula or None) and ``groups``, checked.

    Raises ValueError/TypeError naming ``dependence.*`` or ``inputs.NAME.group``.
    """
    groups = _groups(raw.get("inputs", {}), study)
    dep = raw.get("dependence")
    if dep is None:
        return {"dependence": None, "groups": groups}
    if not isinstance(dep, dict):
        raise TypeError("dependence: must be a table [dependence]")
    if study.method not in DEPENDENCE:
        why = REFUSED.get(study.method, "it assumes independent inputs")
        raise ValueError(f"dependence: method {study.method!r} does not take dependent inputs: "
                         f"{why}; methods that do: "
                         + ", ".join(m + (" (within one group)" if DEPENDENCE[m] != "any" else "")
                                     for m in sorted(DEPENDENCE)))
    extra = sorted(set(dep) - {"spearman", "matrix", "names"})
    if extra:
        raise ValueError(f"dependence.{extra[0]}: unknown key; allowed: spearman, or matrix "
                         "with names")
    if "spearman" in dep and ("matrix" in dep or "names" in dep):
        raise ValueError("dependence: give 'spearman' pairs or 'matrix' with 'names', not both")
    from ..probability.dependence import make_copula
    copula = make_copula(study.names, spearman=dep.get("spearman"), matrix=dep.get("matrix"),
                         matrix_names=dep.get("names"))
    if DEPENDENCE[study.method] == "within groups":
        _within_groups(copula, groups, "spearman" in dep)
    return {"dependence": copula, "groups": groups}


def _groups(inputs, study):
    out = {}
    for name, spec in inputs.items():
        if not isinstance(spec, dict) or "group" not in spec:
            continue
        g = spec["group"]
        where = f"inputs.{name}.group"
        if not isinstance(g, str) or not g or not all(c.isalnum() or c in "-_." for c in g):
            raise ValueError(f"{where}: must be a name of letters, digits, '-', '_' or '.'; "
                             f"got {g!r}")
        if study.method != "sobol":
            raise ValueError(f"{where}: only a sobol study groups inputs (its indices of "
                             f"groups); study.method is {study.method!r}")
        if g in study.inputs and g != name:
            raise ValueError(f"{where}: {g!r} is the name of another input, which is a group "
                             "of its own; choose another group name")
        out[name] = g
    return out


def _within_groups(copula, groups, pairs_form):
    for a, b, _ in copula.pairs:
        ga, gb = groups.get(a), groups.get(b)
        if ga is None or ga != gb:
            where = f'dependence.spearman."{a},{b}"' if pairs_form else "dependence.matrix"
            raise ValueError(
                f"{where}: {a} (group {ga or 'none'}) and {b} (group {gb or 'none'}) are not in "
                "one group; a sobol study accepts [dependence] only between inputs of one "
                "group, because group indices stay valid only when the groups are "
                f'independent of each other; give both group = "...", or use method = '
                '"shapley"')


def nataf(g, dists, copula):
    """A limit state under the copula as one of independent standard normals u.

    The Nataf transform of a Gaussian copula: z = L u has the copula's normal
    scores, and x_j = F_j^-1(Phi(z_j)).  Returns ``(g_u, std)``: FORM and subset
    simulation map their u through ``std`` (standard normals, so x = u up to
    rounding) and ``g_u`` applies the transform and ``g``.
    """
    from ..probability.distributions import Distribution
    from ..probability.form import to_physical
    L = copula.chol

    def g_u(U):
        return g(to_physical(np.atleast_2d(U) @ L.T, dists))
    return g_u, [Distribution("normal", (0.0, 1.0))] * len(dists)


def nataf_point(res, dists, copula):
    """A FORM result of :func:`nataf` with its design point in physical units.

    beta, p_f, u_star and alpha stay in the independent normals u (alpha^2 is then
    the importance of u_j, which mixes the correlated inputs)."""
    from dataclasses import replace

    from ..probability.form import to_physical
    return replace(res, x_star=to_physical((res.u_star @ copula.chol.T)[None, :], dists)[0])


def factors(study):
    """The names the indices are of: the groups of a grouped sobol study, else the inputs."""
    if not study.groups:
        return list(study.names)
    return list(dict.fromkeys(study.groups.get(n, n) for n in study.names))


def salib_groups(study):
    """One group name per input (SALib's ``problem['groups']``), or None."""
    return [study.groups.get(n, n) for n in study.names] if study.groups else None


def run_spec(study):
    """What dependence and groups add to the fingerprint; nothing when neither is used,
    so the runs of a study file without them keep their fingerprint."""
    out = {}
    if study.dependence is not None:
        out["dependence"] = np.asarray(study.dependence.spearman).round(15).tolist()
    if study.groups:
        out["groups"] = dict(study.groups)
    return out


def rank_table(study, data):
    """Target and realised Spearman correlation of every correlated pair, from the runs.

    Returns a DataFrame with columns input, input_2, spearman_target [-],
    spearman_realised [-] (over the rows of ``data`` holding the inputs), runs.
    """
    import pandas as pd

    from ..probability.dependence import rank_correlation
    cop = study.dependence
    pairs = cop.pairs
    names = sorted({n for a, b, _ in pairs for n in (a, b)}, key=study.names.index)
    X = data[names].to_numpy(float)
    R = rank_correlation(X)
    rows = [(a, b, r, float(R[names.index(a), names.index(b)]), X.shape[0])
            for a, b, r in pairs]
    return pd.DataFrame(rows, columns=["input", "input_2", "spearman_target",
                                       "spearman_realised", "runs"])
