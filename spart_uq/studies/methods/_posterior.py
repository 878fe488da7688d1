"""``[posterior]``: a calibration's joint draws as inputs of a chunked study.

Any method whose runs go through :func:`._common.evaluator` can take it: declare
``sections=("posterior",)`` and call :func:`parse` from the method's ``parse``;
``posterior`` in ``design_keys`` makes the draws' file part of the fingerprint.
The draws are resampled with replacement by
:func:`spart_uq.probability.calibration.resample_rows` (design row r takes row r
of a seeded resampling), so their correlation is kept and any chunk can be
computed alone.
"""
from __future__ import annotations


def parse(raw, study):
    """The settings with ``posterior`` added where the file has a [posterior] section.

    ``[posterior] file = "outputs/NAME/posterior.parquet"`` (path relative to the study
    file; optional ``inputs = [...]``, default every calibrated input of simulate in it):
    its joint draws, resampled with replacement and seeded, feed those inputs."""
    s = dict(study.settings)
    t = raw.get("posterior")
    if t is None:
        return s
    import hashlib
    from pathlib import Path

    from ...numerics import INPUTS
    from ...probability.calibration import read_posterior
    from ...probability.gain import GAS_INPUTS
    if not isinstance(t, dict):
        raise TypeError("posterior: must be a table [posterior] with file = \"...parquet\"")
    for k in t:
        if k not in ("file", "inputs"):
            raise ValueError(f"posterior.{k}: unknown key; allowed: file, inputs")
    f = t.get("file")
    if not isinstance(f, str) or not f:
        raise ValueError(f"posterior.file: must be the path of a posterior.parquet; got {f!r}")
    base = Path(study.path).parent if study.path and study.path != "<string>" else Path(".")
    path = base / f
    if not path.is_file():
        raise ValueError(f"posterior.file: {path} does not exist (run the calibration first)")
    import pyarrow.parquet as pq
    try:
        cols = pq.read_schema(path).names
    except (OSError, ValueError) as e:
        raise ValueError(f"posterior.file: cannot read {path}: {e}") from None
    names = t.get("inputs", [c for c in cols if c in INPUTS + GAS_INPUTS])
    if not isinstance(names, list) or not names:
        raise ValueError(f"posterior.inputs: a list of calibrated inputs of {path.name}; "
                         f"got {names!r}")
    for k in names:
        if k not in INPUTS + GAS_INPUTS:
            raise ValueError(f"posterior.inputs: {k!r} is not an input of simulate")
        if k in study.inputs or k in study.fixed:
            raise ValueError(f"posterior.inputs: {k!r} is also in [inputs] or [fixed]; "
                             "an input comes from one place")
    read_posterior(path, names)  # every column there, at least one draw
    s["posterior"] = {"file": str(path), "inputs": list(names),
                      "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    return s
