"""The compiled CSR kernels (beamfem/_sparse_kernels.py) equal scipy's results bit for bit."""
import numpy as np
import pytest
import scipy.sparse as sp

from beamfem import _sparse_kernels as sk


def _symmetric_pattern(n=300, density=0.03, seed=0):
    rng = np.random.default_rng(seed)
    P = sp.random(n, n, density=density, random_state=rng, format="csr")
    P = (P + P.T + sp.eye(n)).tocsr()
    P.sort_indices()
    # values are not symmetric: only the pattern is
    A = sp.csr_matrix((rng.standard_normal(P.nnz) * 10.0 ** rng.uniform(-6, 6, P.nnz), P.indices, P.indptr),
                      shape=P.shape)
    return A


def test_transpose_positions_and_symmetric_part():
    A = _symmetric_pattern()
    tpos, ok = sk.transpose_positions(A.indptr, A.indices)
    assert ok
    S_ref = ((A + A.T) * 0.5).tocsr()
    S_ref.sort_indices()
    S = sp.csr_matrix((sk.symmetric_values(A.data, tpos), A.indices, A.indptr), shape=A.shape)
    assert np.array_equal(S_ref.indices, S.indices)
    assert np.array_equal(S_ref.data, S.data)  # same formula, same rounding


def test_transpose_positions_refuses_an_unsymmetric_pattern():
    A = _symmetric_pattern().tolil()
    A[0, A.shape[0] - 1] = 1.0  # (0, n-1) without (n-1, 0)
    A[A.shape[0] - 1, 0] = 0.0
    A = A.tocsr()
    A.eliminate_zeros()
    A.sort_indices()
    _, ok = sk.transpose_positions(A.indptr, A.indices)
    assert not ok


def test_upper_triangle_gathers():
    A = _symmetric_pattern()
    pos, indptr = sk.upper_positions(A.indptr, A.indices)
    U_ref = sp.triu(A, format="csr")
    U_ref.sort_indices()
    assert np.array_equal(indptr, U_ref.indptr)
    assert np.array_equal(A.indices[pos], U_ref.indices)
    assert np.array_equal(sk.gather(A.data, pos), U_ref.data)
    assert np.array_equal(sk.gather32(A.data, pos), U_ref.data.astype(np.float32))


def test_symmetric_upper_gather_equals_symmetric_part_then_gather():
    """The one-pass gather of (A + A^T)/2's upper triangle from A (the float32 Cholesky's input)
    has the digits of the symmetric part followed by the upper-triangle gather, and scipy's."""
    A = _symmetric_pattern(seed=3)
    tpos, ok = sk.transpose_positions(A.indptr, A.indices)
    assert ok
    pos, _ = sk.upper_positions(A.indptr, A.indices)
    S = sk.symmetric_values(A.data, tpos)
    U_ref = sp.triu(((A + A.T) * 0.5).tocsr(), format="csr")
    U_ref.sort_indices()
    assert np.array_equal(sk.symmetric_gather(A.data, pos, tpos[pos]), sk.gather(S, pos))
    assert np.array_equal(sk.symmetric_gather(A.data, pos, tpos[pos]), U_ref.data)
    assert np.array_equal(sk.symmetric_gather32(A.data, pos, tpos[pos]), sk.gather32(S, pos))
    assert np.array_equal(sk.symmetric_gather32(A.data, pos, tpos[pos]), U_ref.data.astype(np.float32))


@pytest.mark.parametrize("index_dtype", [np.int32, np.int64])
def test_row_sum_norm_equals_scipy(index_dtype):
    A = _symmetric_pattern(seed=1)
    A = sp.csr_matrix((A.data, A.indices.astype(index_dtype), A.indptr.astype(index_dtype)), shape=A.shape)
    # a norm for the backward-error test only: scipy sums rows pairwise (np.add.reduceat), the
    # kernel in order, so they agree to round-off, not bit for bit
    assert sk.max_abs_row_sum(A.indptr, A.data) == pytest.approx(float(abs(A).sum(axis=1).max()), rel=1e-13)


