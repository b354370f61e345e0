"""The compiled CSR assembler against the previous NumPy implementation (np.unique + np.bincount)."""
import numpy as np
import pytest
import scipy.sparse as sp

from beamfem.assembly import Assembler, apply_dirichlet, apply_dirichlet_scaled


class ReferenceAssembler:
    """Reference: the concatenated blocks binned with np.bincount (the summation order
    ``Assembler.matrix`` keeps)."""

    def __init__(self, ndof, dofmaps):
        self.ndof = int(ndof)
        self.dofmaps = [np.asarray(d, np.int64) for d in dofmaps]
        rows = np.concatenate([np.repeat(d, d.shape[1], axis=1).ravel() for d in self.dofmaps] + [np.arange(ndof)])
        cols = np.concatenate([np.tile(d, (1, d.shape[1])).ravel() for d in self.dofmaps] + [np.arange(ndof)])
        keys = rows * self.ndof + cols
        ukeys, self._pos = np.unique(keys, return_inverse=True)
        r = ukeys // self.ndof
        self.indices = (ukeys % self.ndof).astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=self.ndof))]).astype(np.int32)
        self.nnz = len(ukeys)
        self.row_of_entry = r
        self.diag_pos = self._pos[len(keys) - ndof:]

    def matrix(self, blocks):
        vals = np.concatenate([b.reshape(-1) for b in blocks] + [np.zeros(self.ndof)])
        return np.bincount(self._pos, weights=vals, minlength=self.nnz)

    def vector(self, vecs):
        out = np.zeros(self.ndof)
        for d, v in zip(self.dofmaps, vecs):
            np.add.at(out, d.ravel(), v.ravel())
        return out


def _maps(rng, ndof, spec):
    """DOF maps (ne, nd) with DOFs shared between elements and groups; some rows repeat a DOF."""
    maps = []
    for ne, nd in spec:
        d = np.stack([rng.choice(ndof, nd, replace=False) for _ in range(ne)]) if ne else np.zeros((0, nd), np.int64)
        if ne > 2:
            d[1] = d[0]  # a duplicated element: every entry of its block is a duplicate
        maps.append(d)
    return maps


@pytest.mark.parametrize("spec", [
    [(40, 6)],
    [(60, 12), (30, 3), (25, 18)],
    [(50, 6), (0, 42), (20, 42), (7, 1)],   # an empty group, 1-DOF groups
])
def test_same_as_reference(spec):
    rng = np.random.default_rng(len(spec))
    ndof = 97  # some DOFs in no element: diagonal-only rows
    maps = _maps(rng, ndof, spec)
    new, ref = Assembler(ndof, maps), ReferenceAssembler(ndof, maps)
    assert new.nnz == ref.nnz
    np.testing.assert_array_equal(new.indptr, ref.indptr)
    np.testing.assert_array_equal(new.indices, ref.indices)
    np.testing.assert_array_equal(new.diag_pos, ref.diag_pos)
    np.testing.assert_array_equal(new.row_of_entry, ref.row_of_entry)
    for _ in range(3):
        blocks = [rng.normal(size=(d.shape[0], d.shape[1], d.shape[1])) * 10.0 ** rng.integers(-6, 7) for d in maps]
        vecs = [rng.normal(size=d.shape) for d in maps]
        A = new.matrix(blocks)
        # same summation order: equal bit for bit (round-off is the stated tolerance; 0 is measured)
        np.testing.assert_allclose(A.data, ref.matrix(blocks), rtol=1e-15, atol=0)
        np.testing.assert_allclose(new.vector(vecs), ref.vector(vecs), rtol=1e-15, atol=0)
        # and the matrix is the plain sum of the blocks
        dense = np.zeros((ndof, ndof))
        for d, b in zip(maps, blocks):
            for e in range(d.shape[0]):
                dense[np.ix_(d[e], d[e])] += b[e]
        np.testing.assert_allclose(A.toarray(), dense, rtol=1e-12, atol=1e-12 * np.abs(dense).max())
        assert A.has_sorted_indices


