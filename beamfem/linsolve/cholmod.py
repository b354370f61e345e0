"""CHOLMOD (cvxopt) and a dense LAPACK LU as backends."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from beamfem.linsolve._base import LinearSolver, _csr

class CholmodSolver(LinearSolver):
    """CHOLMOD (supernodal Cholesky, AMD/METIS) through ``cvxopt.cholmod``.

    ``symbolic`` once per pattern, ``numeric`` per factorize; SPD only: raises
    ArithmeticError on an indefinite matrix. Reads the lower triangle.
    """

    name = "cholmod"
    symmetric = True
    spd_only = True

    def __init__(self):
        super().__init__()
        import cvxopt
        import cvxopt.cholmod as cholmod

        self._cvx = cvxopt
        self._chol = cholmod
        self._F = None

    def _to_cvx(self, A):
        L = sp.tril(A, format="csc")
        L.sort_indices()
        cvx = self._cvx
        rows = L.indices.astype(np.int64)
        cols = np.repeat(np.arange(L.shape[1], dtype=np.int64), np.diff(L.indptr))
        try:
            return cvx.spmatrix(cvx.matrix(L.data), cvx.matrix(rows), cvx.matrix(cols), L.shape)
        except TypeError:  # pragma: no cover - platforms where C long is 32 bit
            return cvx.spmatrix(L.data.tolist(), rows.tolist(), cols.tolist(), L.shape)

    def analyze(self, A):
        """cholmod.symbolic (ordering, supernodal structure) for A's pattern."""
        A = _csr(A)
        self._same_pattern(A)
        self._F = self._chol.symbolic(self._to_cvx(A), uplo="L")

    def factorize(self, A):
        A = _csr(A)
        M = self._to_cvx(A)
        self._chol.options["supernodal"] = 2
        if not self._same_pattern(A) or self._F is None:
            self._F = self._chol.symbolic(M, uplo="L")
        try:
            self._chol.numeric(M, self._F)
        except ArithmeticError as exc:
            raise ArithmeticError(f"cholmod: not positive definite ({exc})") from exc

    def solve(self, b):
        b = np.asarray(b, dtype=float)
        B = self._cvx.matrix(np.array(b.reshape(b.shape[0], -1), dtype=float, order="F"))
        self._chol.solve(self._F, B)
        return np.array(B).reshape(b.shape)


# ---------------------------------------------------------------- registry
class DenseLUSolver(LinearSolver):
    """LAPACK LU (getrf, partial pivoting) of the densified matrix: for small systems only, where
    sparse bookkeeping costs more than the O(n^3) work (n < SMALL_DENSE_N)."""

    def __init__(self):
        super().__init__()
        self.name = "dense"

    def factorize(self, A):
        from scipy.linalg import lu_factor
        self._lu = lu_factor(A.toarray(), check_finite=False)

    def solve(self, b):
        from scipy.linalg import lu_solve
        return lu_solve(self._lu, np.asarray(b, dtype=float), check_finite=False)
