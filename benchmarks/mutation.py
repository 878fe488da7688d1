"""Mutation testing of the core modules with mutmut; prints the score of each target.

    python benchmarks/mutation.py                      # every target (hours on 2 cores)
    python benchmarks/mutation.py model store          # some targets
    python benchmarks/mutation.py probability --keep --only analysis.py

Each target is a set of modules and the test files that guard them
(``TARGETS``).  The script copies the tracked tree into a scratch folder,
writes there a ``[tool.mutmut]`` section for the target (the repository's
pyproject.toml holds the same settings for all targets at once), runs
``mutmut run``, and reads mutmut's verdicts: killed (a test failed, or the
mutant timed out), survived, no tests.  Score = killed / (killed + survived).
The survivors are listed, to be killed by a new test or explained in
docs/mutation.md.  It is slow, so it does not run in CI.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: the calibration tests marked slow in their files (they run the sampler or a study), and
#: the check of numerics' simulate_arrays against simulate (no calibration code; 70 s)
CALIBRATION_SLOW = "not (" + " or ".join([
    "test_simulate_arrays_is_simulate_bit_for_bit",
    "test_the_study_check_uses_the_adaptive_stage_and_says_so",
    "test_each_move_samples_the_conjugate_posterior",
    "test_the_snooker_move_samples_a_correlated_gaussian_in_five_dimensions",
    "test_the_default_moves_give_a_pinned_chain_and_resume_exactly",
    "test_an_unconverged_chain_reports_the_full_diagnostics",
    "test_run_writes_every_output", "test_the_unconverged_warning_is_printed",
    "test_a_second_run_resumes", "test_montecarlo_takes_the_joint_draws",
    "test_a_killed_runs_chain"]) + ")"
#: target -> (modules mutated, test files (and pytest options) run against each mutant).
#: The selections leave out the slowest tests of a module where faster ones cover it:
#: under mutmut's tracing, test_simulate_validation's hypothesis tests took 25-200 s each.
TARGETS = {
    "model": (["spart_uq/model.py"],
              ["tests/test_model.py", "tests/test_closed_form.py", "tests/test_gain.py",
               "tests/test_validation_rules.py", "tests/test_model_pins.py"]),
    "probability": (["spart_uq/probability/sampling.py", "spart_uq/probability/analysis.py",
                     "spart_uq/probability/distributions.py", "spart_uq/probability/gain.py",
                     "spart_uq/probability/sobol_sequence.py"],
                    ["tests/test_golden.py", "tests/test_summary.py", "tests/test_gain.py",
                     "tests/test_probability_pins.py", "tests/test_validation_rules.py",
                     "tests/test_analysis_pins.py", "tests/test_gain_pins.py",
                     "tests/test_gain_pins2.py", "tests/test_sobol_design.py",
                     "tests/test_summary_select.py", "tests/test_sobol_sequence.py",
                     "-m", "not slow"]),
    "sobol_analysis": (["spart_uq/probability/sobol_analysis.py",
                        "spart_uq/probability/sobol_asymptotic.py"],
                       ["tests/test_sobol_analysis.py", "tests/test_sobol_asymptotic.py",
                        "tests/test_sobol_groups.py", "tests/test_sobol_analysis_pins.py"]),
    "reliability": (["spart_uq/probability/reliability.py", "spart_uq/probability/form.py",
                     "spart_uq/probability/subset.py", "spart_uq/probability/dependence.py",
                     "spart_uq/probability/shapley.py"],
                    ["tests/test_reliability.py", "tests/test_dependence.py",
                     "tests/test_shapley.py", "tests/test_reliability_pins.py"]),
    # the calibration files' sampler runs are left out (each runs emcee for thousands of
    # steps, 5-60 s alone, far longer under mutmut's tracer); tests/test_calibration_pins.py
    # runs the sampler, the check and the moves on tiny problems instead
    "calibration": (["spart_uq/probability/calibration.py", "spart_uq/probability/mcmc.py",
                     "spart_uq/probability/moves.py", "spart_uq/probability/importance.py",
                     "spart_uq/probability/given_data.py"],
                    ["tests/test_calibration.py", "tests/test_calibration_check.py",
                     "tests/test_calibration_speed.py", "tests/test_calibration_study.py",
                     "tests/test_calibration_pins.py", "tests/test_calibration_pins2.py",
                     "-k", CALIBRATION_SLOW]),
    # one core: the runner tests that start worker pools or subprocesses are left out
    # (tests/test_store_pins.py covers in-process what they reach of store.py)
    "store": (["spart_uq/runner/store.py"],
              ["tests/test_runner.py", "tests/test_store_pins.py",
               "tests/test_required_columns.py", "tests/test_store_pins2.py", "-k",
               "not dask and not loky and not worker and not killed_run and not cli_interrupted"
               " and not task_error and not on_chunk and not scheduler"]),
    "config": (["spart_uq/studies/config.py"],
               ["tests/test_validation_rules.py", "tests/test_config_pins.py"]),
    # numba off (ENV): mutmut's trampoline cannot be compiled by numba, nor rebound by
    # kernels._bind, so the mutants run the numpy code; the tests that need the kernels
    # (test_kernels.py, the numba comparisons of test_thrust_fast.py) are left out
    "numerics": (["spart_uq/numerics/*"],
                 ["tests/test_closed_form.py", "tests/test_edge_regimes.py",
                  "tests/test_fast_paths.py", "tests/test_accuracy.py", "tests/test_thrust_fast.py",
                  "tests/test_model.py", "tests/test_spin_down_pins.py", "tests/test_rows_pins.py",
                  "tests/test_numerics_pins.py", "tests/test_thrust_pins.py",
                  "tests/test_numerics_pins3.py", "tests/test_numerics_pins2.py",
                  "tests/test_numerics_pins4.py", "tests/test_numerics_pins5.py",
                  "tests/test_gauss_tables.py", "tests/test_numerics_pins6.py", "tests/test_cubic_polish.py",
                  "tests/test_reference_pins.py",
                  "-k", "not numba_kernel"]),
    # the chunk processes' malloc settings, and a chunk's Arrow schema and columns
    "heap": (["spart_uq/runner/heap.py"], ["tests/test_heap.py"]),
    # the usable cores and the command's one BLAS thread
    "cores": (["spart_uq/cores.py"], ["tests/test_cores.py"]),
    # the analysis's columns gathered as the chunks are stored
    "gather": (["spart_uq/runner/gather.py"], ["tests/test_gather.py"]),
    # the report's sentences, and the ranks of its rank correlations
    "findings": (["spart_uq/studies/findings.py"],
                 ["tests/test_figures_fast.py", "tests/test_report.py", "tests/test_gather.py",
                  "tests/test_golden.py", "-k", "not stream and not table and not chunk"]),
    "evaluate": (["spart_uq/studies/evaluate.py"],
                 ["tests/test_chunk_schema.py", "tests/test_chunk_table.py",
                  "tests/test_chunk_task.py", "tests/test_gain_pins2.py",
                  "tests/test_required_columns.py", "tests/test_store_pins2.py"]),
}
#: target -> environment variables set for its mutmut run
ENV = {"numerics": {"SPART_UQ_NO_NUMBA": "1"}}
SCRATCH = Path("/tmp") / "spart_uq_mutation"
#: mutmut's statuses that count as killed: a test failed, or the mutant ran past its
#: CPU limit (an endless loop; mutmut's SIGXCPU, then SIGKILL, which it calls segfault)
KILLED = {"killed", "timeout", "segfault"}


def mutmut_section(modules, tests):
    """The [tool.mutmut] TOML of one target."""
    lst = lambda xs: "[" + ", ".join(f'"{x}"' for x in xs) + "]"  # noqa: E731
    return (f'\n[tool.mutmut]\nsource_paths = ["spart_uq"]\nonly_mutate = {lst(modules)}\n'
            f'also_copy = ["docs", "studies", "benchmarks"]\n'
            f'pytest_add_cli_args = ["-p", "no:cacheprovider", "-p", "no:randomly", "-q", '
            f'"-p", "benchmarks._mutmut_tqdm"]\n'
            f"pytest_add_cli_args_test_selection = {lst(tests)}\n")


def prepare(target, work, only=None):
    """A scratch copy of the tracked tree (and this checkout's edits) for ``target``.

    ``only``: file names (``analysis.py``) or paths; the target's modules are cut to those.
    """
    if work.exists():
        shutil.rmtree(work)
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO,
                           capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (REPO / f).is_file():
            (work / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / f, work / f)
    modules, tests = TARGETS[target]
    if only:
        modules = select_modules(target, only)
    # test files not written yet are left out; options (-m, -k and their values) stay
    tests = [t for t in tests if not t.startswith("tests/") or (work / t).exists()]
    text = (work / "pyproject.toml").read_text()
    start = text.find("\n[tool.mutmut]")
    if start >= 0:   # the repository's all-targets section is replaced by the target's
        end = text.find("\n[", start + 1)
        text = text[:start] + (text[end:] if end >= 0 else "")
    (work / "pyproject.toml").write_text(text + mutmut_section(modules, tests))


def target_files(target):
    """The module paths of ``target`` (its globs expanded)."""
    return sorted({str(f.relative_to(REPO)) for m in TARGETS[target][0] for f in REPO.glob(m)})


def select_modules(target, only):
    """The modules of ``target`` named by ``only`` (file names or paths); may be none."""
    return [f for f in target_files(target) if Path(f).name in only or f in only]


def scratch_folder(scratch, target, only=None):
    """The scratch copy of one run: ``scratch``/target, or target+modules with ``only``.

    Two runs of one target on different modules (``--only coast.py`` and ``--only
    simulate.py``) may be made at once by different people; each gets its own folder,
    since ``prepare`` first deletes the folder it copies into.
    """
    if not only:
        return scratch / target
    return scratch / "+".join([target] + [Path(m).stem for m in sorted(only)])


def verdicts(work):
    """{mutant name: verdict} from mutmut's result files in ``work``/mutants."""
    from mutmut.stats import status_by_exit_code
    out = {}
    for meta in (work / "mutants").rglob("*.meta"):
        data = json.loads(meta.read_text())
        for name, code in data.get("exit_code_by_key", {}).items():
            status = status_by_exit_code[code]
            out[name] = "killed" if status in KILLED else status
    return out


def run_target(target, max_children, keep, scratch=SCRATCH, only=None):
    if only and not select_modules(target, only):
        print(f"{target}: none of {', '.join(only)} in it; skipped")
        return 0, 0
    work = scratch_folder(scratch, target, only)
    prepare(target, work, only)
    t = time.perf_counter()
    log = work / "mutmut.log"   # mutmut's progress, to follow a long run with `tail -f`
    with open(log, "w") as out:
        proc = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children",
                               str(max_children)], cwd=work, stdout=out, stderr=subprocess.STDOUT,
                              env={**os.environ, **ENV.get(target, {})})
    elapsed = time.perf_counter() - t
    v = verdicts(work)
    if proc.returncode and not v:
        print(log.read_text()[-6000:])
        raise SystemExit(f"{target}: mutmut failed (exit {proc.returncode})")
    counts = {k: sum(1 for x in v.values() if x == k) for k in sorted(set(v.values()))}
    killed, survived = counts.get("killed", 0), counts.get("survived", 0)
    score = killed / (killed + survived) if killed + survived else float("nan")
    print(f"{target}: {len(v)} mutants, {counts}; score {score:.1%} "
          f"(killed / (killed + survived)), {elapsed / 60:.1f} min")
    for name in sorted(n for n, x in v.items() if x != "killed"):
        print(f"  {v[name]}: {name}")
    if not keep:
        shutil.rmtree(work / "mutants", ignore_errors=True)
    return killed, survived


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("targets", nargs="*", help=f"targets (default: all): {', '.join(TARGETS)}")
    p.add_argument("--max-children", type=int, default=1,
                   help="parallel mutant runs (default 1: one core)")
    p.add_argument("--only", nargs="+", metavar="MODULE",
                   help="mutate only these modules of the target(s) (file names, e.g. analysis.py)")
    p.add_argument("--scratch", type=Path, default=SCRATCH,
                   help=f"folder of the scratch copies (default {SCRATCH})")
    p.add_argument("--keep", action="store_true",
                   help=f"keep the mutants ({SCRATCH}/<target>/mutants, or <target>+<modules> with "
                        "--only), to inspect with `mutmut show NAME`")
    args = p.parse_args(argv)
    unknown = sorted(set(args.targets) - set(TARGETS))
    if unknown:
        p.error(f"unknown target(s) {unknown}; allowed: {', '.join(TARGETS)}")
    if args.only:
        targets = args.targets or list(TARGETS)
        known = {Path(f).name for t in targets for f in target_files(t)} | {
            f for t in targets for f in target_files(t)}
        if set(args.only) - known:
            p.error(f"--only: {sorted(set(args.only) - known)} in none of the targets; "
                    f"allowed: {', '.join(sorted(Path(f).name for f in known if '/' in f))}")
    total = [0, 0]
    for target in args.targets or list(TARGETS):
        k, s = run_target(target, args.max_children, args.keep, args.scratch, args.only)
        total[0] += k
        total[1] += s
    if sum(total):
        print(f"all: {total[0]} killed, {total[1]} survived; "
              f"score {total[0] / sum(total):.1%}")


if __name__ == "__main__":
    main()