def test_non_contiguous_blocks_and_dirichlet():
    rng = np.random.default_rng(5)
    ndof = 30
    maps = _maps(rng, ndof, [(10, 6), (5, 4)])
    new, ref = Assembler(ndof, maps), ReferenceAssembler(ndof, maps)
    big = rng.normal(size=(10, 6, 12))
    blocks = [big[:, :, ::2], rng.normal(size=(5, 4, 4)).astype(np.float32)]  # strided, float32
    np.testing.assert_allclose(new.matrix(blocks).data, ref.matrix([np.ascontiguousarray(b, float) for b in blocks]),
                               rtol=1e-15, atol=0)
    fixed = np.zeros(ndof, bool)
    fixed[[0, 7, 29]] = True
    A = new.matrix([np.ones((10, 6, 6)), np.ones((5, 4, 4))])
    rhs = np.ones(ndof)
    apply_dirichlet(A, rhs, new.dirichlet_masks(fixed), scale=3.0)
    D = A.toarray()
    for i in np.nonzero(fixed)[0]:
        assert D[i, i] == 3.0 and np.count_nonzero(D[i]) == 1 and np.count_nonzero(D[:, i]) == 1
    assert np.all(rhs[fixed] == 0.0)


def test_dirichlet_scaled_takes_the_largest_diagonal_magnitude():
    """The fixed rows' diagonal is max |A_ii| before the fixing (a free row's -7 here), and 1 for a
    matrix whose diagonal is zero."""
    rng = np.random.default_rng(8)
    ndof = 12
    maps = _maps(rng, ndof, [(6, 4)])
    asm = Assembler(ndof, maps)
    fixed = np.zeros(ndof, bool)
    fixed[[2, 9]] = True
    A = asm.matrix([rng.uniform(-1, 1, size=(6, 4, 4))])
    free_diag = np.nonzero(~fixed & (A.diagonal() != 0))[0][0]
    A[free_diag, free_diag] = -7.0
    rhs = np.ones(ndof)
    apply_dirichlet_scaled(A, rhs, asm.dirichlet_masks(fixed))
    assert np.all(A.diagonal()[fixed] == 7.0) and np.all(rhs[fixed] == 0.0)
    Z = asm.matrix([np.zeros((6, 4, 4))])
    apply_dirichlet_scaled(Z, np.ones(ndof), asm.dirichlet_masks(fixed))
    assert np.all(Z.diagonal()[fixed] == 1.0)
    # read at the pattern's diagonal positions or found by a pass over A: the same scale
    B = asm.matrix([rng.uniform(-1, 1, size=(6, 4, 4))])
    C = B.copy()
    apply_dirichlet_scaled(B, np.ones(ndof), asm.dirichlet_masks(fixed))
    apply_dirichlet_scaled(C, np.ones(ndof), tuple(asm.dirichlet_masks(fixed)))
    np.testing.assert_array_equal(B.data, C.data)



@pytest.mark.parametrize("chunks", [1, 2, 3, 7])
def test_threaded_scatter_equals_serial_bit_for_bit(chunks, monkeypatch):
    """The row-partitioned scatter (``_scatter_rows``) gives the serial scatter's data exactly,
    whatever the split of the rows: every entry receives its terms in the serial order."""
    from beamfem import assembly as am
    rng = np.random.default_rng(11)
    ndof = 211
    maps = _maps(rng, ndof, [(90, 21), (60, 42), (40, 12)])
    a = Assembler(ndof, maps)
    blocks = [rng.normal(size=(d.shape[0], d.shape[1], d.shape[1])) * 10.0 ** rng.integers(-6, 7, (d.shape[0], 1, 1))
              for d in maps]
    serial = np.zeros(a.nnz)
    for p, b in zip(a.positions, blocks):
        am._scatter_add(serial, p, am._flat(b))
    bounds = am._row_chunks(a._counts, chunks)
    assert bounds[0] == 0 and bounds[-1] == ndof and np.all(np.diff(bounds) >= 0)
    threaded = np.full(a.nnz, np.nan)  # the first group zeroes its chunks' entries
    for g, (d, p, b) in enumerate(zip(a.dofmaps, a.positions, blocks)):
        am._scatter_rows(threaded, p, am._flat(b), d, bounds, a.indptr, g == 0)
    np.testing.assert_array_equal(threaded, serial)
    monkeypatch.setattr(am, "PARALLEL_MIN_ENTRIES", 1)  # matrix() itself on the threaded path
    np.testing.assert_array_equal(a.matrix(blocks).data, serial)


