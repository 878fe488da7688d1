"""Study files: TOML parsed and validated in full before any model run.

Parsing (:func:`parse_study`, from a string) is split from reading
(:func:`load_study`, from a path) so both can be tested.  Every problem is a
:class:`StudyError` naming the file, the key and what is allowed.
"""
from __future__ import annotations

import hashlib
import json
import os
import stat
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from .. import model
from ..numerics import ENGINES, INPUTS, OUTPUTS, SPIN_LAWS
from ..probability.distributions import Distribution, make_distribution
from ..probability.gain import GAS_INPUTS, TWIN_DRAGS
from .events import parse_events
from . import dependence as _dependence
from .methods import REGISTRY

#: The study methods, each a module of :mod:`.methods` (see its registry).
METHODS = tuple(REGISTRY)
#: The settings of each method that change its design, and so its model runs.
DESIGN_KEYS = {name: m.design_keys for name, m in REGISTRY.items()}
GAIN_OUTPUTS = ("G", "L_spin", "L_twin")
ALLOWED_OUTPUTS = tuple(OUTPUTS) + GAIN_OUTPUTS
ALL_INPUTS = INPUTS + GAS_INPUTS
#: Models a study can evaluate: the SPART, or Ishigami's test function
#: (a = 7, b = 0.1) to validate the whole pipeline against analytical indices.
TEST_MODELS = {"spart": (ALL_INPUTS, ALLOWED_OUTPUTS), "ishigami": (("x1", "x2", "x3"), ("Y",))}

#: The paper's Table 1: row -> (M0 [kg], M_ch [kg], V_ent [m/s]).
TABLE1_ROWS = {1: (612.0, 0.0, 260.3), 2: (533.0, 18.0, 280.2), 3: (453.0, 36.0, 304.2),
               4: (345.0, 61.2, 340.5), 5: (178.0, 122.4, 484.5), 6: (101.0, 42.0, 0.0)}

METHOD_DEFAULTS = {name: m.defaults for name, m in REGISTRY.items()}
SECTIONS = {"study", "model", "gain", "scenario", "fixed", "inputs", "run", "variants", "events",
            "dependence",
            *METHOD_DEFAULTS, *(sec for m in REGISTRY.values() for sec in m.sections)}


class StudyError(ValueError):
    """A study file that cannot be run; the message is one line for the user."""


@dataclass(frozen=True)
class Study:
    """A validated study.  ``scenarios`` is a list of fixed-input dicts (one per
    Table 1 row of a sweep, else one)."""

    name: str
    method: str
    seed: int
    description: str
    outputs: tuple
    model: dict
    gain: dict
    scenarios: tuple
    fixed: dict
    inputs: dict          # name -> Distribution, in file order
    settings: dict        # the method's table, defaults filled in
    chunk_rows: int
    variants: tuple = ()  # (name, model, gain) triples, the first being the study itself
    test_model: str = "spart"  # or 'ishigami' (see TEST_MODELS)
    source: str = field(default="", repr=False)
    path: str = ""
    events: dict = field(default_factory=dict)  # name -> events.Event, in file order
    dependence: object = None  # a GaussianCopula over the inputs, from [dependence]
    groups: dict = field(default_factory=dict)  # input -> its group (inputs.NAME.group)

    @property
    def names(self):
        return list(self.inputs)

    @property
    def needs_gain(self):
        return self.test_model == "spart" and any(o in GAIN_OUTPUTS for o in self.outputs)

    def run_spec(self):
        """What the study's model runs depend on, as JSON data: method, seed,
        inputs (distribution and exact parameters), scenarios, fixed values, the
        base model and gain switches, whether the twin is run, and the design's
        settings (:data:`DESIGN_KEYS`).  Not the name, description, comments,
        the analysis settings (num_resamples, conf_level, convergence) or the
        outputs beyond the twin: a file that differs from another only there
        reuses its runs.  The variants are fingerprinted each on its own."""
        return json.loads(json.dumps({
            "method": self.method, "seed": self.seed, "test_model": self.test_model,
            "needs_gain": self.needs_gain, "model": self.model, "gain": self.gain,
            "scenarios": self.scenarios, "fixed": self.fixed,
            "inputs": {k: [d.name, [float(v) for v in d.params]] for k, d in self.inputs.items()},
            # a key a method sets only when used (montecarlo's posterior) enters only then,
            # so earlier runs keep their fingerprints
            "design": {k: self.settings[k] for k in DESIGN_KEYS[self.method]
                       if k in self.settings},
            # events add columns to the runs; left out when there are none, so that
            # the runs of a file without events keep their fingerprint
            **({"events": {k: e.spec() for k, e in self.events.items()}} if self.events
               else {}),
            **_dependence.run_spec(self)}, default=str))

    def fingerprint(self):
        """SHA-256 of :meth:`run_spec`: what the chunks of a resumed run must match."""
        return hashlib.sha256(json.dumps(self.run_spec(), sort_keys=True).encode()).hexdigest()


