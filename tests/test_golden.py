"""Golden values: the numbers themselves, pinned to files in tests/golden/.

Most tests elsewhere compare two runs of the same code, which a consistent
change of a random stream or a seed that never reaches a sampler passes.
These compare fresh values with stored ones:
- the first values of every random stream (streams.json);
- the tables of one small study of each method, and the first runs of each
  of its chunks, exactly (CSV floats are written shortest-round-trip, so a
  table read back is bitwise the one written);
- each summary statistic against its definition on the stored samples;
- the study seed against the design it must produce.
A deliberate change regenerates the files (tests/golden/README.md).
"""
from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import _golden
from _golden import GOLDEN, STUDIES, read_table, table_file
from spart_uq.probability import analysis, sampling
from spart_uq.studies import parse_study, run_study

STORED_STREAMS = json.loads((GOLDEN / "streams.json").read_text())
REGENERATE = "a deliberate change: python tests/golden/regenerate.py, see tests/golden/README.md"


# -- random streams ------------------------------------------------------------

def test_every_stream_is_stored():
    assert sorted(_golden.STREAMS) == sorted(STORED_STREAMS), REGENERATE


@pytest.mark.parametrize("name", sorted(STORED_STREAMS))
def test_stream_first_values_are_the_stored_ones(name):
    """Exact: a stream that moves by one draw, or a seed that is not used, fails."""
    fresh = json.loads(json.dumps(_golden.STREAMS[name]()))   # the JSON view, as stored
    assert fresh == STORED_STREAMS[name], f"{name} moved; {REGENERATE}"


# -- one small study of each method ----------------------------------------------

@pytest.fixture(scope="module")
def golden_runs(tmp_path_factory):
    """Each golden study run once, lazily, into a temporary folder."""
    cache = {}

    def get(method):
        if method not in cache:
            cache[method] = _golden.run_golden(method, tmp_path_factory.mktemp(method))
        return cache[method]
    return get


def assert_same_table(fresh, stored, what):
    """Same rows, and every stored column equal to the last bit (NaN == NaN).

    Columns added since the file was stored are not compared: a new column
    moves no number.
    """
    fresh = read_table(io.StringIO(fresh.to_csv(index=False)))  # as it is written to disk
    missing = [c for c in stored.columns if c not in fresh.columns]
    assert not missing, f"{what}: columns {missing} gone; {REGENERATE}"
    pd.testing.assert_frame_equal(fresh[list(stored.columns)], stored, check_exact=True,
                                  check_dtype=False, obj=f"{what} ({REGENERATE})")


TABLES = [(m, t) for m, (_, tables) in STUDIES.items() for t in tables]


@pytest.mark.slow
@pytest.mark.parametrize("method, table", TABLES, ids=[f"{m}-{t}" for m, t in TABLES])
def test_study_table_is_the_stored_one(golden_runs, method, table):
    res = golden_runs(method)
    assert_same_table(res.tables[table], read_table(table_file(method, table)),
                      f"{method} {table}.csv")


@pytest.mark.slow
@pytest.mark.parametrize("method", [m for m in STUDIES if m != "table1"])
def test_first_runs_of_every_chunk_are_the_stored_ones(golden_runs, method):
    """Each chunk's stream (or its slice of the design), its inputs and outputs."""
    stored = read_table(GOLDEN / method / "chunk_heads.csv")
    assert_same_table(_golden.chunk_heads(golden_runs(method)), stored, f"{method} chunk heads")


@pytest.mark.slow
@pytest.mark.parametrize("method", list(STUDIES))
def test_the_findings_are_the_stored_sentences(golden_runs, method):
    """The report's first words, every number in them formatted as stored: a
    finding that moves, or a number it takes from another cell, fails."""
    stored = json.loads(_golden.FINDINGS.read_text(encoding="utf-8"))
    assert _golden.findings(golden_runs(method)) == stored[method], REGENERATE


@pytest.mark.slow
def test_the_findings_open_the_report(golden_runs):
    res = golden_runs("montecarlo")
    text = res.report.read_text(encoding="utf-8")
    sentences = _golden.findings(res)
    assert sentences and all(s in text for s in sentences)
    assert text.index(sentences[0]) < text.index("![")   # before the first figure


