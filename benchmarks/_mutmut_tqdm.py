"""pytest plugin for the mutation runs (benchmarks/mutation.py): tqdm without its process lock.

mutmut forks every mutant's test run from one parent, and tqdm's write lock holds
a multiprocessing RLock, a semaphore that all those forks share.  A mutant killed
while it draws a bar (its CPU limit) leaves the semaphore held, and every later
mutant that draws a bar then waits on it until its own time limit: counted killed,
by no test.  The mutants' runs are one process each, so tqdm's thread lock suffices.
"""
import tqdm.std

tqdm.std.TqdmDefaultWriteLock.mp_lock = None   # create_mp_lock sees it set and makes none
tqdm.std.tqdm.set_lock(tqdm.std.TqdmDefaultWriteLock())
