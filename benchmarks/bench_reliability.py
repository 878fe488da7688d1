"""Speed of the reliability and design methods, and the ratio to OpenTURNS.

    python benchmarks/bench_reliability.py [--jobs 2] [--no-openturns]

1. P_f ~ 1e-4 (L_tot <= 113.7 m, Table 1 row 2 under the flagship's priors) to a
   5 % coefficient of variation, about 4e6 runs: the whole `spart-uq run` of a
   reliability study (goal: under 10 s on 2 cores).
2. A design curve of 20 values of M_ch x 1e5 runs (goal: under 10 s).
3. Where openturns is installed: its ProbabilitySimulationAlgorithm (plain
   Monte Carlo, blocks of 65536, the same 5 % c.o.v. stop) on the same model
   function, one process, and the ratio of its time to ours measured in the
   same run.  openturns is an optional comparison, not a dependency.

The machine is shared: compare the ratios of one run, not absolute times.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
THRESHOLD = 113.7   # m: P(L_tot <= 113.7 m) ~ 1e-4 under the flagship's priors


def _inputs_block():
    src = (ROOT / "studies" / "sobol_gain.toml").read_text()
    return src[src.index("[inputs.F0]"):src.index("# The same design under")]


def _study(text, folder, name):
    path = Path(folder) / f"{name}.toml"
    path.write_text(text)
    return path


def reliability_text():
    return f"""[study]
name = "bench_reliability"
method = "reliability"
seed = 1
outputs = ["short"]
[scenario]
row = 2
[events.short]
output = "L_tot"
max = {THRESHOLD}
[reliability]
event = "short"
target_cov = 0.05
form = false
{_inputs_block()}"""


def design_text():
    return f"""[study]
name = "bench_design"
method = "design"
seed = 2
outputs = ["reach"]
[scenario]
row = 2
[events.reach]
output = "L_tot"
min = 150.0
[design]
variable = "M_ch"
values = {{ low = 20.0, high = 39.0, n = 20 }}
event = "reach"
N = 100000
{_inputs_block()}"""


def ours(text, folder, name, jobs):
    from spart_uq.studies.run import run_study
    path = _study(text, folder, name)
    t = time.perf_counter()
    res = run_study(path, out=Path(folder) / f"out_{name}_{jobs}", jobs=jobs, progress=False)
    return time.perf_counter() - t, res


def openturns_time(study):
    """ProbabilitySimulationAlgorithm on the same model function and inputs."""
    import openturns as ot

    from spart_uq import simulate
    names = list(study.names)
    scen = {k: v for k, v in study.scenarios[0].items() if k != "row"}

    def f(X):
        X = np.asarray(X)
        L = simulate({**scen, **{n: X[:, j] for j, n in enumerate(names)}})["L_tot"]
        return L.to_numpy()[:, None]
    model = ot.PythonFunction(len(names), 1, func_sample=f)
    marg = [ot.Uniform(*study.inputs[n].params) for n in names]
    X = ot.RandomVector(ot.JointDistribution(marg) if hasattr(ot, "JointDistribution")
                        else ot.ComposedDistribution(marg))
    event = ot.ThresholdEvent(ot.CompositeRandomVector(model, X), ot.LessOrEqual(), THRESHOLD)
    algo = ot.ProbabilitySimulationAlgorithm(event, ot.MonteCarloExperiment())
    algo.setBlockSize(65536)
    algo.setMaximumCoefficientOfVariation(0.05)
    algo.setMaximumOuterSampling(10_000_000 // 65536 + 1)
    ot.RandomGenerator.SetSeed(1)
    t = time.perf_counter()
    algo.run()
    r = algo.getResult()
    return time.perf_counter() - t, r.getProbabilityEstimate(), r.getOuterSampling() * 65536


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, nargs="+", default=[2, 1])
    ap.add_argument("--no-openturns", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        phase = {}
        for jobs in args.jobs:
            secs, res = ours(reliability_text(), tmp, "rel", jobs)
            row = res.tables["reliability"].iloc[0]
            phase[jobs] = res.timings["base: model runs [s]"]
            print(f"reliability, jobs={jobs}: P_f = {row['p_f']:.4g} ({row['low']:.3g} - "
                  f"{row['high']:.3g}), c.o.v. {row['cov']:.3f}, {int(row['n_runs']):,} runs; "
                  f"whole command {secs:.2f} s (goal < 10 s on 2 cores), model-run phase "
                  f"{phase[jobs]:.2f} s ({row['n_runs'] / phase[jobs] / 1e6:.2f} M runs/s)")
        for jobs in args.jobs:
            dsecs, dres = ours(design_text(), tmp, "design", jobs)
            req = dres.tables["required"].iloc[0]
            print(f"design curve, jobs={jobs}: 20 values x 100,000 runs; whole command "
                  f"{dsecs:.2f} s (goal < 10 s), model-run phase "
                  f"{dres.timings['base: model runs [s]']:.2f} s; M_ch required "
                  f"{req['value']:.2f} kg ({req['low']:.2f} - {req['high']:.2f})")
        if args.no_openturns:
            return
        try:
            import openturns  # noqa: F401
        except ImportError:
            print("openturns is not installed: no comparison")
            return
        ot_secs, p, n = openturns_time(res.study)
        print(f"openturns ProbabilitySimulationAlgorithm, one process: P_f = {p:.4g}, "
              f"{n:,} runs in {ot_secs:.2f} s ({n / ot_secs / 1e6:.2f} M runs/s)")
        for jobs, t in phase.items():
            print(f"  openturns time / our model-run phase, jobs={jobs}: {ot_secs / t:.2f} "
                  f"(per run: {(ot_secs / n) / (t / row['n_runs']):.2f})")


if __name__ == "__main__":
    main()