STUDY_FILE_MAX = 1 << 20  # bytes: a study file is a page of TOML; 1 MiB is far beyond


def load_study(path):
    """Read and validate a study file (the TOML format of docs/studies.md and studies/).

    Parameters
    ----------
    path : str or os.PathLike
        The study file, UTF-8 TOML: a regular file (a link to one is followed)
        of at most :data:`STUDY_FILE_MAX` bytes; a link to /dev/zero or a FIFO is
        refused before it is read (GH issue 20).

    Returns
    -------
    Study
        The validated study: method, seed, inputs (name -> distribution),
        scenarios, model and gain options, the method's settings with their
        defaults filled in, and the variants.

    Raises
    ------
    StudyError
        The file cannot be read, is not TOML, or a value is missing, unknown or
        out of range; the message is one line, ``FILE: section.key: ...``.
    """
    p = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer (regular files ignore it)
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with open(fd, "rb") as fh:
            st = os.fstat(fh.fileno())
            if not stat.S_ISREG(st.st_mode):
                raise StudyError(f"{p}: not a regular file (a device, pipe or folder); "
                                 "give a TOML study file")
            data = fh.read(STUDY_FILE_MAX + 1)
    except OSError as e:
        raise StudyError(f"{p}: cannot read the study file ({e.strerror})") from None
    if len(data) > STUDY_FILE_MAX:
        raise StudyError(f"{p}: larger than {STUDY_FILE_MAX >> 20} MiB; not a study file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise StudyError(f"{p}: not UTF-8 text (byte 0x{data[e.start]:02x} on line {line}); "
                         "save the study file as UTF-8") from None
    return parse_study(text, path=str(p))


