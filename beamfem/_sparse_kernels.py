"""Compiled CSR kernels for the solvers' bookkeeping: transposition map, symmetric part, upper
triangle, row sums.

scipy does these with temporaries and single-threaded loops, and an assembly calls them thousands
of times (timings: ``benchmarks/bench_csr_kernels.py``, ``benchmarks/profile_assemble.py``).
``residual`` is the refinement's ``A x - b`` and its inf-norm in one pass on the threads, each row
summed in scipy's order, so bit for bit.  The symmetric part
and the gathers compute what numpy does, so they are equal bit for bit
(``tests/test_sparse_kernels.py``); the parallel loops split entries or rows, never a sum.
``max_abs_row_sum``, the scale of the solvers' backward-error test, sums each row in order where
scipy sums pairwise: equal to round-off.
"""
import numba
import numpy as np
from numba import njit, prange

from beamfem._parallel import threaded


@njit(cache=True)
def transpose_positions(indptr, indices):
    """``(tpos, ok)``: ``tpos[k]`` = storage position of entry (j, i) for entry k = (i, j).

    For a structurally symmetric pattern with sorted columns: row j holds its columns i in
    increasing order, and rows i are visited in increasing order, so a cursor per row j walks it
    once.  ``ok`` is False (``tpos`` incomplete) if the pattern is not symmetric or not sorted.
    O(nnz).
    """
    n = indptr.size - 1
    nxt = np.empty(n, np.int64)
    for j in range(n):
        nxt[j] = indptr[j]
    tpos = np.empty(indices.size, np.int64)
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            p = nxt[j]
            if p >= indptr[j + 1] or indices[p] != i:
                return tpos, False
            tpos[k] = p
            nxt[j] = p + 1
    return tpos, True


@njit(cache=True, parallel=True)
def transpose_positions_threaded(indptr, indices, bounds):
    """``transpose_positions`` with chunk c walking the rows in ``[bounds[c], bounds[c+1])``: its
    cursor in row j starts at the first column >= bounds[c] (a binary search, the columns being
    sorted), so every chunk finds the positions the serial walk finds.  ``ok`` as there."""
    n = indptr.size - 1
    tpos = np.empty(indices.size, np.int64)
    good = np.ones(bounds.size - 1, np.bool_)
    for c in prange(bounds.size - 1):
        lo, hi = bounds[c], bounds[c + 1]
        nxt = np.empty(n, np.int64)
        for j in range(n):
            a, b = indptr[j], indptr[j + 1]
            while a < b:
                m = (a + b) // 2
                if indices[m] < lo:
                    a = m + 1
                else:
                    b = m
            nxt[j] = a
        i = lo
        while i < hi and good[c]:
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                p = nxt[j]
                if p >= indptr[j + 1] or indices[p] != i:
                    good[c] = False
                    break
                tpos[k] = p
                nxt[j] = p + 1
            i += 1
    return tpos, good.all()


PARALLEL_MIN_NNZ = 200_000  # below, the threads' start-up and binary searches cost more


def transposition(indptr, indices):
    """``transpose_positions``, on the threads for large patterns (rows split into ranges of
    about equal entries; the same map: each position is the transposed entry's, found by one
    chunk)."""
    if not threaded(indices.size, PARALLEL_MIN_NNZ):
        return transpose_positions(indptr, indices)
    t = numba.get_num_threads()
    cuts = np.searchsorted(indptr, indices.size * np.arange(1, t) / t)
    bounds = np.concatenate([[0], np.minimum(cuts, indptr.size - 1), [indptr.size - 1]]).astype(np.int64)
    return transpose_positions_threaded(indptr, indices, bounds)


@njit(cache=True, parallel=True)
def symmetric_values(data, tpos):
    """``0.5 * (data[k] + data[tpos[k]])``: the values of (A + A^T)/2 on A's symmetric pattern."""
    out = np.empty(data.size)
    for k in prange(data.size):
        out[k] = 0.5 * (data[k] + data[tpos[k]])
    return out


