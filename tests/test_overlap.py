"""A variant's analysis beside the next variant's model runs (studies/methods/_common.py)."""
from __future__ import annotations

import threading
import textwrap

import pytest

from spart_uq.studies import run_study
from spart_uq.studies.methods import _common, montecarlo

STUDY = textwrap.dedent("""
    [study]
    name = "overlap"
    method = "montecarlo"
    seed = 3
    outputs = ["L_tot", "G"]
    [scenario]
    row = 2
    [montecarlo]
    N = 400
    [run]
    chunk_rows = 100
    [inputs.B]
    dist = "uniform"
    low = 8.87
    high = 13.30
    [[variants]]
    name = "twin_same_law"
    gain.twin_drag = "same_law"
    [[variants]]
    name = "dynamic"
    model.spin = "dynamic"
    """)


def _run(tmp_path, name, monkeypatch, analyse):
    monkeypatch.setattr(montecarlo, "analyse", analyse)
    path = tmp_path / f"{name}.toml"
    path.write_text(STUDY)
    return run_study(path, out=tmp_path / name, jobs=1, progress=False)


def _held_until(monkeypatch, variant, event):
    """The model runs of ``variant`` start once ``event`` is set (10 s at most)."""
    original = _common.model_runs

    def model_runs(study, name, *args, **kwargs):
        if name == variant:
            event.wait(10)
        return original(study, name, *args, **kwargs)
    monkeypatch.setattr(_common, "model_runs", model_runs)


def test_every_variant_but_the_last_is_analysed_in_a_thread(tmp_path, monkeypatch):
    where, original = {}, montecarlo.analyse
    caught_up = threading.Event()

    def analyse(study, folder, ev):
        where[folder.name] = threading.current_thread().name
        try:
            return original(study, folder, ev)
        finally:
            if folder.name == "twin_same_law":
                caught_up.set()
    # the thread has analysed the others when the last model runs end: nothing to take
    _held_until(monkeypatch, "dynamic", caught_up)
    res = _run(tmp_path, "o", monkeypatch, analyse)
    assert where == {"o": "analysis", "twin_same_law": "analysis", "dynamic": "MainThread"}
    assert [v[0] for v in res.variants] == ["base", "twin_same_law", "dynamic"]  # file order
    for name in ("twin_same_law", "dynamic"):
        assert (tmp_path / "o" / "variants" / name / "summary.csv").is_file()


def test_after_the_last_model_runs_this_thread_takes_queued_analyses_from_the_back(
        tmp_path, monkeypatch):
    """The analysis thread is held on the first variant: the main thread analyses
    the last variant, then the queued one before it; the tables are recorded in
    the variants' order all the same."""
    where, original = {}, montecarlo.analyse
    first_begun, taken = threading.Event(), threading.Event()

    def analyse(study, folder, ev):
        where[folder.name] = threading.current_thread().name
        if folder.name == "back":   # the base variant's folder, the run's own
            first_begun.set()
            taken.wait(10)        # until the main thread has taken the queued variant
        elif threading.current_thread() is threading.main_thread() and \
                folder.name == "twin_same_law":
            taken.set()
        return original(study, folder, ev)
    _held_until(monkeypatch, "dynamic", first_begun)
    res = _run(tmp_path, "back", monkeypatch, analyse)
    assert taken.is_set()
    assert where == {"back": "analysis", "twin_same_law": "MainThread", "dynamic": "MainThread"}
    assert [v[0] for v in res.variants] == ["base", "twin_same_law", "dynamic"]
    monkeypatch.setattr(_common, "OVERLAP_RUNS", 0)   # every analysis in the main thread
    sequential = _run(tmp_path, "seq", monkeypatch, original)
    for key in ("summary", "twin_same_law/summary", "dynamic/summary", "status_counts"):
        assert res.tables[key].equals(sequential.tables[key]), key


def test_an_analysis_is_run_by_the_first_to_claim_it(tmp_path):
    job = _common._Analysis(None, "v", None, None, tmp_path, None, lambda *a: {})
    claims = []
    threads = [threading.Thread(target=lambda: claims.append(job.claim())) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(claims) == [False] * 7 + [True]
    assert job.claim() is False


def test_the_overlapped_tables_are_the_sequential_ones(tmp_path, monkeypatch):
    overlapped = _run(tmp_path, "a", monkeypatch, montecarlo.analyse)
    monkeypatch.setattr(_common, "OVERLAP_RUNS", 0)   # every analysis in the main thread
    sequential = _run(tmp_path, "b", monkeypatch, montecarlo.analyse)
    for key in ("summary", "twin_same_law/summary", "dynamic/summary"):
        assert overlapped.tables[key].equals(sequential.tables[key]), key


def test_an_error_in_a_threaded_analysis_reaches_the_caller(tmp_path, monkeypatch):
    original = montecarlo.analyse

    def analyse(study, folder, ev):
        if folder.name == "o":
            raise ZeroDivisionError("the base variant's analysis")
        return original(study, folder, ev)
    with pytest.raises(ZeroDivisionError, match="base variant"):
        _run(tmp_path, "o", monkeypatch, analyse)


def test_summaries_in_threads_are_the_serial_ones():
    import numpy as np
    import pandas as pd

    from spart_uq.probability import analysis
    rng = np.random.default_rng(5)
    data = {"L_tot": rng.normal(140.0, 12.0, 50_000), "G": rng.normal(0.02, 0.01, 50_000)}

    def summary(o):
        return analysis.summarize(data[o], output=o, seed=7)
    threaded = _common._map_outputs(summary, ["L_tot", "G"], 50_000, threads_from=1)
    serial = _common._map_outputs(summary, ["L_tot", "G"], 50_000, threads_from=10**9)
    assert [t.output.iloc[0] for t in threaded] == ["L_tot", "G"]
    for a, b in zip(threaded, serial):
        pd.testing.assert_frame_equal(a, b)