def parse_study(text, *, path="<string>"):
    """Parse and validate the TOML text of a study (:func:`load_study` without the file).

    Parameters
    ----------
    text : str
        The study, TOML.
    path : str, keyword-only
        The name its error messages give the text (a file's path).

    Returns
    -------
    Study
        As :func:`load_study`.

    Raises
    ------
    StudyError
        Not TOML, or a value missing, unknown or out of range (``PATH: section.key: ...``).
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{path}: not valid TOML: {e}") from None
    try:
        return _build(raw, text, path)
    except (ValueError, TypeError) as e:
        if isinstance(e, StudyError):
            raise
        raise StudyError(f"{path}: {e}") from None


def _build(raw, text, path):
    _keys(raw, SECTIONS, "")
    st = _table(raw, "study")
    _keys(st, {"name", "method", "seed", "description", "outputs", "model"}, "study")
    method = _choice(st, "method", METHODS, "study", None)
    test_model = _choice(st, "model", tuple(TEST_MODELS), "study", "spart")
    allowed_in, allowed_out = TEST_MODELS[test_model]
    name = _string(st, "name", "study", Path(path).stem)
    seed = _int(st, "seed", "study", 0, lo=0)
    outputs = st.get("outputs", ["L_tot", "G"] if method != "table1" else [])
    if not isinstance(outputs, list) or not all(isinstance(o, str) for o in outputs):
        raise TypeError(f"study.outputs: must be a list of names; got {outputs!r}")
    events = _events(raw, outputs, test_model, allowed_out)
    for o in outputs:
        if o not in allowed_out and o not in events:
            raise ValueError(f"study.outputs: unknown output {o!r}; allowed: "
                             f"{', '.join((*allowed_out, *events))}")
    if method != "table1" and not outputs:
        raise ValueError("study.outputs: name at least one output to analyse")
    twice = sorted({o for o in outputs if outputs.count(o) > 1})
    if twice:
        raise ValueError(f"study.outputs: {', '.join(map(repr, twice))} named more than once")
    mdl = _model(_table(raw, "model"), "model")
    gain = _gain(_table(raw, "gain"), "gain")
    fixed = _fixed(_table(raw, "fixed"))
    extra = REGISTRY[method].extra_inputs  # e.g. calibration's sigma_<output>
    if extra is not None:
        allowed_in = tuple(allowed_in) + tuple(extra(outputs))
    _foreign_sections(raw, method)
    inputs = _inputs(_table(raw, "inputs"), fixed, method, allowed_in,
                     posterior="posterior" in raw)
    if test_model != "spart":
        if raw.get("scenario") or fixed or method == "table1":
            raise ValueError(f"study.model: {test_model!r} takes no [scenario], [fixed] or "
                             "method 'table1'")
        scenarios = [{}]
    else:
        scenarios = _scenarios(_table(raw, "scenario"), fixed, inputs, method)
    settings = _settings(raw, method)
    run = _table(raw, "run")
    _keys(run, {"chunk_rows"}, "run")
    chunk_rows = _int(run, "chunk_rows", "run", 65536, lo=1)
    variants = _variants(raw.get("variants", []), mdl, gain)
    _gas_inputs_act(inputs, outputs, variants)
    study = Study(name, method, seed, str(st.get("description", "")), tuple(outputs), mdl, gain,
                  tuple(scenarios), fixed, inputs, settings, chunk_rows, variants, test_model,
                  text, path, events)
    study = replace(study, **_dependence.parse(raw, study))
    parse = REGISTRY[method].parse
    return replace(study, settings=parse(raw, study)) if parse is not None else study


# -- sections ---------------------------------------------------------------

def _events(raw, outputs, test_model, allowed_out):
    """The file's [events.NAME] (see :mod:`.events`): on outputs the study computes,
    the spin gain's only when study.outputs asks for one of them."""
    if test_model != "spart":
        computed = allowed_out
    else:
        gain = any(o in GAIN_OUTPUTS for o in outputs)
        computed = tuple(o for o in ALLOWED_OUTPUTS
                         if o != "status" and (gain or o not in GAIN_OUTPUTS))
    return parse_events(_table(raw, "events"), computed, allowed_out)


def _model(t, where):
    _keys(t, {"spin", "engine", "v_opt", "gravity"}, where)
    out = {"spin": _choice(t, "spin", SPIN_LAWS, where, "constant"),
           "engine": _choice(t, "engine", ENGINES, where, "matched"),
           "gravity": _bool(t, "gravity", where, True)}
    v = t.get("v_opt", "poncelet")
    if isinstance(v, str):
        if v not in ("poncelet", "numeric"):
            raise ValueError(f"{where}.v_opt: must be 'poncelet', 'numeric' or a speed [m/s]; "
                             f"got {v!r}")
    elif isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
        raise ValueError(f"{where}.v_opt: a speed must be a number > 0 m/s; got {v!r}")
    out["v_opt"] = v
    return out


def _gain(t, where):
    _keys(t, {"twin_drag", "thrust_loss", "spinup_speed_loss"}, where)
    s = t.get("spinup_speed_loss", 0.05)
    if isinstance(s, bool) or not isinstance(s, (int, float)) or not 0 <= s < 1:
        raise ValueError(f"{where}.spinup_speed_loss: must be a number in [0, 1); got {s!r}")
    return {"twin_drag": _choice(t, "twin_drag", TWIN_DRAGS, where, "poncelet"),
            "thrust_loss": _bool(t, "thrust_loss", where, False), "spinup_speed_loss": float(s)}