@pytest.mark.slow
def test_summary_files_on_disk_are_the_tables(golden_runs):
    """What a user reads, summary.csv and indices.csv, is what was pinned."""
    res = golden_runs("sobol")
    for name in ("summary", "indices"):
        assert_same_table(read_table(res.out_dir / f"{name}.csv"),
                          read_table(table_file("sobol", name)), f"{name}.csv on disk")


# -- each statistic is its definition on the stored samples ------------------------

Z95 = stats.norm.ppf(0.975)


def stat(summary, output, name):
    row = summary[(summary.output == output) & (summary.statistic == name)]
    (value, low, high), = row[["value", "low", "high"]].to_numpy()
    return value, low, high


def samples_of(res):
    return pd.read_parquet(res.out_dir / "samples.parquet")


def wilson(p, n, z=Z95):
    """Wilson (1927), in the textbook form (p + z^2/2n +- z sqrt(...)) / (1 + z^2/n);
    its end is exactly 0 where p = 0 and 1 where p = 1 (no rounding residue)."""
    denom = 1 + z**2 / n
    centre = p + z**2 / (2 * n)
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2))
    lo = 0.0 if p == 0 else max((centre - half) / denom, 0.0)
    hi = 1.0 if p == 1 else min((centre + half) / denom, 1.0)
    return lo, hi


@pytest.mark.slow
@pytest.mark.parametrize("method", ["montecarlo", "sobol", "morris", "lhs"])
def test_point_statistics_are_their_definitions(golden_runs, method):
    res = golden_runs(method)
    data, summary = samples_of(res), res.tables["summary"]
    for output in res.study.outputs:
        v = data[output].to_numpy(float)
        ok = v[np.isfinite(v)]
        assert stat(summary, output, "n_runs")[0] == v.size
        assert stat(summary, output, "n_ok")[0] == ok.size
        assert stat(summary, output, "mean")[0] == np.mean(ok)
        assert stat(summary, output, "sd")[0] == np.std(ok, ddof=1)
        for name, q in (("q05", 0.05), ("q50", 0.5), ("q95", 0.95)):
            assert stat(summary, output, name)[0] == np.quantile(ok, q), name
    g = data["G"].to_numpy(float)
    assert stat(summary, "G", "P(G<0)")[0] == np.mean(g < 0)
    assert stat(summary, "G", "P(8%<=G<=10%)")[0] == np.mean((g >= 0.08) & (g <= 0.10))


@pytest.mark.slow
def test_independent_draws_get_wilson_and_bootstrap_intervals(golden_runs):
    """Plain Monte Carlo, 5000 values: Wilson on n, percentile bootstrap of 200
    resamples from the stream bootstrap_rng(seed, 3, n)."""
    res = golden_runs("montecarlo")
    data, summary, seed = samples_of(res), res.tables["summary"], res.study.seed
    g = data["G"].to_numpy(float)
    p = np.mean(g < 0)
    np.testing.assert_allclose(stat(summary, "G", "P(G<0)")[1:], wilson(p, g.size), rtol=1e-12)
    for output in res.study.outputs:
        v = data[output].to_numpy(float)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(4, 3, v.size)))
        resampled = v[rng.integers(0, v.size, size=(200, v.size))]
        np.testing.assert_allclose(stat(summary, output, "mean")[1:],
                                   np.quantile(resampled.mean(axis=1), [0.025, 0.975]),
                                   rtol=1e-12)
        q95 = np.quantile(resampled, 0.95, axis=1)
        np.testing.assert_allclose(stat(summary, output, "q95")[1:],
                                   np.quantile(q95, [0.025, 0.975]), rtol=1e-12)


def cluster_se(x, labels):
    """The between-cluster (ratio estimator) standard error of mean(x), written out."""
    frame = pd.DataFrame({"x": x, "g": labels}).groupby("g")["x"].agg(["sum", "count"])
    m = frame["sum"].sum() / frame["count"].sum()
    G = len(frame)
    return np.sqrt(G / (G - 1) * ((frame["sum"] - m * frame["count"]) ** 2).sum()) \
        / frame["count"].sum()


