"""scipy's SuperLU as a backend: MMD on A^T + A, with or without threshold pivoting."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from beamfem.linsolve._base import SMALL_N, LinearSolver

class SuperLUSolver(LinearSolver):
    """scipy's SuperLU. ``ordering`` MMD_AT_PLUS_A or COLAMD, ``pivot`` = diag_pivot_thresh.

    Pattern reuse (n >= SMALL_N): the column permutation of the first factorization is kept
    and later matrices are factored pre-permuted with the NATURAL ordering; below SMALL_N the
    re-indexing costs more than the ordering.  The first matrix of a pattern is factored that
    way too (one extra factorization per pattern): the fill-reducing path and the pre-permuted
    one differ in round-off, and a result must not depend on whether the solver had seen the
    pattern before (a resumed run starts with a fresh solver; ``tests/test_linsolve.py``).
    """

    def __init__(self, name="superlu", ordering="MMD_AT_PLUS_A", pivot=0.01, symmetric_mode=True):
        super().__init__()
        self.name = name
        self.ordering = ordering
        self.pivot = pivot
        self.symmetric_mode = symmetric_mode
        self._perm = None
        self._lu = None

    def factorize(self, A):
        A = sp.csc_matrix(A)
        opts = dict(SymmetricMode=self.symmetric_mode)
        reuse = A.shape[0] >= SMALL_N and self.symmetric_mode and self.ordering != "NATURAL"
        if reuse and (not self._same_pattern(A) or self._perm is None):
            lu = splu(A, permc_spec=self.ordering, diag_pivot_thresh=self.pivot, options=opts)
            # symmetric mode permutes rows and columns alike (before pivoting)
            # A Pc^T with Pc[i, perm_c[i]] = 1: column i goes to position perm_c[i]
            self._perm = np.argsort(lu.perm_c)
        if reuse:
            p = self._perm
            self._lu = splu(A[p][:, p], permc_spec="NATURAL", diag_pivot_thresh=self.pivot, options=opts)
            self._p = p
        else:
            self._same_pattern(A)
            self._lu = splu(A, permc_spec=self.ordering, diag_pivot_thresh=self.pivot, options=opts)
            self._p = None
        # (no pivot check here: extracting U costs more than the factorization of a small
        # matrix; CheckedSolver checks every solution's backward error instead)

    def solve(self, b):
        b = np.asarray(b, dtype=float)
        if self._p is None:
            return self._lu.solve(b)
        p = self._p
        x = np.empty_like(b)
        x[p] = self._lu.solve(b[p])
        return x
