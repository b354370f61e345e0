"""Global sparse assembly with a fixed pattern, and Dirichlet conditions applied in place.

The CSR pattern is built once per set of DOF maps; every element-block entry gets its position
in the CSR data array at that time, so each assembly is one pass that adds the blocks straight
into ``data`` (``data[pos[k]] += block_k``, compiled, in the blocks' memory order): no sorting, no
COO conversion, no concatenation of the blocks.

Order of summation: entries are added group by group in the order of ``dofmaps`` and, within a
group, in C order of the ``(ne, nd, nd)`` array: the order of ``np.bincount`` of the concatenated
blocks (``tests/test_assembly.py`` compares the two bit for bit).

With more than one numba thread the large groups are scattered row-partitioned
(``_scatter_rows``: each thread adds the block rows of its range of CSR rows, in the serial
order, so the data are the serial ones bit for bit) and their block positions computed per
element range; the raw entries of the pattern and their compaction likewise by row ranges (the
same arrays).  Timings: ``benchmarks/bench_csr_kernels.py``.
"""
import numba
import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from beamfem import _sparse_kernels as _sk
from beamfem._parallel import threaded

# block entries of a group from which ``matrix`` scatters it on all threads (row-partitioned,
# ``_scatter_rows``); below, the thread start-up costs more than the work
PARALLEL_MIN_ENTRIES = 200_000


@njit(cache=True)
def _count_row_entries(counts, dofmap):
    """counts[r] += nd for every occurrence of DOF r in an (ne, nd) map (row r gets nd columns)."""
    ne, nd = dofmap.shape
    for e in range(ne):
        for a in range(nd):
            counts[dofmap[e, a]] += nd


@njit(cache=True)
def _fill_row_entries(cols, fill, dofmap):
    """Append the columns of every block row of an (ne, nd) map to its CSR row (duplicates kept)."""
    ne, nd = dofmap.shape
    for e in range(ne):
        for a in range(nd):
            r = dofmap[e, a]
            k = fill[r]
            for b in range(nd):
                cols[k + b] = dofmap[e, b]
            fill[r] = k + nd


@njit(cache=True, inline="always")
def _dedupe_row(cols, lo, hi, r, mark, raw, k):
    """Append the columns of ``cols[lo:hi]`` (row r's raw entries) not yet seen in row r to
    ``raw[k:]``, in raw order (``mark[c] == r``: seen); returns the new end k."""
    for j in range(lo, hi):
        c = cols[j]
        if mark[c] != r:
            mark[c] = r
            raw[k] = c
            k += 1
    return k


@njit(cache=True)
def _unique_rows(cols, start, indptr):
    """Sorted unique columns of each row segment ``cols[start[r]:start[r+1]]``, compacted.

    Returns the column array; ``indptr`` (ndof + 1) receives the CSR row pointers.  Duplicates
    (a DOF shared by several elements: ~3 raw entries per unique one at paper scale) are dropped
    with a marker array, in raw order; the columns are then sorted by a transposition (a counting
    sort by column, rows visited in increasing order).  That gives the pattern's transpose with
    sorted columns, which is the pattern itself because every element block is square over one
    DOF set (the pattern is symmetric).  O(raw entries + nnz), no comparison sort.
    """
    n = start.size - 1
    raw = np.empty(cols.size, np.int32)
    mark = np.full(n, -1, np.int64)
    k = 0
    rp = np.empty(n + 1, np.int64)
    rp[0] = 0
    for r in range(n):
        k = _dedupe_row(cols, start[r], start[r + 1], r, mark, raw, k)
        rp[r + 1] = k
    # transpose: column counts, then rows appended in increasing order
    indptr[:] = 0
    for j in range(k):
        indptr[raw[j] + 1] += 1
    for r in range(n):
        indptr[r + 1] += indptr[r]
    fill = indptr[:-1].copy()
    out = np.empty(k, np.int32)
    for r in range(n):
        for j in range(rp[r], rp[r + 1]):
            c = raw[j]
            out[fill[c]] = r
            fill[c] += 1
    return out


@njit(cache=True, parallel=True)
def _fill_row_entries_threaded(cols, fill, dofmap, bounds):
    """``_fill_row_entries`` with chunk c filling the rows in ``[bounds[c], bounds[c+1])`` (every
    chunk scans the map, each row is written by one chunk in the serial order: the same array)."""
    ne, nd = dofmap.shape
    for c in prange(bounds.size - 1):
        lo, hi = bounds[c], bounds[c + 1]
        for e in range(ne):
            for a in range(nd):
                r = dofmap[e, a]
                if r >= lo and r < hi:
                    k = fill[r]
                    for b in range(nd):
                        cols[k + b] = dofmap[e, b]
                    fill[r] = k + nd


