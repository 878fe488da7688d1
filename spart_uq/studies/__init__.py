"""Layer 5 -- studies: TOML study files, the run pipeline, tables, figures and reports."""
from .config import Study, StudyError, load_study, parse_study
from .run import StudyResult, run_study

__all__ = ["Study", "StudyError", "StudyResult", "load_study", "parse_study", "run_study"]