@njit(cache=True)
def upper_positions(indptr, indices):
    """``(positions, indptr_upper)``: storage positions of the entries with column >= row, in
    storage order, and the row pointers (int32) of the upper triangle they form."""
    n = indptr.size - 1
    count = 0
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            if indices[k] >= i:
                count += 1
    pos = np.empty(count, np.int64)
    up = np.empty(n + 1, np.int32)
    up[0] = 0
    m = 0
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            if indices[k] >= i:
                pos[m] = k
                m += 1
        up[i + 1] = m
    return pos, up


@njit(cache=True, parallel=True)
def gather(data, pos):
    """``data[pos]`` (float64)."""
    out = np.empty(pos.size)
    for k in prange(pos.size):
        out[k] = data[pos[k]]
    return out


@njit(cache=True, parallel=True)
def gather32(data, pos):
    """``data[pos]`` rounded to float32 (as ``astype(np.float32)``: to nearest)."""
    out = np.empty(pos.size, np.float32)
    for k in prange(pos.size):
        out[k] = np.float32(data[pos[k]])
    return out


@njit(cache=True, parallel=True)
def symmetric_gather(data, pos, tpos_of_pos):
    """``0.5 * (data[pos] + data[tpos_of_pos])``: the values of (A + A^T)/2 at the positions ``pos``
    (e.g. its upper triangle) in one pass, the digits of ``symmetric_values`` then ``gather``."""
    out = np.empty(pos.size)
    for k in prange(pos.size):
        out[k] = 0.5 * (data[pos[k]] + data[tpos_of_pos[k]])
    return out


@njit(cache=True, parallel=True)
def symmetric_gather32(data, pos, tpos_of_pos):
    """``symmetric_gather`` rounded to float32 (as ``astype``): ``symmetric_values`` then ``gather32``."""
    out = np.empty(pos.size, np.float32)
    for k in prange(pos.size):
        out[k] = np.float32(0.5 * (data[pos[k]] + data[tpos_of_pos[k]]))
    return out


@njit(cache=True, parallel=True)
def max_abs_diagonal(indptr, indices, data):
    """max_i |a_ii| of a CSR matrix (0 if no diagonal entry is stored): ``np.abs(A.diagonal()).max()``
    in one pass over the rows, without scipy's diagonal copy; duplicates of a diagonal entry are
    summed first, as scipy's ``diagonal`` does."""
    n = indptr.size - 1
    diag = np.zeros(n)
    for i in prange(n):
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            if indices[k] == i:
                s += data[k]
        diag[i] = abs(s)
    best = 0.0
    for i in range(n):
        if diag[i] > best:
            best = diag[i]
    return best


@njit(cache=True, parallel=True)
def max_abs_row_sum(indptr, data):
    """``||A||_inf`` = max over rows of sum |a_ik| (0 for an empty matrix); the rows on all
    threads, each summed in order (the max of exact row sums: the same whatever the split)."""
    n = indptr.size - 1
    sums = np.zeros(n)
    for i in prange(n):
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += abs(data[k])
        sums[i] = s
    best = 0.0
    for i in range(n):
        if sums[i] > best:
            best = sums[i]
    return best


@njit(cache=True, parallel=True)
def residual(indptr, indices, data, x, b):
    """``(r, max|r|)`` with ``r = A x - b`` for CSR A: each row summed in storage order from 0.0 and
    then b subtracted, as scipy's ``A @ x - b`` (the same digits); rows split over the threads."""
    n = indptr.size - 1
    r = np.empty(n)
    for i in prange(n):
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            s += data[k] * x[indices[k]]
        r[i] = s - b[i]
    m = 0.0
    for i in range(n):
        a = abs(r[i])
        if a > m or a != a:  # a NaN propagates (as np.abs(r).max())
            m = a
    return r, m