def test_threaded_block_positions_equal_serial(monkeypatch):
    from beamfem import assembly as am
    rng = np.random.default_rng(12)
    ndof = 150
    maps = _maps(rng, ndof, [(70, 21), (33, 42)])
    serial = Assembler(ndof, maps)
    monkeypatch.setattr(am, "PARALLEL_MIN_ENTRIES", 1)
    threaded = Assembler(ndof, maps)
    for a, b in zip(serial.positions, threaded.positions):
        np.testing.assert_array_equal(a, b)
    for chunks in (1, 3, 5):
        p = np.empty_like(serial.positions[1])
        am._block_positions_chunked(p, serial.dofmaps[1], serial.indptr.astype(np.int64), serial.indices, chunks)
        np.testing.assert_array_equal(p, serial.positions[1])


@pytest.mark.parametrize("chunks", [1, 2, 3, 7])
def test_threaded_pattern_build_equals_serial(chunks):
    """The threaded raw fill and compaction (``_fill_row_entries_threaded``,
    ``_unique_rows_threaded``) give the serial loops' arrays exactly, whatever the row split."""
    from beamfem import assembly as am
    rng = np.random.default_rng(13)
    ndof = 233
    maps = _maps(rng, ndof, [(80, 21), (50, 42), (40, 12)]) + [np.arange(ndof, dtype=np.int64).reshape(-1, 1)]
    counts = np.zeros(ndof, np.int64)
    for d in maps:
        am._count_row_entries(counts, d)
    start = np.zeros(ndof + 1, np.int64)
    np.cumsum(counts, out=start[1:])
    bounds = am._row_chunks(counts, chunks)
    cols = [np.empty(int(start[-1]), np.int32) for _ in range(2)]
    fills = [start[:-1].copy() for _ in range(2)]
    for d in maps:
        am._fill_row_entries(cols[0], fills[0], d)
        am._fill_row_entries_threaded(cols[1], fills[1], d, bounds)
    np.testing.assert_array_equal(cols[0], cols[1])
    np.testing.assert_array_equal(fills[0], fills[1])
    ptrs = [np.empty(ndof + 1, np.int64) for _ in range(2)]
    serial = am._unique_rows(cols[0], start, ptrs[0])
    threaded = am._unique_rows_threaded(cols[1], start, ptrs[1], bounds)
    np.testing.assert_array_equal(serial, threaded)
    np.testing.assert_array_equal(ptrs[0], ptrs[1])
    # and it is the pattern: sorted unique columns of every row, symmetric
    A = sp.csr_matrix((np.ones(serial.size), serial, ptrs[0]), shape=(ndof, ndof))
    assert A.has_sorted_indices and (A != A.T).nnz == 0


def test_free_dofs_matrix_is_the_free_block_and_vectors_map_back():
    """``FreeDofs.matrix`` is K[free][:, free] entry for entry (sorted columns, the stored zeros of
    the fixed couplings gone), restrict/expand map vectors to and from the free DOFs; without
    fixed DOFs the masks carry no reduction."""
    rng = np.random.default_rng(11)
    ndof = 40
    maps = _maps(rng, ndof, [(25, 6), (8, 4)])
    asm = Assembler(ndof, maps)
    fixed = np.zeros(ndof, bool)
    fixed[[0, 3, 17, 18, 39]] = True
    masks = asm.dirichlet_masks(fixed)
    K = asm.matrix([rng.normal(size=(25, 6, 6)), rng.normal(size=(8, 4, 4))])
    Kf = masks.free.matrix(K)
    ref = K[~fixed][:, ~fixed].tocsr()
    ref.sort_indices()
    assert Kf.shape == (ndof - 5, ndof - 5)
    np.testing.assert_array_equal(Kf.indptr, ref.indptr)
    np.testing.assert_array_equal(Kf.indices, ref.indices)
    np.testing.assert_array_equal(Kf.data, ref.data)
    v = rng.normal(size=ndof)
    w = masks.free.expand(masks.free.restrict(v))
    np.testing.assert_array_equal(w[~fixed], v[~fixed])
    assert np.all(w[fixed] == 0.0)
    assert asm.dirichlet_masks(np.zeros(ndof, bool)).free is None