def _fixed(t):
    out = {}
    for k, v in t.items():
        if k not in ALL_INPUTS:
            raise ValueError(f"fixed.{k}: unknown input; allowed: {', '.join(ALL_INPUTS)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TypeError(f"fixed.{k}: must be a number; got {v!r}")
        _check_named(f"fixed.{k}", k, float(v))
        out[k] = float(v)
    return out


def _check_named(where, k, v):
    """model's range check of input ``k``, its message prefixed with the file's key."""
    try:
        model._check_range(k, v)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


#: Why a study that needs independent inputs refuses a [posterior] (issue 15).
POSTERIOR_REFUSED = (
    "posterior: method {method!r} cannot take its inputs from a posterior: Saltelli's and "
    "Morris's designs move one input at a time with the others held, which needs independent "
    "inputs, and a posterior's draws are correlated; use a montecarlo study with [posterior] "
    "and the given-data indices of the dependent-inputs issue (Borgonovo's delta, PAWN, "
    "RBD-FAST: they take any sample, dependent or not)")


def _foreign_sections(raw, method):
    """Raise for a section that other methods own and ``method`` does not."""
    own = set(REGISTRY[method].sections)
    for sec in raw:
        owners = [n for n, m in REGISTRY.items() if sec in m.sections]
        if not owners or sec in own:
            continue
        if sec == "posterior" and method in ("sobol", "morris"):
            raise ValueError(POSTERIOR_REFUSED.format(method=method))
        raise ValueError(f"{sec}: a section of method {', '.join(map(repr, owners))}, but "
                         f"study.method is {method!r}")


def _inputs(t, fixed, method, allowed=ALL_INPUTS, *, posterior=False):
    out = {}
    for k, spec in t.items():
        if k not in allowed:
            raise ValueError(f"inputs.{k}: unknown input; allowed: {', '.join(allowed)}")
        if k in fixed:
            raise ValueError(f"inputs.{k}: also given in [fixed]; an input is fixed or uncertain")
        d = make_distribution(f"inputs.{k}", _dependence.without_group(spec))
        if method == "morris" and not d.bounded:  # first: it is the rule that decides
            raise ValueError(f"inputs.{k}: morris needs a bounded distribution (uniform, "
                             f"triangular, truncnorm); got {d.name}")
        if k in model.BOUNDS:
            _check_support(k, d)
        out[k] = d
    if method != "table1" and not out and not posterior:
        raise ValueError("inputs: name at least one uncertain input, e.g. [inputs.F0]")
    if method == "table1" and out:
        raise ValueError("inputs: method 'table1' is deterministic; remove [inputs]")
    return out


def _check_support(k, d: Distribution):
    """The distribution's 1e-12 .. 1 - 1e-12 quantiles must lie in the input's range."""
    lo, hi = d.ppf([0.0, 1.0])
    for end, v in (("lowest", lo), ("highest", hi)):
        try:
            model._check_range(k, v)
        except ValueError as e:
            raise ValueError(f"inputs.{k}: {d.describe()} reaches {v:.4g} at its {end} "
                             f"quantile, outside the range of {k}: {str(e).split(';')[0]}; "
                             "use a truncated or narrower distribution") from None


def _scenarios(t, fixed, inputs, method):
    _keys(t, {"row", "rows", "M0", "M_ch", "V_ent"}, "scenario")
    explicit = {k: t[k] for k in ("M0", "M_ch", "V_ent") if k in t}
    if "row" in t and "rows" in t:
        raise ValueError("scenario: give 'row' or 'rows', not both")
    rows = [t["row"]] if "row" in t else t.get("rows", [1, 2, 3, 4, 5, 6] if method == "table1"
                                                 else [])
    if not isinstance(rows, list) or not all(isinstance(r, int) and not isinstance(r, bool)
                                             for r in rows):
        raise TypeError(f"scenario.rows: must be a list of Table 1 row numbers; got {rows!r}")
    if len(rows) > 1 and method in ("sobol", "morris"):
        raise ValueError(f"scenario.rows: method {method!r} takes one scenario; use 'row'")
    key = "row" if "row" in t else "rows"
    for r in rows:
        if r not in TABLE1_ROWS:
            raise ValueError(f"scenario.{key}: {r} is not a Table 1 row; allowed: 1-6")
    for k, v in explicit.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TypeError(f"scenario.{k}: must be a number; got {v!r}")
        _check_named(f"scenario.{k}", k, float(v))
        if k in inputs:
            raise ValueError(f"scenario.{k}: also an uncertain input")
    base = [dict(zip(("M0", "M_ch", "V_ent"), TABLE1_ROWS[r]), row=r) for r in rows] or [{}]
    scenarios = []
    for b in base:
        s = {**b, **{k: float(v) for k, v in explicit.items()}, **fixed}
        for k in inputs:
            s.pop(k, None)
        _check_masses(s, inputs)
        scenarios.append(s)
    return scenarios


def _check_masses(s, inputs):
    """M_ch < M0 over the whole support of the inputs."""
    def extreme(k, which):
        if k in inputs:
            return inputs[k].ppf([0.0, 1.0])[which]
        return s.get(k, model.NOMINAL[k])
    M_ch, M0 = extreme("M_ch", 1), extreme("M0", 0)
    if not M_ch < M0:
        raise ValueError(f"scenario: impossible, M_ch = {M_ch:g} kg is not below M0 = {M0:g} kg "
                         "(the propellant is part of the mass)")


def _settings(raw, method):
    """The method's section with its defaults filled in, each value of its
    default's type (and range, :attr:`.methods.Method.ranges`); the method's own
    ``parse`` checks the rest once the study is built."""
    m = REGISTRY[method]
    defaults = m.defaults
    for other in METHOD_DEFAULTS:
        if other != method and other in raw:
            raise ValueError(f"{other}: section for method {other!r}, but study.method is "
                             f"{method!r}")
    t = _table(raw, method) if method in raw else {}
    _keys(t, set(defaults), method)
    out = dict(defaults)
    for k, v in t.items():
        want = type(defaults[k])
        if want is bool:
            out[k] = _bool(t, k, method, defaults[k])
        elif want is int:
            lo, hi = m.ranges.get(k, (1, None))
            out[k] = _int(t, k, method, defaults[k], lo=lo)
            if hi is not None and out[k] > hi:
                raise ValueError(f"{method}.{k}: must be <= {hi}; got {out[k]}")
        elif want is float:
            out[k] = _float_in(v, f"{method}.{k}", *m.ranges.get(k, (0, 1)))
        elif want is list:
            out[k] = _dependence.choice_list(v, f"{method}.{k}", m.choices[k])
        elif defaults[k] is None:   # not a scalar (design.values): checked by the method's parse
            out[k] = v
        elif k not in m.choices:    # a free name (reliability.event): checked by its parse
            if not isinstance(v, str):
                raise TypeError(f"{method}.{k}: must be a string; got {v!r}")
            out[k] = v
        else:
            out[k] = _choice(t, k, m.choices[k], method, defaults[k])
    return out


def _float_in(v, where, lo, hi):
    """A number strictly between ``lo`` and ``hi`` (None: unbounded)."""
    inside = (isinstance(v, (int, float)) and not isinstance(v, bool) and v == v
              and (lo is None or v > lo) and (hi is None or v < hi))
    if not inside:
        span = (f"in ({lo}, {hi})" if lo is not None and hi is not None
                else f"> {lo}" if lo is not None else f"< {hi}")
        raise ValueError(f"{where}: must be a number {span}; got {v!r}")
    return float(v)


def _variants(raw, mdl, gain):
    if not isinstance(raw, list):
        raise TypeError("variants: must be an array of tables, [[variants]]")
    out, seen = [("base", mdl, gain)], {"base"}
    for i, v in enumerate(raw):
        where = f"variants[{i}]"
        if not isinstance(v, dict):
            raise TypeError(f"{where}: must be a table")
        _keys(v, {"name", "model", "gain"}, where)
        name = _string(v, "name", where, None)
        if name in seen:
            raise ValueError(f"{where}.name: {name!r} is used twice")
        seen.add(name)
        m = _model({**mdl, **_table(v, "model", where)}, f"{where}.model")
        g = _gain({**gain, **_table(v, "gain", where)}, f"{where}.gain")
        out.append((name, m, g))
    return tuple(out)


def _gas_inputs_act(inputs, outputs, variants):
    """Raise for an uncertain gas input (k_gas, nu, alpha_crit) that cannot act.

    They enter only the thrust loss (7) of the spinning motor in the spin gain,
    so they need an output of the gain (G, L_spin, L_twin) and thrust_loss in
    the study or one of its variants; otherwise the study would report a zero
    sensitivity to them, which reads as a finding.
    """
    gas = [k for k in inputs if k in GAS_INPUTS]
    if not gas:
        return
    if not any(o in GAIN_OUTPUTS for o in outputs):
        why = "the study has no spin-gain output (G, L_spin or L_twin)"
    elif not any(g["thrust_loss"] for _, _, g in variants):
        why = "thrust_loss is false in [gain] and in every variant"
    else:
        return
    raise ValueError(f"inputs.{gas[0]}: {', '.join(GAS_INPUTS)} act only through the thrust "
                     f"loss (7) of the spin gain, and {why}; set [gain] thrust_loss = true "
                     "(or in a variant) or remove the input")


# -- small checkers -----------------------------------------------------------

def _keys(t, allowed, where):
    """Raise for a key of ``t`` not in ``allowed``; at the top level (``where``
    empty) the keys are the file's sections."""
    for k in t:
        if k not in allowed:
            at, kind = (f"{where}.{k}", "key") if where else (k, "section")
            raise ValueError(f"{at}: unknown {kind}; allowed: {', '.join(sorted(allowed))}")


def _table(raw, key, where=""):
    t = raw.get(key, {})
    if not isinstance(t, dict):
        raise TypeError(f"{where + '.' if where else ''}{key}: must be a table [{key}]")
    return t


def _choice(t, key, allowed, where, default):
    v = t.get(key, default)
    if v not in allowed:
        raise ValueError(f"{where}.{key}: must be one of {', '.join(map(str, allowed))}; "
                         f"got {v!r}")
    return v


def _bool(t, key, where, default):
    v = t.get(key, default)
    if not isinstance(v, bool):
        raise TypeError(f"{where}.{key}: must be true or false; got {v!r}")
    return v


def _int(t, key, where, default, lo=None):
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"{where}.{key}: must be an integer; got {v!r}")
    if lo is not None and v < lo:
        raise ValueError(f"{where}.{key}: must be >= {lo}; got {v}")
    return v


