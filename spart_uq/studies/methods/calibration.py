"""Method 'calibration': the inputs' posterior given penetration tests, by emcee.

The study file's ``[inputs.*]`` are the priors; ``[data]`` names the tests' CSV
file (one row per test: inputs that differ between tests, observed outputs,
optionally ``sigma_<output>`` columns) and known measurement errors
``sigma_<output> = number``; ``[calibration]`` the likelihood and the sampler's
settings.  Every check of the data is made while the study file is parsed,
before anything is written.  The computation is in
:mod:`spart_uq.probability.calibration`, :mod:`~spart_uq.probability.mcmc` and
:mod:`~spart_uq.probability.importance`; the report in :mod:`._calibration_report`.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

from . import Method

SIGMA = "sigma_"
#: emcee's moves by name: spart_uq.probability.mcmc.MOVES (not imported here: the
#: study parser loads no numerical package); tests/test_calibration_speed.py checks it.
MOVES = ("independence", "de", "de-snooker", "stretch", "kde")
LABEL = "test"  # an optional column naming each test; not an input or an output


def extra_inputs(outputs):
    """The measurement errors ``sigma_<output>`` that may be calibrated too."""
    return tuple(SIGMA + o for o in outputs)


# -- the study file ---------------------------------------------------------------

def parse(raw, study):
    """[data] and [calibration] checked, the data file read and checked; the settings
    gain data_file, data_sha256 and sigma (how each output's error is given)."""
    s = dict(study.settings)
    if raw.get("scenario"):
        raise ValueError("scenario: a calibration's tests are the rows of its [data] file; "
                         "give shared values in [fixed] and per-test values as columns")
    if s["likelihood"] == "student_t" and not s["nu"] > 0:
        raise ValueError(f"calibration.nu: must be > 0; got {s['nu']}")
    path, text = _data_file(raw, study)
    frame = read_tests(text, where=path.name)
    problem = build_problem(study, frame, _data_table(raw), study.model, study.gain)
    d = len(problem.names)
    if s["walkers"] < 2 * d:
        raise ValueError(f"calibration.walkers: must be >= 2 x the {d} parameters = {2 * d} "
                         f"(emcee's ensemble needs it); got {s['walkers']}")
    if s["moves"] == "independence" and s["walkers"] < 2 * (d + 2):
        raise ValueError(f"calibration.walkers: moves = 'independence' needs >= 2 x (the {d} "
                         f"parameters + 2) = {2 * (d + 2)} walkers (each half fits a "
                         f"covariance of full rank); got {s['walkers']}; or another moves")
    known = {k[len(SIGMA):]: float(v) for k, v in _data_table(raw).items() if k != "file"}
    s.update(data_file=str(path), data_sha256=hashlib.sha256(text.encode()).hexdigest(),
             sigma={o: (v if isinstance(v, str) else known.get(o, "column"))
                    for o, v in problem.sigma.items()})
    return s


def _data_table(raw):
    t = raw.get("data")
    if not isinstance(t, dict):
        raise ValueError("data: a calibration needs a [data] section with file = \"tests.csv\"")
    for k in t:
        if k != "file" and not k.startswith(SIGMA):
            raise ValueError(f"data.{k}: unknown key; allowed: file, sigma_<output>")
    return t


def _data_file(raw, study):
    t = _data_table(raw)
    f = t.get("file")
    if not isinstance(f, str) or not f:
        raise ValueError(f"data.file: must be the path of a CSV file; got {f!r}")
    base = Path(study.path).parent if study.path and study.path != "<string>" else Path(".")
    path = base / f
    try:
        return path, path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        why = getattr(e, "strerror", None) or e
        raise ValueError(f"data.file: cannot read {path} ({why})") from None


def read_tests(text, *, where="data file"):
    """The tests' table from CSV text: float columns, NaN for empty cells.

    Raises ValueError naming the row and column of a cell that is not a number,
    and for a file with no rows.
    """
    import io

    import numpy as np
    import pandas as pd
    try:
        raw = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False,
                          skipinitialspace=True, comment="#")
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as e:
        raise ValueError(f"data.file: {where} is not a readable CSV table ({e})") from None
    if raw.empty:
        raise ValueError(f"data.file: {where} has no data rows (one row per test)")
    out = {}
    for c in raw.columns:
        if c == LABEL:
            continue
        cells = raw[c].str.strip()
        vals = pd.to_numeric(cells.replace("", np.nan), errors="coerce")
        bad = vals.isna() & (cells != "")
        if bad.any():
            i = int(np.argmax(bad.to_numpy()))
            raise ValueError(f"data.file: {where} row {i + 1}, column {c}: "
                             f"{raw[c].iloc[i]!r} is not a number")
        out[c] = vals.to_numpy(float)
    frame = pd.DataFrame(out)
    if LABEL in raw.columns:
        frame.insert(0, LABEL, raw[LABEL].to_numpy())
    return frame