@pytest.mark.parametrize("index_dtype", [np.int32, np.int64])
def test_max_abs_diagonal_equals_scipy(index_dtype):
    """The Dirichlet scale of a Newton tangent: scipy's max |diagonal| exactly, also with a
    duplicated diagonal entry (summed, as scipy does), a missing one, and unsorted columns."""
    A = _symmetric_pattern(seed=2).tolil()
    A[5, 5] = 0.0
    A = A.tocsr()
    A.eliminate_zeros()  # row 5 has no stored diagonal
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    rows, cols, vals = np.r_[rows, 7][::-1], np.r_[A.indices, 7][::-1], np.r_[A.data, -1e3][::-1]
    B = sp.csr_matrix((vals, (rows, cols)), shape=A.shape)  # duplicates summed by scipy here ...
    D = sp.csr_matrix((vals, cols.astype(index_dtype), np.r_[0, np.cumsum(np.bincount(rows, minlength=A.shape[0]))].astype(index_dtype)), shape=A.shape)
    order = np.argsort(rows, kind="stable")
    D = sp.csr_matrix((vals[order], cols[order].astype(index_dtype), D.indptr), shape=A.shape)  # ... kept here, unsorted
    assert D.nnz == B.nnz + 1 and not D.has_sorted_indices
    assert sk.max_abs_diagonal(D.indptr, D.indices, D.data) == float(np.abs(D.diagonal()).max())
    assert sk.max_abs_diagonal(B.indptr, B.indices, B.data) == float(np.abs(B.diagonal()).max())


def test_pattern_recognition_by_memory_and_by_value():
    """LinearSolver._same_pattern: views of the recorded arrays and equal copies are the same
    pattern (no new analysis); a changed pattern is not."""
    from beamfem.linsolve import LinearSolver
    A = _symmetric_pattern(n=50, seed=4)
    s = LinearSolver()
    assert not s._same_pattern(A) and s.analyses == 1
    view = sp.csr_matrix((2 * A.data, A.indices, A.indptr), shape=A.shape)  # scipy: views of A's arrays
    assert s._same_pattern(view)
    copy = sp.csr_matrix((A.data, A.indices.copy(), A.indptr.copy()), shape=A.shape)
    assert s._same_pattern(copy) and s.analyses == 1
    B = A.tolil()
    B[0, 49] = B[49, 0] = 1.0 if A[0, 49] == 0 else 0.0
    B = B.tocsr()
    B.eliminate_zeros()
    assert not s._same_pattern(B) and s.analyses == 2


def test_row_sum_norm_is_the_max_of_sequential_row_sums():
    """The threaded ``max_abs_row_sum`` equals the max of the rows summed in order, exactly."""
    rng = np.random.default_rng(9)
    A = sp.random(500, 500, density=0.05, random_state=3, format="csr") * 1e3
    A.data = A.data * rng.choice([-1.0, 1.0], A.nnz)
    sums = [sum(abs(v) for v in A.data[A.indptr[i]:A.indptr[i + 1]]) for i in range(500)]
    assert sk.max_abs_row_sum(A.indptr, A.data) == max(sums)
    assert sk.max_abs_row_sum(np.zeros(1, np.int32), np.zeros(0)) == 0.0


@pytest.mark.parametrize("index_dtype", [np.int32, np.int64])
def test_residual_equals_scipy_bit_for_bit(index_dtype):
    """``residual`` (the refinement's A x - b) sums each row in scipy's order: the same digits, and
    the inf-norm of them; a NaN in x reaches the norm."""
    A = _symmetric_pattern(seed=5)
    A = sp.csr_matrix((A.data, A.indices.astype(index_dtype), A.indptr.astype(index_dtype)), shape=A.shape)
    rng = np.random.default_rng(6)
    x, b = rng.standard_normal(A.shape[0]) * 1e3, rng.standard_normal(A.shape[0])
    r, m = sk.residual(A.indptr, A.indices, A.data, x, b)
    ref = A @ x - b
    assert np.array_equal(r, ref) and m == np.abs(ref).max()
    x[7] = np.nan
    assert np.isnan(sk.residual(A.indptr, A.indices, A.data, x, b)[1])


@pytest.mark.parametrize("chunks", [1, 2, 3, 8])
def test_threaded_transposition_equals_serial(chunks):
    A = _symmetric_pattern(n=400, seed=7)
    tpos, ok = sk.transpose_positions(A.indptr, A.indices)
    bounds = np.unique(np.linspace(0, A.shape[0], chunks + 1).astype(np.int64))
    tt, okt = sk.transpose_positions_threaded(A.indptr, A.indices, bounds)
    assert ok and okt and np.array_equal(tpos, tt)
    # an unsymmetric pattern is refused, as by the serial walk
    B = A.tolil()
    B[0, 399] = 1.0 if A[0, 399] == 0 else 0.0
    B[399, 0] = 0.0
    B = B.tocsr()
    B.eliminate_zeros()
    assert not sk.transpose_positions(B.indptr, B.indices)[1]
    assert not sk.transpose_positions_threaded(B.indptr, B.indices, bounds)[1]