@njit(cache=True, parallel=True)
def _unique_rows_threaded(cols, start, indptr, bounds):
    """``_unique_rows`` on the threads, the same arrays: chunk c drops the duplicates of the rows
    in ``[bounds[c], bounds[c+1])`` (its own marker array), then writes the output rows (= columns,
    the pattern being symmetric) in that range, scanning all rows in increasing order."""
    n = start.size - 1
    cnt = np.empty(n, np.int64)
    raw = np.empty(cols.size, np.int32)
    for c in prange(bounds.size - 1):
        mark = np.full(n, -1, np.int64)
        for r in range(bounds[c], bounds[c + 1]):
            cnt[r] = _dedupe_row(cols, start[r], start[r + 1], r, mark, raw, start[r]) - start[r]
    # the pattern is symmetric: the column counts of the transpose are the row counts
    indptr[0] = 0
    for r in range(n):
        indptr[r + 1] = indptr[r] + cnt[r]
    out = np.empty(indptr[n], np.int32)
    for c in prange(bounds.size - 1):
        lo, hi = bounds[c], bounds[c + 1]
        fill = indptr[lo:hi].copy()
        for r in range(n):
            for j in range(start[r], start[r] + cnt[r]):
                col = raw[j]
                if col >= lo and col < hi:
                    out[fill[col - lo]] = r
                    fill[col - lo] += 1
    return out


@njit(cache=True)
def _block_positions(pos, dofmap, indptr, indices):
    """pos[(e*nd + a)*nd + b] = position of entry (dofmap[e,a], dofmap[e,b]) in the CSR data.

    Per block row the row's columns are first written into a dense column -> position table
    (row length ~50 writes), then the nd entries are looked up: cheaper than a binary search per
    entry for the 42-wide linker blocks.
    """
    ne, nd = dofmap.shape
    where = np.empty(indptr.size - 1, np.int64)
    for e in range(ne):
        for a in range(nd):
            r = dofmap[e, a]
            for k in range(indptr[r], indptr[r + 1]):
                where[indices[k]] = k
            base = (e * nd + a) * nd
            for b in range(nd):
                pos[base + b] = where[dofmap[e, b]]


@njit(cache=True, parallel=True)
def _block_positions_chunked(pos, dofmap, indptr, indices, n_chunks):
    """``_block_positions`` with the elements split into ``n_chunks`` ranges on the threads, each
    with its own column table (the positions are written once each: the same array)."""
    ne = dofmap.shape[0]
    for c in prange(n_chunks):
        lo, hi = (c * ne) // n_chunks, ((c + 1) * ne) // n_chunks
        if hi > lo:
            _block_positions(pos[lo * dofmap.shape[1] ** 2:hi * dofmap.shape[1] ** 2], dofmap[lo:hi], indptr, indices)


@njit(cache=True)
def _scatter_add(out, pos, vals):
    """out[pos[k]] += vals[k] for k in order (vals a flat view of a C-contiguous block array)."""
    for k in range(pos.size):
        out[pos[k]] += vals[k]


@njit(cache=True, parallel=True)
def _scatter_rows(out, pos, vals, dofmap, bounds, indptr, zero):
    """``_scatter_add`` of one group's blocks, split by CSR row: chunk c adds the block rows whose
    DOF lies in ``[bounds[c], bounds[c+1])``, in the serial order.  Every entry of ``out`` lies in
    one row, hence one chunk, and receives its terms in the same order as the serial loop: the
    result is the serial one bit for bit, whatever the number of chunks or threads.  ``zero``:
    each chunk first zeroes its rows' entries (``out`` may then come from ``np.empty``: the
    27 MB memset of a paper-scale tangent on the threads, not before them)."""
    ne, nd = dofmap.shape
    for c in prange(bounds.size - 1):
        lo, hi = bounds[c], bounds[c + 1]
        if zero:
            for k in range(indptr[lo], indptr[hi]):
                out[k] = 0.0
        for e in range(ne):
            for a in range(nd):
                r = dofmap[e, a]
                if r >= lo and r < hi:
                    base = (e * nd + a) * nd
                    for b in range(nd):
                        out[pos[base + b]] += vals[base + b]


def _row_chunks(counts, n_chunks):
    """Row bounds (n_chunks + 1,) splitting rows into ranges of about equal block entries."""
    cum = np.cumsum(counts)
    total = cum[-1] if cum.size else 0
    cuts = np.searchsorted(cum, total * np.arange(1, n_chunks) / n_chunks)
    return np.concatenate([[0], cuts, [counts.size]]).astype(np.int64)


def _flat(a):
    """A flat float64 view (a copy only if the array is not C-contiguous float64)."""
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1)