@pytest.mark.slow
@pytest.mark.parametrize("method", ["sobol", "lhs"])
def test_clustered_intervals_are_their_definitions(golden_runs, method):
    """Saltelli base points (groups of 2d + 2 runs), or the design rows that the
    scenarios of a Monte Carlo study share, are the independent units: the mean
    +- z se, Woodruff's quantile interval, Wilson at the effective size."""
    res = golden_runs(method)
    data, summary = samples_of(res), res.tables["summary"]
    d = len(res.study.names)
    labels = (np.arange(len(data)) // (2 * d + 2) if method == "sobol"
              else data["run"].to_numpy() % res.study.settings["N"])
    for output in res.study.outputs:
        v = data[output].to_numpy(float)
        mean, se = v.mean(), cluster_se(v, labels)
        np.testing.assert_allclose(stat(summary, output, "mean")[1:],
                                   [mean - Z95 * se, mean + Z95 * se], rtol=1e-12)
        x50 = np.quantile(v, 0.5)
        se_f = cluster_se((v <= x50).astype(float), labels)
        np.testing.assert_allclose(stat(summary, output, "q50")[1:],
                                   np.quantile(v, [0.5 - Z95 * se_f, 0.5 + Z95 * se_f]),
                                   rtol=1e-12)
    hit = data["G"].to_numpy(float) >= 0.08
    hit &= data["G"].to_numpy(float) <= 0.10
    p = hit.mean()
    n_eff = np.unique(labels).size if p in (0, 1) else np.clip(
        p * (1 - p) / cluster_se(hit.astype(float), labels) ** 2, np.unique(labels).size, hit.size)
    np.testing.assert_allclose(stat(summary, "G", "P(8%<=G<=10%)")[1:], wilson(p, n_eff),
                               rtol=1e-12, atol=0)


def test_large_samples_get_normal_and_order_statistic_intervals():
    """Beyond BOOTSTRAP_MAX values: mean +- z sd/sqrt(n); each quantile's interval
    is the order statistics floor(nq - z sqrt(nq(1-q))) and ceil(nq + ...)."""
    n = analysis.BOOTSTRAP_MAX + 5001
    v = stats.norm.ppf(sampling.random_rows(1, 0, n, seed=3)[:, 0])
    summary = analysis.summarize(v, output="G")
    s = np.sort(v)
    half = Z95 * v.std(ddof=1) / np.sqrt(n)
    np.testing.assert_allclose(stat(summary, "G", "mean")[1:],
                               [v.mean() - half, v.mean() + half], rtol=1e-12)
    for name, q in (("q05", 0.05), ("q95", 0.95)):
        h = Z95 * np.sqrt(n * q * (1 - q))
        assert stat(summary, "G", name)[1:] == (s[int(np.floor(n * q - h))],
                                                 s[int(np.ceil(n * q + h))]), name
    p = np.mean(v < 0)
    np.testing.assert_allclose(stat(summary, "G", "P(G<0)")[1:], wilson(p, n), rtol=1e-12)


def test_wilson_interval_of_no_hit_starts_at_zero():
    summary = analysis.summarize(np.full(50, 0.5), output="G")
    assert stat(summary, "G", "P(8%<=G<=10%)") == (0.0, 0.0, wilson(0.0, 50)[1])
    assert wilson(0.0, 50)[1] == pytest.approx(Z95**2 / (50 + Z95**2), rel=1e-12)


