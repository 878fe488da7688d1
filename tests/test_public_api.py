"""The public API: names exported from spart_uq, exceptions a caller can catch,
and numpydoc sections on every public function."""
from __future__ import annotations

import inspect
import re

import pytest

import spart_uq

FUNCTIONS = ("simulate", "spin_gain", "run_study", "check_study", "load_study", "parse_study")


def test_the_exceptions_are_exported_and_ordered():
    from spart_uq.runner import ExecutionError, StaleRunError
    from spart_uq.studies import StudyError
    assert spart_uq.StudyError is StudyError and issubclass(StudyError, ValueError)
    assert spart_uq.ExecutionError is ExecutionError and issubclass(ExecutionError, RuntimeError)
    assert spart_uq.StaleRunError is StaleRunError and issubclass(StaleRunError, ExecutionError)
    assert {"StudyError", "ExecutionError", "StaleRunError"} <= set(dir(spart_uq))


def test_every_name_in_all_resolves():
    for name in spart_uq.__all__:
        assert getattr(spart_uq, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        spart_uq.nope  # noqa: B018


def test_a_bad_study_is_caught_as_spart_uq_study_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nmethod = "sobol"\nseed = -1\n', encoding="utf-8")
    with pytest.raises(spart_uq.StudyError, match=r"bad\.toml: study\.seed"):
        spart_uq.load_study(bad)


@pytest.mark.parametrize("name", FUNCTIONS)
def test_public_functions_have_numpydoc_sections(name):
    doc = inspect.getdoc(getattr(spart_uq, name))
    for section in ("Parameters", "Returns", "Raises"):
        assert re.search(rf"^{section}\n-{{{len(section)}}}$", doc, re.M), (name, section)
    params = [p for p in inspect.signature(getattr(spart_uq, name)).parameters.values()
              if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)]
    for p in params:
        assert re.search(rf"^{p.name} :", doc, re.M), (name, p.name)