def build_problem(study, frame, data_table, mdl, gain):
    """The :class:`~spart_uq.probability.calibration.CalibrationProblem` of one variant."""
    import numpy as np

    from ...probability import calibration as cal
    outputs = list(study.outputs)
    for o in outputs:
        if o not in cal.OBSERVABLE:
            raise ValueError(f"study.outputs: {o!r} cannot be observed; a calibration "
                             f"observes a simulate column or G: {', '.join(cal.OBSERVABLE)}")
        if o not in frame:
            raise ValueError(f"data.file: no column {o!r}: every observed output of "
                             "study.outputs needs a column of values (an empty cell: not "
                             "observed in that test)")
    tests, sigma = {}, {}
    for c in frame.columns:
        if c == LABEL or c in outputs:
            continue
        if c.startswith(SIGMA) and c[len(SIGMA):] in outputs:
            sigma[c[len(SIGMA):]] = frame[c].to_numpy(float)
        elif c.startswith(SIGMA) or c not in cal.INPUTS + cal.GAS_INPUTS:
            raise ValueError(f"data.file: column {c!r} is neither an input of simulate nor "
                             f"an observed output ({', '.join(outputs)}) nor its sigma_; "
                             "add it to study.outputs or remove it")
        else:
            empty = ~np.isfinite(frame[c].to_numpy(float))
            if empty.any():
                raise ValueError(f"data.file: row {int(np.argmax(empty)) + 1}, column {c}: "
                                 "an input needs a value in every test")
            tests[c] = frame[c].to_numpy(float)
    for k, v in data_table.items():
        if k.startswith(SIGMA):
            o = k[len(SIGMA):]
            if o not in outputs:
                raise ValueError(f"data.{k}: {o!r} is not an observed output of study.outputs")
            if o in sigma:
                raise ValueError(f"data.{k}: also a column of the data file; give one")
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TypeError(f"data.{k}: must be a number > 0 [unit of {o}]; got {v!r}")
            sigma[o] = float(v)
    observed = {o: frame[o].to_numpy(float) for o in outputs}
    return cal.make_problem(dict(study.inputs), tests, observed, sigma, fixed=study.fixed,
                            likelihood=study.settings["likelihood"], nu=study.settings["nu"],
                            model_options=mdl, gain=gain if study.needs_gain else None)


def load_problem(study, mdl, gain):
    """The problem of one variant, the data file read again (checked at parse)."""
    path = Path(study.settings["data_file"])
    frame = read_tests(path.read_text(encoding="utf-8"), where=path.name)
    known = {SIGMA + o: v for o, v in study.settings["sigma"].items() if isinstance(v, float)}
    return build_problem(study, frame, known, mdl, gain), frame


def probe(study):
    """The trial run of ``spart-uq check``: every test at the priors' medians, each variant."""
    from ...probability import calibration as cal
    for name, mdl, gain in study.variants:
        problem, _ = load_problem(study, mdl, gain)
        mid = [[p.ppf([0.5])[0] for p in problem.priors]]
        try:
            cal.predict(problem, mid)
        except (ValueError, TypeError) as e:
            from ..config import StudyError
            raise StudyError(f"{study.path}: a trial run of variant '{name}' at the priors' "
                             f"medians fails: {e}") from None


def run(study, result, opts):
    from . import _calibration_run
    _calibration_run.run(study, result, opts)


def report(result):
    from . import _calibration_report
    return _calibration_report.sections(result)


def findings(result):
    from . import _calibration_report
    return _calibration_report.findings(result)


METHOD = Method(
    name="calibration",
    defaults={"likelihood": "normal", "nu": 4.0, "walkers": 64, "moves": "independence",
              "max_steps": 20000, "target_ess": 2000, "thin": 1, "check": False},
    design_keys=("likelihood", "nu", "walkers", "moves", "data_sha256", "sigma"),
    sections=("data",),
    choices={"likelihood": ("normal", "student_t"), "moves": MOVES},
    ranges={"nu": (0, None), "walkers": (2, None), "max_steps": (1, None),
            "target_ess": (1, None), "thin": (1, None)},
    parse=parse, probe=probe, run=run, report=report, findings=findings,
    extra_inputs=extra_inputs, chunked=False)
