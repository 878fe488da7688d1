"""What every local worker process needs before its first chunk, loaded once.

Imported by the forkserver that :mod:`spart_uq.runner.pools` starts: each loky
worker is then forked from that server with numpy, pyarrow, the package and the
base variant's numba kernels already loaded, instead of importing and loading
them itself (docs/benchmarks.md).  Not pandas: a study's chunks go from the
solver's arrays to Arrow without it
(:meth:`~spart_uq.studies.evaluate.Evaluator.table`), and its import was a large
share of the preload that the first workers wait for.  Importing this module
anywhere else costs the same once and changes nothing.
"""
from __future__ import annotations

import contextlib

from . import store  # noqa: F401  (numpy and pyarrow: what storing a chunk needs)


def warm() -> None:
    """Run the default spin-gain model on two rows (:func:`~spart_uq.studies.evaluate.warm_up`):
    loads numba's kernels from its cache (or compiles them), and numba's own
    start-up with them.  Importing the module of a study's chunk task here saves
    each worker importing it for its first chunk."""
    from ..studies.evaluate import warm_up
    warm_up([({}, {})], needs_gain=True)


# A failure here must not stop the server: each chunk meets it again, with its traceback.
with contextlib.suppress(Exception):
    warm()
