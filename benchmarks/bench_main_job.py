"""The main job, as a user waits for it: ``spart-uq run studies/sobol_gain.toml``.

    python benchmarks/bench_main_job.py             # 3 of each, numba's cache filled first
    python benchmarks/bench_main_job.py --repeat 5

Each run is the whole command in its own process, into a temporary folder:

- ``fresh``: ``--fresh`` with numba's cache filled (a first run before them
  fills it): every model run computed -- the issue's "warm" main job;
- ``rerun``: the same command again without ``--fresh``: the chunks are reused,
  the analysis, figures and report made anew;
- ``one core``: ``taskset -c 0 ... --jobs 1 --fresh``, the baseline in the same
  run: what the second core buys.

Printed: the wall time of each (best and median of --repeat), the phases that
the report's timings table gives for the last fresh run (start-up, sampling,
model, analysis, figures, writing), the speed-up over one core, and the goal
(fresh under 5 s on 2 cores).
"""
from __future__ import annotations

import argparse
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "sobol_gain.toml"
PHASES = ("start-up", "sampling", "model", "analysis", "figures", "writing")


def command(out, *extra, one_core=False):
    cmd = [sys.executable, "-m", "spart_uq.terminal", "run", str(STUDY), "--out", str(out),
           "--quiet", *extra]
    return ["taskset", "-c", "0", *cmd] if one_core else cmd


def wall(cmd):
    t = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def phases(out):
    """{phase: seconds} from the Timings table of ``out``/report.md."""
    text = (out / "report.md").read_text(encoding="utf-8").split("Timings.", 1)[1]
    rows = dict(re.findall(r"^\| ([^|]+?) \| ([0-9.e+-]+) \|", text, re.MULTILINE))
    return {p: float(rows[p]) for p in PHASES if p in rows}


def line(label, times):
    return (f"{label:34s} best {min(times):6.2f} s, median {statistics.median(times):6.2f} s "
            f"({len(times)} runs)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each kind")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sobol_gain"
        wall(command(out, "--fresh"))          # fills numba's cache where it is empty
        fresh = [wall(command(out, "--fresh")) for _ in range(args.repeat)]
        parts = phases(out)
        rerun = [wall(command(out)) for _ in range(args.repeat)]
        single = ([wall(command(Path(tmp) / "one", "--fresh", "--jobs", "1", one_core=True))
                   for _ in range(args.repeat)] if shutil.which("taskset") else [])
    print(line("fresh, numba cache filled (jobs 2)", fresh))
    print("  its phases (the last run's report): "
          + ", ".join(f"{p} {parts[p]:.2f} s" for p in PHASES if p in parts))
    print(line("rerun over its chunks", rerun))
    if single:
        print(line("fresh, taskset -c 0 --jobs 1", single))
        print(f"speed-up of the whole command on 2 cores against one core: "
              f"{statistics.median(single) / statistics.median(fresh):.2f}x (medians)")
    print(f"goal: fresh under 5 s on 2 cores: {'met' if min(fresh) < 5 else 'not met'} "
          f"(best {min(fresh):.2f} s)")


if __name__ == "__main__":
    main()