class Assembler:
    """CSR assembly for element groups given by DOF maps ``(ne, nd)`` (possibly empty).

    The pattern holds every entry of every element block plus the whole diagonal; columns are
    sorted within each row (as scipy's canonical CSR).  ``positions[g]`` (flat, ``ne * nd * nd``)
    maps group g's block entries to the data array.
    """

    def __init__(self, ndof, dofmaps):
        self.ndof = n = int(ndof)
        self.dofmaps = [np.ascontiguousarray(d, np.int64) for d in dofmaps]
        eye = np.arange(n, dtype=np.int64).reshape(-1, 1)  # the diagonal, always in the pattern
        maps = [d for d in self.dofmaps if d.size] + [eye]
        counts = np.zeros(n, np.int64)
        for d in maps:
            _count_row_entries(counts, d)
        start = np.zeros(n + 1, np.int64)
        np.cumsum(counts, out=start[1:])
        cols = np.empty(int(start[-1]), np.int32)
        fill = start[:-1].copy()
        # the raw entries and their compaction on the threads, by row ranges of equal raw entries
        # (the same arrays as the serial loops; their cost: docs/benchmarks.md, section 6)
        bounds = _row_chunks(counts, numba.get_num_threads()) if threaded(cols.size, PARALLEL_MIN_ENTRIES) else None
        for d in maps:
            if bounds is not None:
                _fill_row_entries_threaded(cols, fill, d, bounds)
            else:
                _fill_row_entries(cols, fill, d)
        indptr = np.empty(n + 1, np.int64)
        if bounds is not None:
            self.indices = _unique_rows_threaded(cols, start, indptr, bounds)
        else:
            self.indices = _unique_rows(cols, start, indptr)
        self.nnz = int(indptr[-1])
        self.indptr = indptr.astype(np.int32)
        # int32 positions halve the memory traffic of the scatter (the pattern is < 2^31 entries)
        ptype = np.int32 if self.nnz < 2 ** 31 - 1 else np.int64
        self.positions = []
        for d in self.dofmaps:
            p = np.empty(d.shape[0] * d.shape[1] ** 2, ptype)
            if threaded(p.size, PARALLEL_MIN_ENTRIES):
                _block_positions_chunked(p, d, indptr, self.indices, numba.get_num_threads())
            elif p.size:
                _block_positions(p, d, indptr, self.indices)
            self.positions.append(p)
        # row ranges of about equal work for the threaded scatter (the split does not change a bit)
        self._counts = counts
        self._bounds = None
        self.diag_pos = np.empty(n, ptype)
        _block_positions(self.diag_pos, eye, indptr, self.indices)
        self._row_of_entry = None  # built on first use, once per pattern (docs/benchmarks.md, section 6)

    def matrix(self, blocks):
        """CSR matrix from element blocks, one (ne, nd, nd) array per DOF map."""
        first = next((p.size for p in self.positions if p.size), 0)
        zero = threaded(first, PARALLEL_MIN_ENTRIES)  # the first group zeroes on the threads
        data = np.empty(self.nnz) if zero else np.zeros(self.nnz)
        for d, p, b in zip(self.dofmaps, self.positions, blocks):
            if threaded(p.size, PARALLEL_MIN_ENTRIES):
                _scatter_rows(data, p, _flat(b), d, self._row_bounds(), self.indptr, zero)
                zero = False
            elif p.size:
                _scatter_add(data, p, _flat(b))
        M = sp.csr_matrix((data, self.indices, self.indptr), shape=(self.ndof, self.ndof), copy=False)
        M.has_canonical_format = True  # sorted, no duplicates by construction: spares scipy's checks
        return M

    def _row_bounds(self):
        t = numba.get_num_threads()
        if self._bounds is None or self._bounds.size != t + 1:
            self._bounds = _row_chunks(self._counts, t)
        return self._bounds

    def vector(self, vecs):
        """Global vector from element vectors, one (ne, nd) array per DOF map."""
        out = np.zeros(self.ndof)
        for d, v in zip(self.dofmaps, vecs):
            if d.size:
                _scatter_add(out, d.reshape(-1), _flat(v))
        return out

    @property
    def row_of_entry(self):
        """The row of every stored entry (nnz,)."""
        if self._row_of_entry is None:
            self._row_of_entry = np.repeat(np.arange(self.ndof), np.diff(self.indptr))
        return self._row_of_entry

    def dirichlet_masks(self, fixed):
        """(entries to zero, diagonal positions, fixed DOF ids) for a bool (ndof,) mask, with the
        positions of the whole diagonal as ``.diagonal`` (``DirichletMasks``)."""
        fixed = np.asarray(fixed, bool)
        if not fixed.any():  # (a free problem, e.g. the periodic assembly: no pass over the entries)
            return DirichletMasks((np.zeros(self.nnz, bool), self.diag_pos[:0], np.zeros(0, np.int64)), self.diag_pos)
        zero = fixed[self.row_of_entry] | fixed[self.indices]
        free = FreeDofs(self.indptr, self.indices, self.row_of_entry, fixed, zero)
        return DirichletMasks((zero, self.diag_pos[fixed], np.nonzero(fixed)[0]), self.diag_pos, free)


