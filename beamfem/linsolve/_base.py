"""The backend protocol, the errors, and the sparse helpers every linear-solver module shares."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from beamfem import _sparse_kernels as _sk

# below this many unknowns "auto" uses a dense LU (SuperLU as fallback): PARDISO's per-call
# overhead and scipy's sparse bookkeeping exceed the dense O(n^3) work there
# (docs/benchmarks.md, section 1)
SMALL_N = 600


class LinearSolverError(np.linalg.LinAlgError):
    """No backend in the chain factorized A or met the residual check."""


class LinearSolverFallback(UserWarning):
    """A backend failed (raised, or its residual was too large) and the next one served."""


class LinearSolver:
    """Protocol: ``factorize(A)`` then ``solve(b) -> x`` any number of times.

    Backends reuse their symbolic analysis (ordering, elimination tree) while
    ``A.indptr`` and ``A.indices`` are unchanged between calls to factorize.
    """

    name = "abstract"
    symmetric = False  # True: factors the symmetric part of A
    spd_only = False   # True: Cholesky, fails on indefinite matrices
    single = False     # True: float32 factors, to serve only under refinement in double

    def __init__(self):
        self._pattern = None
        self.analyses = 0  # how many symbolic analyses were done

    def _same_pattern(self, A) -> bool:
        p = self._pattern
        same = p is not None and _same_arrays(p, A)
        if not same:
            self._pattern = (A.indptr.copy(), A.indices.copy(), A.indptr, A.indices)
            self.analyses += 1
        return same

    def start_solve(self) -> None:
        """A new nonlinear solve begins (``beamfem.newton``): a solver that adapts to the tangents
        of one solve forgets the last one's, so that a solve's result does not depend on the
        solves before it (a resumed run repeats an uninterrupted one)."""

    def factorize(self, A) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def solve(self, b: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError


def _same_memory(a, b):
    """a and b are the same elements of the same buffer (the same array, or a full view of it)."""
    return (a.dtype == b.dtype and a.shape == b.shape and a.strides == b.strides
            and a.__array_interface__["data"][0] == b.__array_interface__["data"][0])


def _same_arrays(p, A):
    """True if (copied indptr, copied indices, source indptr, source indices) ``p`` is A's pattern.

    Arrays over the same memory as the recorded sources (an ``Assembler``'s matrices share its
    pattern arrays, scipy's constructors make views of them) are taken as the same pattern without
    comparing 2.5 M entries: pattern arrays are never modified in place here, and the sources are
    held, so their memory is not reused.  Other arrays are compared with the copies."""
    if _same_memory(A.indptr, p[2]) and _same_memory(A.indices, p[3]):
        return True
    return (p[0].shape == A.indptr.shape and p[1].shape == A.indices.shape
            and np.array_equal(p[0], A.indptr) and np.array_equal(p[1], A.indices))


def _csr(A):
    A = sp.csr_matrix(A) if not (sp.issparse(A) and A.format == "csr") else A
    if not A.has_sorted_indices:
        A = A.sorted_indices()
    if A.dtype != np.float64:
        A = A.astype(np.float64)
    return A


def _residual(A, x, b):
    """``(A x - b, max |A x - b|)`` (CSR A): one compiled pass for vectors, the same digits as
    scipy (``_sparse_kernels.residual``); several right-hand sides through scipy."""
    if x.ndim == 1 and b.ndim == 1:
        return _sk.residual(A.indptr, A.indices, A.data, x, b)
    r = A @ x - b
    return r, (np.abs(r).max() if r.size else 0.0)


def _sym_part(A):
    """(A + A^T)/2 on the union pattern, CSR with sorted indices."""
    S = ((A + A.T) * 0.5).tocsr()
    S.sort_indices()
    return S
