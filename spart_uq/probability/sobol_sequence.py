"""Scrambled Sobol' points without importing ``scipy.stats``.

:func:`scrambled_sobol` gives the points of ``scipy.stats.qmc.Sobol(d,
scramble=True, rng=seed).random(n)``, bit for bit (tests/test_sobol_sequence.py
compares them): the same direction numbers (scipy's own data file, Joe and Kuo's
D(6) set), the same random draws for the linear matrix scramble and the digital
shift, the same 30 bits.  scipy's engine lives in ``scipy.stats``, whose import
(every distribution and test of the package) is most of a Sobol' study's design
time, and the design is made by the parent before any worker can start; here
the points need numpy alone, and ``scipy.stats`` is imported later, beside the
model runs, by what needs it (the figures' seaborn).  Where scipy's data file
is not where this module looks for it, scipy's engine is used instead.
"""
from __future__ import annotations

import functools
import importlib.util
import os
import warnings

import numpy as np

BITS = 30    # scipy's default: points are multiples of 2^-30


@functools.lru_cache(maxsize=None)
def _joe_kuo():
    """(poly, vinit) of scipy's ``_sobol_direction_numbers.npz``, or None if absent."""
    spec = importlib.util.find_spec("scipy")   # finds the package without importing it
    if spec is None or not spec.submodule_search_locations:
        return None
    for folder in spec.submodule_search_locations:
        path = os.path.join(folder, "stats", "_sobol_direction_numbers.npz")
        if os.path.exists(path):
            with np.load(path) as data:
                return data["poly"].astype(np.uint64), data["vinit"].astype(np.uint64)
    return None


def direction_numbers(d, bits=BITS):
    """(d, bits) uint64: the unscrambled direction numbers of dimensions 1..d, each
    column scaled by its power of 2 (Bratley and Fox's recurrence, as scipy's
    ``_initialize_v``), or None where scipy's data file was not found."""
    tables = _joe_kuo()
    if tables is None or d > len(tables[0]):
        return None
    poly, vinit = (t[:d] for t in tables)
    v = np.zeros((d, bits), np.uint64)
    v[0] = 1      # dimension 1's polynomial is 1, of degree 0: every number stays 1
    m = np.array([int(p).bit_length() - 1 for p in poly])   # each polynomial's degree
    for j in range(bits):
        # the first m numbers of a dimension are its initial ones, the others follow
        # from the m before them: v_j = v_(j-m) ^ XOR_k [bit m-1-k of p] 2^(k+1) v_(j-k-1)
        init = j < m
        if init.any():
            v[init, j] = vinit[init, j]
        rec = np.nonzero(~init)[0]
        mr, pr = m[rec], poly[rec]
        new = v[rec, j - mr]
        for k in range(int(mr.max())):
            sel = mr > k
            bit = (pr[sel] >> (mr[sel] - 1 - k).astype(np.uint64)) & np.uint64(1)
            new[sel] ^= np.where(bit == 1, v[rec[sel], j - k - 1] << np.uint64(k + 1),
                                 np.uint64(0))
        v[rec, j] = new
    return v << np.arange(bits - 1, -1, -1, dtype=np.uint64)


def _scramble(v, rng, bits=BITS):
    """(scrambled direction numbers, shift): the linear matrix scramble (Matoušek's) and a
    digital shift, from ``rng`` in scipy's order of draws (the shift first)."""
    d = v.shape[0]
    shift = rng.integers(2, size=(d, bits), dtype=np.uint32) @ (2 ** np.arange(bits, dtype=np.uint32))
    ltm = np.tril(rng.integers(2, size=(d, bits, bits), dtype=np.uint32))
    ltm[:, np.arange(bits), np.arange(bits)] = 1
    # bit k of each direction number; row p of a matrix gives output bit bits-1-p
    # from the parity of its entries (read from the last column) against those bits
    vbits = ((v[:, :, None] >> np.arange(bits, dtype=np.uint64)) & np.uint64(1)).astype(np.int64)
    lower = ltm[:, :, ::-1].astype(np.int64)
    out_bits = np.einsum("dpk,djk->djp", lower, vbits) & 1
    weights = np.uint64(1) << np.arange(bits - 1, -1, -1, dtype=np.uint64)
    return (out_bits.astype(np.uint64) * weights).sum(axis=2, dtype=np.uint64), shift


def scrambled_sobol(d, n, seed):
    """(n, d) float64: the first n points of scipy's scrambled Sobol' sequence in
    d dimensions for the integer ``seed`` (``qmc.Sobol(d, scramble=True,
    rng=seed).random(n)``), with scipy's warning where n is not a power of 2.

    Point i is the shift XOR the scrambled direction numbers of the bits of i's
    Gray code, which is the point scipy's loop reaches after i steps.
    """
    v = direction_numbers(d)
    if v is None:
        from scipy.stats import qmc
        return qmc.Sobol(d=d, scramble=True, seed=seed).random(n)
    if n & (n - 1):
        warnings.warn("The balance properties of Sobol' points require n to be a power of 2.",
                      stacklevel=2)
    sv, shift = _scramble(v, np.random.default_rng(seed))
    gray = np.arange(n, dtype=np.uint64)
    gray ^= gray >> np.uint64(1)
    quasi = np.broadcast_to(shift.astype(np.uint64), (n, d)).copy()
    for b in range(int(n).bit_length()):   # every bit of a Gray code below 2^bits(n)
        on = ((gray >> np.uint64(b)) & np.uint64(1)).astype(bool)
        quasi[on] ^= sv[:, b]
    return quasi.astype(np.float64) * (1.0 / 2 ** BITS)