class DirichletMasks(tuple):
    """``Assembler.dirichlet_masks``: the tuple (entries to zero, diagonal positions of the fixed
    DOFs, fixed DOF ids), ``diagonal``, the data positions of every diagonal entry of the
    assembler's pattern (the scale of ``apply_dirichlet_scaled`` without a pass over all entries),
    and ``free``: the ``FreeDofs`` of the pattern (None without fixed DOFs)."""

    def __new__(cls, parts, diagonal, free=None):
        out = super().__new__(cls, parts)
        out.diagonal = diagonal
        out.free = free
        return out

    def __reduce__(self):
        return DirichletMasks, (tuple(self), self.diagonal, self.free)


class FreeDofs:
    """The free rows and columns of a fixed-pattern system: ``K_ff`` by one gather of K's data
    into a pattern built once, and the maps of vectors to and from the free DOFs.

    Solving ``K_ff du_f = -R_f`` with ``du = 0`` at the fixed DOFs is the Dirichlet system of
    ``apply_dirichlet`` without its fixed rows.  Kept in the system, those rows' structural
    couplings (stored zeros) enter the fill-reducing ordering and the symbolic factorization: at
    paper scale (155598 DOFs, 9186 fixed) the pull's factorization needs 12.2 GFlop with them and
    8.9 without (docs/benchmarks.md, section 26).  The reduced pattern's columns stay sorted (the
    renumbering keeps their order).
    """

    def __init__(self, indptr, indices, row_of_entry, fixed, zero):
        fixed = np.asarray(fixed, bool)
        self.ndof = fixed.size
        self.index = np.nonzero(~fixed)[0]  # the free DOFs, increasing
        self.n = self.index.size
        ptype = np.int32 if indices.size < 2 ** 31 - 1 else np.int64
        self.positions = np.nonzero(~zero)[0].astype(ptype)  # entries of free rows and free columns
        renumber = np.full(self.ndof, -1, np.int32)
        renumber[self.index] = np.arange(self.n, dtype=np.int32)
        counts = np.bincount(row_of_entry[self.positions], minlength=self.ndof)[self.index]
        self.indptr = np.zeros(self.n + 1, np.int32)
        np.cumsum(counts, out=self.indptr[1:])
        self.indices = renumber[indices[self.positions]]

    def matrix(self, K):
        """``K[free][:, free]`` (CSR, sorted columns) of a matrix with the assembler's pattern."""
        data = _sk.gather(np.ascontiguousarray(K.data, np.float64), self.positions)
        M = sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n), copy=False)
        M.has_canonical_format = True
        return M

    def restrict(self, v):
        """The free entries of an (ndof,) vector."""
        return v[self.index]

    def expand(self, v_free):
        """The (ndof,) vector with ``v_free`` at the free DOFs and zeros at the fixed ones."""
        out = np.zeros(self.ndof)
        out[self.index] = v_free
        return out


def apply_dirichlet(A, rhs, masks, scale=1.0):
    """Replace fixed rows/columns of CSR ``A`` by ``scale`` times identity, zero their rhs (in place).

    Zeroing the columns keeps a symmetric matrix symmetric; the rhs needs no column correction
    because prescribed increments are zero.
    """
    zero, diag, fixed = masks
    A.data[zero] = 0.0
    A.data[diag] = scale
    rhs[fixed] = 0.0
    return A, rhs


def apply_dirichlet_scaled(A, rhs, masks):
    """``apply_dirichlet`` with the fixed rows' diagonal set to the largest |A_ii| (1 if A's
    diagonal is zero): a unit of the matrix's own size, so that the fixed rows neither dominate
    nor vanish in the solver's pivoting and backward-error checks.  With ``DirichletMasks`` of A's
    pattern the diagonal is read at its positions (~1/50 of a pass over A at paper scale), else
    found by one compiled pass over A."""
    diagonal = getattr(masks, "diagonal", None)
    if diagonal is not None and A.data.size == masks[0].size and diagonal.size == A.shape[0]:
        big = float(np.abs(A.data[diagonal]).max(initial=0.0))
    else:
        big = _sk.max_abs_diagonal(A.indptr, A.indices, A.data)
    return apply_dirichlet(A, rhs, masks, scale=big or 1.0)