@pytest.mark.slow
def test_morris_mu_star_is_the_mean_absolute_elementary_effect(golden_runs):
    """Elementary effects read off the trajectories: each step moves one
    coordinate of the unit point by +-delta; EE = dY / delta."""
    res = golden_runs("morris")
    data, ind = samples_of(res), res.tables["indices"]
    names = res.study.names
    X = data[[f"u_{n}" for n in names]].to_numpy()
    for output in res.study.outputs:
        Y = data[output].to_numpy(float)
        effects = {n: [] for n in names}
        for t in range(0, len(X), len(names) + 1):
            for k in range(t, t + len(names)):
                step = X[k + 1] - X[k]
                j = int(np.flatnonzero(step)[0])
                effects[names[j]].append((Y[k + 1] - Y[k]) / step[j])
        for n in names:
            ee = np.array(effects[n])
            sel = (ind.output == output) & (ind.parameter == n)
            got = ind[sel].set_index("index")["value"]
            np.testing.assert_allclose(got["mu"], ee.mean(), rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(got["mu_star"], np.abs(ee).mean(), rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(got["sigma"], ee.std(ddof=1), rtol=1e-12, atol=1e-9)


# -- the seed reaches the design --------------------------------------------------

DESIGNS = {
    "sobol": lambda seed: sampling.sobol_design(("a", "b"), 16, second_order=True, seed=seed),
    "sobol_replicates": lambda seed: sampling.sobol_design(("a", "b"), 16, second_order=False,
                                                           seed=seed, replicates=3),
    "morris": lambda seed: sampling.morris_design(("a", "b"), 6, levels=4, seed=seed),
    "lhs": lambda seed: sampling.lhs_design(2, 64, seed=seed),
    "random": lambda seed: sampling.random_rows(2, 4000, 4200, seed=seed),
}


@pytest.mark.parametrize("kind", sorted(DESIGNS))
def test_one_seed_one_design_two_seeds_two(kind):
    make = DESIGNS[kind]
    np.testing.assert_array_equal(make(11), make(11))
    a, b = make(11), make(12)
    assert a.shape == b.shape
    # a Morris grid shares values by design; a scrambled or random one none
    assert np.mean(a == b) < (0.5 if kind == "morris" else 0.01)


def test_sobol_replicates_are_differently_scrambled():
    X = DESIGNS["sobol_replicates"](11).reshape(3, -1, 2)
    np.testing.assert_array_equal(X[0], DESIGNS["sobol_replicates"](11)[:X.shape[1]])
    assert np.mean(X[0] == X[1]) < 0.01 and np.mean(X[1] == X[2]) < 0.01


ANALYSERS = {
    "sobol_indices": lambda seed: analysis.sobol_indices(
        _golden.NAMES, _golden._toy_output(sampling.sobol_design(_golden.NAMES, 32,
                                                                 second_order=True, seed=1)),
        output="Y", second_order=True, num_resamples=40, conf_level=0.95, seed=seed)["conf"],
    "morris_indices": lambda seed: analysis.morris_indices(
        _golden.NAMES, *(lambda X: (X, _golden._toy_output(X)))(
            sampling.morris_design(_golden.NAMES, 10, levels=4, seed=1)),
        output="Y", levels=4, num_resamples=40, conf_level=0.95, seed=seed)["conf"],
    "summarize": lambda seed: analysis.summarize(
        _golden._toy_output(sampling.random_rows(3, 0, 200, seed=1)), output="Y",
        num_resamples=40, seed=seed)[["low", "high"]].stack(),
}


@pytest.mark.parametrize("kind", sorted(ANALYSERS))
def test_the_seed_reaches_the_bootstrap(kind):
    a, b, c = (ANALYSERS[kind](s).to_numpy() for s in (5, 5, 6))
    np.testing.assert_array_equal(a, b)
    finite = np.isfinite(a)
    assert finite.any() and not np.array_equal(a[finite], c[finite])


def reseeded(method, seed):
    path = STUDIES[method][0]
    text = path.read_text()
    old = f"seed = {parse_study(text, path=str(path)).seed}"
    assert old in text
    return text.replace(old, f"seed = {seed}")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["sobol", "morris", "montecarlo", "lhs"])
def test_the_study_seed_reaches_the_design(golden_runs, tmp_path, method):
    """Another seed in the study file: every chunk's points move, and they are
    the sampler's points for that seed."""
    study_file = tmp_path / "study.toml"
    study_file.write_text(reseeded(method, 777))
    res = run_study(study_file, out=tmp_path / "out", jobs=1, progress=False)
    other, base = samples_of(res), samples_of(golden_runs(method))
    names = list(res.study.names)
    assert len(other) == len(base)
    assert np.mean(other[names].to_numpy() == base[names].to_numpy()) < \
        (0.5 if method == "morris" else 0.01)
    s = res.study.settings
    if method == "sobol":
        expected = sampling.sobol_design(names, s["N"], second_order=True, seed=777)
    elif method == "morris":
        expected = sampling.morris_design(names, s["trajectories"], levels=s["levels"], seed=777)
    elif method == "lhs":
        expected = sampling.lhs_design(len(names), s["N"], seed=777)
    else:
        expected = sampling.random_rows(len(names), 0, s["N"], seed=777)
    n = len(expected)
    for j, name in enumerate(names):
        np.testing.assert_array_equal(other[name].to_numpy()[:n],
                                      res.study.inputs[name].ppf(expected[:, j]), err_msg=name)
