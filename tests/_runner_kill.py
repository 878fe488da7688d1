"""Start a slow chunked run; tests/test_runner.py kills it with SIGKILL midway.

Usage: python tests/_runner_kill.py OUT_DIR N_CHUNKS ROWS SEED DELAY JOBS
"""

import functools
import sys

from _runner_tasks import slow_task

from spart_uq.runner import run_chunks


def main(argv: list[str]) -> None:
    out_dir, n_chunks, rows, seed, delay, jobs = argv
    task = functools.partial(slow_task, seed=int(seed), rows=int(rows), delay=float(delay))
    fingerprint = {"seed": int(seed), "rows_per_chunk": int(rows), "n_chunks": int(n_chunks)}
    run_chunks(
        task, int(n_chunks), out_dir=out_dir, fingerprint=fingerprint,
        jobs=int(jobs), progress=False,
    )


if __name__ == "__main__":
    main(sys.argv[1:])