NAME_MAX = 64  # characters of a study or variant name (it names a folder)


def _string(t, key, where, default):
    """A name that is one safe path component: letters, digits, '-', '_', '.',
    not starting with '.' (no '.', '..' or hidden folders), at most NAME_MAX long."""
    v = t.get(key, default)
    if not isinstance(v, str) or not v or not all(c.isalnum() or c in "-_." for c in v):
        raise ValueError(f"{where}.{key}: must be a non-empty name of letters, digits, '-', "
                         f"'_' or '.'; got {v!r}")
    if v.startswith("."):
        raise ValueError(f"{where}.{key}: must not start with '.' (it names a folder: "
                         f"'.', '..' or a hidden one); got {v!r}")
    if len(v) > NAME_MAX:
        raise ValueError(f"{where}.{key}: at most {NAME_MAX} characters (it names a "
                         f"folder); got {len(v)}")
    return v


def canonical(study):
    """A JSON-able description of a study, for reports and fingerprints."""
    return json.loads(json.dumps({
        "name": study.name, "method": study.method, "seed": study.seed,
        "outputs": study.outputs, "model": study.model, "gain": study.gain,
        "scenarios": study.scenarios, "inputs": {k: d.describe() for k, d in study.inputs.items()},
        "settings": study.settings,
        **({"events": {k: e.describe() for k, e in study.events.items()}} if study.events
           else {})}, default=str))

