"""What tests/test_golden.py pins, computed by the code under test.

Shared by the test and by ``python tests/golden/regenerate.py``, which writes
the stored files of tests/golden/ from these functions.  The test compares
its fresh values with the stored ones; it never compares two fresh runs.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from spart_uq.probability import analysis, sampling

GOLDEN = Path(__file__).resolve().parent / "golden"
REPO = GOLDEN.parent.parent
SEED = 20261217
NAMES = ("a", "b", "c")

#: method -> (study file, tables pinned).  Small SPART studies of each method
#: (tests/golden/studies/) and the shipped Table 1 study.
STUDIES = {
    "sobol": (GOLDEN / "studies" / "golden_sobol.toml",
              ("summary", "indices", "convergence", "same_law_twin/summary",
               "same_law_twin/indices")),
    "morris": (GOLDEN / "studies" / "golden_morris.toml", ("summary", "indices")),
    "montecarlo": (GOLDEN / "studies" / "golden_mc.toml", ("summary",)),
    "lhs": (GOLDEN / "studies" / "golden_lhs.toml", ("summary", "band")),
    "events": (GOLDEN / "studies" / "golden_events.toml", ("summary",)),
    "table1": (REPO / "studies" / "table1.toml", ("table1",)),
}
#: rows of each chunk of samples.parquet that are pinned (its first ones)
HEAD_ROWS = 2


def _rows(a):
    return np.asarray(a, float).tolist()


def _toy_output(X):
    """A smooth test function of unit points with interactions, no randomness."""
    return X[:, 0] + 2.0 * X[:, 1] ** 2 + X[:, 0] * X[:, 2]


def _sobol_conf():
    X = sampling.sobol_design(NAMES, 32, second_order=True, seed=SEED)
    return _rows(analysis.sobol_indices(NAMES, _toy_output(X), output="Y", second_order=True,
                                        num_resamples=50, conf_level=0.95, seed=SEED)["conf"])


def _morris_conf():
    Xm = sampling.morris_design(NAMES, 10, levels=4, seed=SEED)
    mor = analysis.morris_indices(NAMES, Xm, _toy_output(Xm), output="Y", levels=4,
                                  num_resamples=50, conf_level=0.95, seed=SEED)
    return _rows(mor.loc[mor["index"] == "mu_star", "conf"])


def _summary_bootstrap():
    v = _toy_output(sampling.random_rows(3, 0, 300, seed=SEED))
    summ = analysis.summarize(v, output="Y", num_resamples=50, seed=SEED)
    return _rows(summ[["low", "high"]].to_numpy()[2:])


_B = sampling.MC_BLOCK
#: stream name -> how to draw its first values (plain JSON data).  One entry per
#: stream: the samplers' designs (their first rows, the second replicate's, both
#: sides of a Monte Carlo block boundary), the integer seeds handed to SALib and
#: scipy, and the bootstrap streams, as raw draws and as the analysers' intervals.
#: Each is computed inside its own test, so that mutation testing (which runs the
#: tests that call a function) sees which test guards which stream.
STREAMS = {
    "child_seed_state": lambda: {
        str(k): [int(x) for x in sampling.child_seed(SEED, *k).generate_state(4)]
        for k in [(0,), (1,), (2,), (3,), (3, 0), (3, 1), (4, 1)]},
    "int_seed": lambda: {str(k): sampling._int_seed(SEED, *k) for k in [(0,), (0, 1), (1,)]},
    "sobol_design": lambda: _rows(
        sampling.sobol_design(NAMES, 16, second_order=True, seed=SEED)[:10]),
    "sobol_design_first_order": lambda: _rows(
        sampling.sobol_design(NAMES, 16, second_order=False, seed=SEED)[:7]),
    "sobol_design_replicate_2": lambda: _rows(
        sampling.sobol_design(NAMES, 16, second_order=True, seed=SEED, replicates=2)[128:136]),
    "sobol_design_groups": lambda: _rows(
        sampling.sobol_design(NAMES, 16, second_order=True, seed=SEED, groups=("g", "g", "h"))[:7]),
    "morris_design": lambda: _rows(sampling.morris_design(NAMES, 4, levels=4, seed=SEED)[:8]),
    "morris_design_6_levels": lambda: _rows(
        sampling.morris_design(NAMES, 4, levels=6, seed=SEED)[:8]),
    "lhs_design": lambda: _rows(sampling.lhs_design(3, 8, seed=SEED)),
    "random_rows_first": lambda: _rows(sampling.random_rows(3, 0, 4, seed=SEED)),
    "random_rows_across_block": lambda: _rows(sampling.random_rows(3, _B - 2, _B + 2, seed=SEED)),
    "random_rows_block_3": lambda: _rows(sampling.random_rows(3, 3 * _B, 3 * _B + 2, seed=SEED)),
    "bootstrap_rng": lambda: {str(k): _rows(sampling.bootstrap_rng(SEED, *k).random(3))
                              for k in [(1,), (2,), (3, 50)]},
    "sobol_indices_conf": _sobol_conf,
    "morris_mu_star_conf": _morris_conf,
    "summarize_bootstrap": _summary_bootstrap,
}


def stream_values():
    """{stream name: its first values} of every stream of :data:`STREAMS`."""
    return {name: make() for name, make in STREAMS.items()}


def run_golden(method, out):
    """Run one golden study into ``out``; return its StudyResult."""
    from spart_uq.studies import run_study
    path, _ = STUDIES[method]
    return run_study(path, out=out, jobs=1, progress=False)


def findings(result):
    """The Findings of a golden run's report: its sentences, as report.md begins."""
    from spart_uq.studies.methods import REGISTRY
    method = REGISTRY[result.study.method]
    return method.findings(result) if method.findings else []


FINDINGS = GOLDEN / "findings.json"


def chunk_heads(result):
    """The first HEAD_ROWS runs of every chunk of samples.parquet: each chunk's
    stream (or its slice of the design), the inputs and the model's values."""
    samples = pd.read_parquet(result.out_dir / "samples.parquet")
    step = result.study.chunk_rows
    rows = [r for start in range(0, len(samples), step) for r in range(start, start + HEAD_ROWS)]
    heads = samples.iloc[rows]
    return heads.assign(status=heads["status"].astype(str)).reset_index(drop=True)


def table_file(method, name):
    """The stored CSV of table ``name`` ('variant/table' for a variant's)."""
    return GOLDEN / method / (name.replace("/", "__") + ".csv")


def read_table(path):
    """A stored or fresh CSV.  pandas writes floats shortest-round-trip and its
    default parser reads them back exactly, which the golden tests rely on."""
    return pd.read_csv(path)
