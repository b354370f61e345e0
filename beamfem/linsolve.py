"""Sparse direct linear solvers behind one small interface, chosen by measurement.

Use::

    solver = make_solver()            # kind="auto", symmetric=False, check_tol=1e-8
    solver.factorize(K)               # K: scipy sparse, n x n (CSR or CSC)
    du = solver.solve(-r)
    solver.factorize(K_new)           # same indptr/indices: symbolic analysis reused

Every solver returned by :func:`make_solver` is a :class:`CheckedSolver`: after
each solve it checks the normwise backward error
``||A x - b||_inf / (||A||_inf ||x||_inf + ||b||_inf) <= check_tol``;
when the check fails, or the factorization raises (Cholesky on an indefinite
tangent past buckling), it falls back to the next, more robust backend in its
chain, ending with a threshold-pivoting LU, warns once (``LinearSolverFallback``)
and counts it in ``fallbacks``. If the last backend fails too it raises
:class:`LinearSolverError` (a ``numpy.linalg.LinAlgError``) naming the residual.

``symmetric="refine"`` solves with A itself but factors only S = (A + A^T)/2
(Cholesky, else LDL^T) and refines ``x <- x + S^{-1}(b - A x)`` until the backward
error *against A* passes the check and ||A x - b|| <= ``REFINE_RTOL`` ||b||; when a refinement
step contracts the residual by less than 2x, flexible GMRES with the same factors
(``RESCUE_SOLVES``, ``beamfem._krylov``) gets the same tests, and only then does the chain fall
back (single precision: to the double factorizations; double: to the LU of A).  On the
paper-scale assembly tangent (asymmetry 1.4e-8, n = 47 538, nnz 3.4 M, 2906
crosslinks; 1 thread, idle machine) PARDISO Cholesky of S took 0.51 s against
0.90 s for LU of A (LDL^T 0.55 s, minimum-degree ordering 1.69 s, VBSR 0.91 s),
a solve 0.02 s, and each refinement cut the residual 50-400x.

The symmetric factorizations serve only so, under refinement against A.

Measured on the stand-in network tangent (``benchmarks/standin_network.py``:
834 filaments x 4 Hermite elements, 3000 crosslinks, n = 47 538, nnz = 3.5 M),
2 cores shared with other jobs (load 5-12), medians of 5, all side by side in one
run (``benchmarks/bench_linear_solvers.py``, table in
``docs/benchmarks.md``, section 2). Seconds for the repeated numeric
factorization with the analysis reused, SPD / indefinite / indefinite + 1e-6
antisymmetric variant:

* ``pardiso``      MKL PARDISO LU (mtype 11) via pypardiso (a dependency on x86-64;
  elsewhere absent): 2.05 / 1.06 / 1.68; analysis 0.7-0.8 once per pattern.
* ``pardiso_chol`` PARDISO Cholesky (mtype 2): 1.30 / fails / fails.
* ``pardiso_ldlt`` PARDISO symmetric indefinite LDL^T (mtype -2): 1.47 / 0.89 / 1.07.
* ``cholmod``      CHOLMOD via cvxopt (wheels on Linux, macOS, Windows, x86-64
  and arm64: a default dependency): 2.21 / fails / fails; symbolic 0.8 once.
* ``superlu_sym``  scipy SuperLU, MMD on A^T + A, symmetric mode, no pivoting:
  14.8 / 8.8 / 9.3 (ordering reused per pattern).
* ``superlu``      the same with threshold pivoting 0.01, the robust last
  fallback: 14.2 / 7.8 / 8.8 (a threshold of 0.1 pivots off the diagonal of this
  badly scaled matrix and costs 3x).

QDLDL (29 / 36 / 29), KLU (43 s) and SuperLU with COLAMD (294 s) were measured on the same
tangent and are not wrapped (docs/benchmarks.md, "Sparse linear solvers").

At lower load (an earlier run, SPD): pardiso 0.32, pardiso_chol 0.43,
pardiso_ldlt 0.49, cholmod 0.77, superlu_sym 5.6. Ratios, not absolute times,
carry over. scikit-sparse and scikit-umfpack have no wheel for this platform
(source builds need SuiteSparse headers) and python-mumps' only installable wheel
is built against NumPy 1; they are not wrapped.

Auto chains (first installed one is the primary, the rest are fallbacks):
``symmetric=False``: pardiso (LU) -> superlu_sym -> superlu;
``symmetric="refine"``: pardiso (Cholesky) -> cholmod -> pardiso (LDL^T, Bunch-Kaufman), each
refined against A, -> pardiso (LU) -> superlu_sym -> superlu (``REFINE_CHAIN``).
"""
from __future__ import annotations

import ctypes
import os
import warnings

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from beamfem import _sparse_kernels as _sk

__all__ = [
    "LinearSolver", "CheckedSolver", "make_solver", "available_backends", "BACKENDS",
    "LinearSolverError", "LinearSolverFallback",
]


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


# ---------------------------------------------------------------- SuperLU (scipy)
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


# ---------------------------------------------------------------- PARDISO (MKL)
# fill-reducing ordering of PARDISO's analyses: METIS 5 on the compressed graph (beamfem._ordering:
# 0.77-0.88x the factorization time of PARDISO's own METIS on the DOF graph on paper-scale
# assembly tangents; benchmarks/bench_ordering.py)
_ORDER_CACHE = [None]  # (pattern record as in _same_arrays, order) of the last pattern


def _node_order(A):
    """``_ordering.nested_dissection`` of A's pattern, cached for the last pattern (None if
    unavailable)."""
    c = _ORDER_CACHE[0]
    if c is not None and _same_arrays(c[0], A):
        return c[1]
    from beamfem import _ordering
    order = _ordering.nested_dissection(A.indptr, A.indices)
    _ORDER_CACHE[0] = ((A.indptr.copy(), A.indices.copy(), A.indptr, A.indices), order)
    return order


def _locate_mkl_rt():
    """Set $PYPARDISO_MKL_RT from the ``mkl`` wheel's file list (2 ms), if it has one: pypardiso
    otherwise globs the whole of ``sys.prefix/lib`` for it (~1 s per process, measured)."""
    try:
        import importlib.metadata as md
        for f in md.files("mkl") or ():
            if f.name.startswith("libmkl_rt.so") or f.name in ("mkl_rt.dll", "mkl_rt.2.dll", "libmkl_rt.dylib"):
                path = f.locate()
                if os.path.exists(path):
                    os.environ["PYPARDISO_MKL_RT"] = os.path.realpath(path)
                    return
    except Exception:  # noqa: BLE001  (no mkl wheel: pypardiso's own search applies)
        pass


class PardisoSolver(LinearSolver):
    """MKL PARDISO through pypardiso's ctypes binding, phases driven directly.

    mtype 11 real unsymmetric LU, 2 real SPD Cholesky, -2 real symmetric
    indefinite (Bunch-Kaufman). Phase 11 (analysis) runs once per pattern,
    phase 22 (numeric) per factorize, phase 33 per solve. pypardiso's own
    ``factorize``/``solve`` repeat the analysis every time: not used.
    """

    def __init__(self, mtype=11, single=False):
        super().__init__()
        if "PYPARDISO_MKL_RT" not in os.environ:  # before the import: pypardiso makes a solver there
            _locate_mkl_rt()
        import pypardiso  # noqa: F401  (ImportError -> backend absent)
        from pypardiso.pardiso_wrapper import PyPardisoSolver

        self.mtype = mtype
        self.symmetric = mtype in (2, -2)
        self.spd_only = mtype == 2
        # single: factors and solves in float32 (iparm(28) = 1), for use under refinement in
        # double against the matrix (CheckedSolver's refine mode): 0.7x the factorization time
        self.single = bool(single)
        self.name = {11: "pardiso", 2: "pardiso_chol", -2: "pardiso_ldlt"}[mtype] + ("32" if single else "")
        self._ps = PyPardisoSolver(mtype=mtype)
        # pypardiso walks site-packages for mkl_rt on every construction (~1 s): remember the path
        os.environ.setdefault("PYPARDISO_MKL_RT", self._ps.libmkl._name)
        self._M = None
        self._triu_cache = None
        self._index32 = None
        self._set_threads = getattr(self._ps.libmkl, "MKL_Set_Num_Threads_Local", None)

    def _call(self, phase, M, b):
        """One PARDISO phase; single-threaded below 20k unknowns (threads only cost there)."""
        ps = self._ps
        ps.set_phase(phase)
        small = M.shape[0] < 20000 and self._set_threads is not None
        old = self._set_threads(1) if small else None
        try:
            return self._pardiso(phase, M, b)
        finally:
            if small:
                self._set_threads(old)

    def _pardiso(self, phase, M, b):
        """pypardiso's ``_call_pardiso`` without its per-call one-based copies of the index arrays
        (~10 ms per call at paper scale): zero-based indexing (iparm(35) = 1) on the int32 arrays
        cached per pattern."""
        ps = self._ps
        ia, ja, _ = self._index32
        real, ctype = (np.float32, ctypes.c_float) if self.single else (np.float64, ctypes.c_double)
        a = np.ascontiguousarray(M.data, dtype=real)
        b = np.asfortranarray(b, dtype=real)
        x = np.zeros_like(b)
        err = ctypes.c_int32(0)
        i32, fp = ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctype)
        ps._mkl_pardiso(ps.pt.ctypes.data_as(ctypes.POINTER(ps._pt_type[0])), ctypes.byref(ctypes.c_int32(1)),
                        ctypes.byref(ctypes.c_int32(1)), ctypes.byref(ctypes.c_int32(self.mtype)),
                        ctypes.byref(ctypes.c_int32(phase)), ctypes.byref(ctypes.c_int32(M.shape[0])),
                        a.ctypes.data_as(fp), ia.ctypes.data_as(i32), ja.ctypes.data_as(i32),
                        ps.perm.ctypes.data_as(i32), ctypes.byref(ctypes.c_int32(1 if b.ndim == 1 else b.shape[1])),
                        ps.iparm.ctypes.data_as(i32), ctypes.byref(ctypes.c_int32(ps.msglvl)),
                        b.ctypes.data_as(fp), x.ctypes.data_as(fp), ctypes.byref(err))
        if err.value != 0:
            from pypardiso.pardiso_wrapper import PyPardisoError
            raise PyPardisoError(err.value)
        return np.ascontiguousarray(x, dtype=np.float64)

    def _upper(self, A, tpos=None):
        """The upper triangle of A (CSR, sorted), with its index arrays cached per pattern; its
        values already in the factorization's precision (float32 if ``single``).  With ``tpos``
        (A's transposition map): the upper triangle of (A + A^T)/2 instead, the same digits as
        that of ``symmetric_values`` (``_sparse_kernels.symmetric_gather[32]``)."""
        c = self._triu_cache
        if c is None or not _same_arrays(c, A):
            pos, indptr = _sk.upper_positions(A.indptr, A.indices)
            c = self._triu_cache = [A.indptr.copy(), A.indices.copy(), A.indptr, A.indices, pos, indptr,
                                    np.ascontiguousarray(A.indices[pos], dtype=np.int32), None, None]
        data = np.ascontiguousarray(A.data, dtype=np.float64)
        if tpos is None:
            vals = (_sk.gather32 if self.single else _sk.gather)(data, c[4])
        else:
            if c[7] is not tpos:  # the transposed partners of the upper entries, per map
                c[7], c[8] = tpos, np.ascontiguousarray(tpos[c[4]])
            vals = (_sk.symmetric_gather32 if self.single else _sk.symmetric_gather)(data, c[4], c[8])
        return sp.csr_matrix((vals, c[6], c[5]), shape=A.shape)

    def _setup(self, A, tpos=None):
        A = _csr(A)
        if not A.has_sorted_indices:
            A = A.copy()
            A.sort_indices()
        M = self._upper(A, tpos) if self.symmetric else A
        if self._index32 is None or self._index32[2] is not M.indices:
            self._index32 = (np.ascontiguousarray(M.indptr, dtype=np.int32),
                             np.ascontiguousarray(M.indices, dtype=np.int32), M.indices)
        ps = self._ps
        ps.set_iparm(1, 1)        # do not use all defaults
        ps.set_iparm(2, 2)        # nested dissection (METIS)
        ps.set_iparm(8, 0)        # no iterative refinement in phase 33 unless perturbed
        ps.set_iparm(10, 13 if self.mtype == 11 else 8)  # pivot perturbation 1e-13 / 1e-8
        # no scaling / weighted matching: both depend on the matrix *values* seen at analysis time,
        # so a run resumed from a checkpoint (analysis on another matrix) would differ in round-off
        ps.set_iparm(11, 0)       # scaling
        ps.set_iparm(13, 0)       # weighted matching
        ps.set_iparm(12, 0)       # CSR, not transposed
        ps.set_iparm(35, 1)       # zero-based indexing (``_pardiso`` passes scipy's arrays)
        ps.set_iparm(28, 1 if self.single else 0)  # float32 arrays and factors
        return A, M

    def _order(self, A):
        """The fill-reducing order of the next analysis (phase 11): the
        nested dissection of A's compressed graph (``beamfem._ordering``; shared by all solvers
        through a one-pattern cache, as the chain's backends see the same pattern), handed to
        PARDISO as a user permutation (``iparm(5)`` = 1); if that is unavailable, PARDISO's own
        METIS (``iparm(2)`` = 2)."""
        ps = self._ps
        perm = _node_order(A)
        if perm is None:
            ps.set_iparm(5, 0)
        else:
            ps.perm = perm
            ps.set_iparm(5, 1)

    def analyze(self, A):
        """Phase 11 (reordering, symbolic factorization) for A's pattern."""
        A, M = self._setup(A)
        self._same_pattern(A)
        self._order(A)
        self._call(11, M, np.zeros((A.shape[0], 1)))

    def factorize(self, A):
        self._factorize(*self._setup(A))

    def factorize_symmetric_part(self, A, tpos):
        """Factor S = (A + A^T)/2 (symmetric mtypes), its upper triangle gathered from A through
        A's transposition map ``tpos``: the same factors as ``factorize(S)``."""
        if not self.symmetric:
            raise ValueError(f"{self.name} is not a symmetric factorization")
        self._factorize(*self._setup(A, tpos))

    def _factorize(self, A, M):
        if not self._same_pattern(A):
            self._order(A)
            self._call(11, M, np.zeros((A.shape[0], 1)))
        try:
            self._call(22, M, np.zeros((A.shape[0], 1)))
        except Exception as exc:  # PyPardisoError: -4 zero pivot (or not SPD for mtype 2), etc.
            raise ArithmeticError(f"{self.name}: {exc}") from exc
        self._M = M

    def solve(self, b):
        b = np.asarray(b, dtype=float)
        x = self._call(33, self._M, np.asfortranarray(b.reshape(b.shape[0], -1)))
        return x.reshape(b.shape)

    def release(self):
        """Free PARDISO's internal memory (phase -1: factors and analysis); the solver stays
        usable (the next ``factorize`` analyses again).

        PARDISO allocates its factors in MKL's memory, outside Python's reach: a solver that is
        merely dropped keeps them for the life of the process (measured: +230 MB per dropped LU of
        a 64k-unknown Laplacian; a campaign worker reached 11.9 GB after a few paper-scale pulls).
        Hence ``__del__`` calls this.
        """
        if self._index32 is None:
            return  # never analysed: PARDISO holds nothing
        ia, ja, _ = self._index32
        M = sp.csr_matrix((np.zeros(len(ja)), ja, ia), shape=(len(ia) - 1, len(ia) - 1))
        self._ps.set_phase(-1)
        self._pardiso(-1, M, np.zeros((M.shape[0], 1)))
        self._index32 = None
        self._M = None
        self._pattern = None

    def __del__(self):
        try:
            self.release()
        except Exception:  # interpreter shutdown: MKL may already be unloaded
            pass


# ---------------------------------------------------------------- CHOLMOD (cvxopt)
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


BACKENDS = {
    "dense": DenseLUSolver,
    "pardiso": lambda: PardisoSolver(11),
    "pardiso_chol": lambda: PardisoSolver(2),
    "pardiso_ldlt": lambda: PardisoSolver(-2),
    "pardiso_chol32": lambda: PardisoSolver(2, single=True),
    "pardiso_ldlt32": lambda: PardisoSolver(-2, single=True),
    "cholmod": CholmodSolver,
    "superlu_sym": lambda: SuperLUSolver("superlu_sym", "MMD_AT_PLUS_A", 0.0, True),
    "superlu": lambda: SuperLUSolver("superlu", "MMD_AT_PLUS_A", 0.01, True),
}
"""kind -> constructor; a constructor raises ImportError when its package is absent."""

# measured order, fastest first (see module docstring); the last entry is the robust LU
AUTO_CHAIN = {
    False: ["pardiso", "superlu_sym", "superlu"],
}
FALLBACK = ["superlu"]
SINGLE_CHAIN = ["pardiso_chol32", "pardiso_ldlt32"]
# symmetric="refine": symmetric factorizations of (A + A^T)/2 with refinement against A first,
# then the LU chain on A itself
REFINE_CHAIN = ["pardiso_chol", "cholmod", "pardiso_ldlt", "pardiso", "superlu_sym", "superlu"]
# below this many unknowns "auto" uses a dense LU (SuperLU as fallback): PARDISO's per-call
# overhead (0.7 ms on a 50-DOF cantilever) and scipy's sparse bookkeeping exceed the dense
# O(n^3) work there (bench_beam.py)
SMALL_N = 600


def available_backends() -> list[str]:
    """Kinds whose package imports here (probed once per process)."""
    global _AVAILABLE
    if _AVAILABLE is None:
        _AVAILABLE = _probe()
    return list(_AVAILABLE)


_AVAILABLE = None


def _probe():
    out = []
    for k, ctor in BACKENDS.items():
        try:
            ctor()
        except (ImportError, OSError):
            continue
        out.append(k)
    return out


class CheckedSolver(LinearSolver):
    """A chain of backends with the residual check and fallback described in the module docstring.

    Attributes: ``name`` (the backend that produced the last solution),
    ``chain`` (kinds in order), ``fallbacks`` (how many times a backend had to be
    replaced), ``last_residual``.
    Each ``factorize`` starts again from the first backend of the chain.
    """

    def __init__(self, kinds, check_tol=1e-8, small_chain=None, refine_steps=0):
        super().__init__()
        self.chain = list(kinds)
        self.main_chain = list(kinds)
        self.small_chain = small_chain
        # refine_steps > 0: symmetric backends factor S = (A + A^T)/2 and solve A x = b by iterative
        # refinement x <- x + S^-1 (b - A x), checked against A; LU backends factor A itself
        self.refine_steps = int(refine_steps)
        self.refinements = 0  # refinement solves done (statistics)
        # refinement goes on until ||A x - b||_inf <= refine_rtol ||b||_inf (an inexact Newton
        # step with a forcing term of 1e-4 converges as fast as an exact one here), or stalls
        self.refine_rtol = REFINE_RTOL
        self._stale = False  # the factors are of an earlier matrix (factorize(reuse=True))
        self.reuses = 0  # factorizations replaced by refinement with earlier factors
        self.rescues = 0  # stalled refinements that GMRES with the same factors completed
        self.stale_failures = 0  # ... of which ended in a factorization after all
        self._S = None
        self._tpos = None  # (indptr, indices, transposition map) of the last pattern (_sym_fast)
        self.check_tol = check_tol
        self.fallbacks = 0
        self.last_residual = np.nan
        self._backends = {}
        self._level = 0
        self._A = None
        self._warned = False
        self.name = self.chain[0]
        for i in range(len(self.chain)):  # construct now: no set-up cost inside factorize
            self._backend(i)

    def _backend(self, i):
        k = self.chain[i]
        if k not in self._backends:
            self._backends[k] = BACKENDS[k]()
        return self._backends[k]

    def _fail(self, i, why):
        self.fallbacks += 1
        if i + 1 >= len(self.chain):
            raise LinearSolverError(f"linear solve failed in every backend {self.chain}: last, {self.chain[i]}, {why}")
        if self.refine_steps > 0 and self._backend(i).symmetric:
            return  # refine mode: an indefinite or too unsymmetric tangent goes to LU, as designed
        if not self._warned:
            warnings.warn(f"linear solver {self.chain[i]} failed ({why}); falling back to {self.chain[i + 1]}"
                          " (warned once; see .fallbacks)", LinearSolverFallback, stacklevel=3)
            self._warned = True

    def _transposition(self, A):
        """The transposition map of A's pattern (cached per pattern), or None if the pattern is
        not structurally symmetric with sorted columns."""
        if not A.has_sorted_indices:
            return None
        c = self._tpos
        if c is None or not _same_arrays(c, A):
            tpos, ok = _sk.transposition(A.indptr, A.indices)
            c = self._tpos = (A.indptr.copy(), A.indices.copy(), A.indptr, A.indices, tpos if ok else None)
        return c[4]

    def _sym_fast(self, A):
        """(A + A^T)/2; for a structurally symmetric sorted pattern by one gather with the
        transposition map cached per pattern (``_sym_part`` costs ~0.2 s at paper scale; the
        map is ``_sparse_kernels.transpose_positions``, the gather compiled)."""
        tpos = self._transposition(A)
        if tpos is None:
            return _sym_part(A)
        S = sp.csr_matrix((_sk.symmetric_values(A.data, tpos), A.indices, A.indptr), shape=A.shape)
        S.has_sorted_indices = True  # A's pattern, sorted (checked above): spares scipy's check
        return S

    def _sym(self):
        """S = (A + A^T)/2 of the current A, made when a backend first needs it: the PARDISO
        backends take their upper triangle of S straight from A (``factorize_symmetric_part``:
        one gather instead of S's values and then the gather)."""
        if self._S is None:
            self._S = self._sym_fast(self._A)
        return self._S

    def _rescue(self, backend, x0, b, nb):
        """After a stalled refinement: flexible GMRES on the correction ``A d = b - A x0``,
        preconditioned by the same factors, at most ``RESCUE_SOLVES`` solves, to the refinement's
        own tests.  Returns x0 + d, or None (then the chain goes on to the next backend)."""
        from beamfem import _krylov
        r0 = b - self._A @ x0

        def accept(d, r):  # r = A d - r0 = A (x0 + d) - b
            x = x0 + d
            den = self._normA * np.abs(x).max() + nb
            rel = np.abs(r).max() / den if den > 0 else np.abs(r).max()
            rr = np.abs(r).max() / nb if nb > 0 else 0.0
            return bool(np.isfinite(rel) and rel <= self.check_tol and rr <= self.refine_rtol)
        d, r, solves, ok = _krylov.fgmres(self._A.__matmul__, backend.solve, r0, RESCUE_SOLVES, accept)
        self.refinements += solves
        if not ok:
            return None
        self.rescues += 1
        x = x0 + d
        self.last_residual = float(np.abs(r).max() / (self._normA * np.abs(x).max() + nb))
        return x

    def _refined(self, i):
        return self.refine_steps > 0 and self._backend(i).symmetric

    def _factorize_from(self, i):
        while True:
            try:
                b = self._backend(i)
                tpos = self._transposition(self._A) if self._refined(i) and self._S is None else None
                if tpos is not None and hasattr(b, "factorize_symmetric_part"):
                    b.factorize_symmetric_part(self._A, tpos)
                else:
                    b.factorize(self._sym() if self._refined(i) else self._A)
                self._level = i
                self.name = self.chain[i]
                return
            except (ArithmeticError, RuntimeError, np.linalg.LinAlgError) as exc:
                # one Cholesky failing on a matrix means the next Cholesky fails too: skip it (but
                # a single-precision one may fail where its double twin does not)
                spd = self._backend(i).spd_only and not self._backend(i).single
                self._fail(i, f"factorization: {exc}")
                i += 1
                while spd and i < len(self.chain) - 1 and self._backend(i).spd_only:
                    i += 1

    def factorize(self, A, reuse=False):
        """Factor A; with ``reuse`` (refine mode only) keep the current factors as an
        approximation of A instead: ``solve`` then refines against A with them and factors A
        only if that refinement stalls (a Newton iterate's tangent near the previous one's)."""
        if (reuse and self.refine_steps > 0 and self._A is not None and self._A.shape == A.shape
                and sp.issparse(A)):
            self._A = _csr(A)
            self._normA = _sk.max_abs_row_sum(self._A.indptr, self._A.data)
            self._stale = True
            self.reuses += 1
            return
        self._stale = False
        small = self.small_chain is not None and A.shape[0] < SMALL_N
        chain = self.small_chain if small else self.main_chain
        if self.chain != chain:  # per matrix: the chain must not depend on earlier matrices' sizes
            self.chain, self._level = list(chain), 0
            self.name = self.chain[0]
            for i in range(len(self.chain)):
                self._backend(i)
        if not sp.issparse(A) or A.shape[0] != A.shape[1]:
            raise ValueError(f"A must be a square scipy sparse matrix, got {type(A).__name__} {getattr(A, 'shape', '')}")
        A = _csr(A)
        if self.refine_steps > 0:
            self._S = None  # made by the first backend that needs it (``_sym``)
        self._A = A
        self._normA = _sk.max_abs_row_sum(A.indptr, A.data)
        self._factorize_from(0)

    def solve(self, b, rtol=None):
        """x with A x = b, checked (module docstring).  ``rtol`` (refine mode): when it exceeds
        ``refine_rtol``, a refined solution is returned as soon as ``||A x - b||_inf <= rtol
        ||b||_inf`` (measured against A, so still a checked solution) without the backward-error
        bound: for an estimate that needs no more (``beamfem.newton``'s increment estimate).
        Otherwise, and for unrefined backends, it is ignored."""
        if self._A is None:
            raise RuntimeError("solve() before factorize()")
        loose = rtol is not None and rtol > self.refine_rtol
        b = np.asarray(b, dtype=float)
        nb = np.abs(b).max() if b.size else 0.0
        i = self._level
        while True:
            backend = self._backend(i)
            x = backend.solve(b)
            refined, last = self._refined(i) or self._stale, np.inf
            rr = rel = np.inf  # (a non-finite first solve, e.g. float32 overflow, leaves the loop at once)
            steps = self.refine_steps if refined else 0
            for k in range(steps + 1):
                if k > 0:
                    x = x - backend.solve(r)
                    self.refinements += 1
                r, rmax = _residual(self._A, x, b)
                # normwise backward error: a backward-stable solve gives ~eps times the element growth
                # whatever the conditioning, while ||r||/||b|| of a correct solve is ~eps * cond(A)
                # (measured 1e-7 on a stiff cantilever tangent, cond ~1e10)
                den = self._normA * np.abs(x).max() + nb
                rel = rmax / den if den > 0 else rmax
                if not np.isfinite(rel):
                    break
                ok = rel <= self.check_tol
                if refined:  # and the relative residual: refinement must reach refine_rtol
                    rr = rmax / nb if nb > 0 else 0.0
                    ok = rr <= rtol if loose else ok and rr <= self.refine_rtol
                    if not ok and rr > 0.5 * last:
                        break  # contracting by less than 2x per solve: A is too far from S
                    last = rr
                if ok:
                    self.last_residual = float(rel)
                    self.name = self.chain[i]
                    return x
            if self._stale:  # the earlier factors were not good enough: factor A itself
                self.stale_failures += 1
                A, self._A = self._A, None
                self.factorize(A)
                i = self._level
                continue
            if refined and RESCUE_SOLVES > 0 and np.all(np.isfinite(x)):
                y = self._rescue(backend, x, b, nb)
                if y is not None:
                    self.name = self.chain[i]
                    return y
            self._fail(i, f"backward error {rel:.2e} > {self.check_tol:.1e}" if not refined else
                       f"refinement against A stopped at relative residual {rr:.2e} (backward error {rel:.2e})")
            nxt = i + 1
            # the next symmetric factorization has the same S: go to the first LU (unless the
            # failed one was in single precision: then the refinement, and GMRES, stalled on
            # float32's precision, which the other float32 factorization shares, and the double
            # chain comes next)
            if refined and not backend.single:
                while nxt < len(self.chain) - 1 and self._backend(nxt).symmetric:
                    nxt += 1
            elif refined:
                while nxt < len(self.chain) - 1 and self._backend(nxt).single:
                    nxt += 1
            self._factorize_from(nxt)
            i = self._level


ALLOWED_ENV = "NETFORCE_SOLVERS"


def _allowed():
    """Backends the auto chain may use: all, or the comma-separated kinds of $NETFORCE_SOLVERS
    (e.g. ``superlu_sym,superlu`` runs an x86 machine as a machine without PARDISO)."""
    v = os.environ.get(ALLOWED_ENV, "").strip()
    if not v:
        return set(BACKENDS)
    kinds = {k.strip() for k in v.split(",") if k.strip()}
    bad = sorted(kinds - set(BACKENDS))
    if bad:
        raise ValueError(f"{ALLOWED_ENV}: unknown linear solver kind(s) {bad}; choose from {list(BACKENDS)}")
    return kinds


REFINE_STEPS = 8  # symmetric="refine": refinement solves before falling back to LU
REFINE_RTOL = 1e-4  # and the relative residual they aim at
# a refinement that stalls is first handed to flexible GMRES with the same factors, at most this
# many solves (``beamfem._krylov``), before the chain moves on; hard steps of a paper-scale
# assembly otherwise fell through to the double LU of A at 1.4-2.2 s per solve
RESCUE_SOLVES = 20


def make_solver(kind: str = "auto", symmetric=False, check_tol: float = 1e-8, single=False) -> CheckedSolver:
    """A checked sparse direct solver.

    kind: "auto" (fastest installed backend of the measured order, see
    ``AUTO_CHAIN``; restricted to the kinds listed in $NETFORCE_SOLVERS if set) or one of ``BACKENDS`` (that backend, then the robust
    ``superlu`` fallback). symmetric: False, only LU backends;
    ``"refine"`` (auto only): the symmetric part is factored (Cholesky, else LDL^T) and
    A x = b solved by iterative refinement against A (``REFINE_CHAIN``, at most
    ``REFINE_STEPS`` extra solves), LU of A if that does not converge: exact for A at the
    price of a symmetric factorization, for tangents that are nearly symmetric.
    check_tol: bound on the backward error ``||A x - b|| / (||A|| ||x|| + ||b||)`` (inf-norms)
    after each solve.  single (refine mode only): a single-precision Cholesky of the symmetric
    part first (``pardiso_chol32``, 0.7x the factorization time of the double one on a
    paper-scale assembly tangent, the same refinement history), then a single-precision LDL^T
    (``pardiso_ldlt32``) for a symmetric part that is indefinite, then the double chain.  Late in a
    paper-scale assembly ~3 % of the tangents have an indefinite symmetric part, which the float32
    LDL^T factors faster than a failed double Cholesky followed by the double LDL^T.  A float32
    refinement that stalls (float32's precision) goes straight to the double chain.
    """
    if single and symmetric != "refine":
        raise ValueError("single=True needs symmetric='refine' (single-precision factors are refined in double)")
    small = None
    refine = symmetric == "refine"
    if refine and kind != "auto":
        raise ValueError("symmetric='refine' needs kind='auto'")
    if symmetric not in (False, "refine"):
        raise ValueError(f"symmetric must be False or 'refine', got {symmetric!r}")
    if kind == "auto":
        avail = set(available_backends())
        order = (SINGLE_CHAIN if single else []) + (REFINE_CHAIN if refine else AUTO_CHAIN[bool(symmetric)])
        kinds = [k for k in order if k in avail and k in _allowed()]
        if not kinds:
            raise ValueError(f"{ALLOWED_ENV}={os.environ.get(ALLOWED_ENV)!r} leaves no installed backend of the "
                             f"auto chain {order} (installed: {sorted(avail)})")
        small = ["dense", "superlu"]
        if refine:
            return CheckedSolver(kinds, check_tol=check_tol, small_chain=small, refine_steps=REFINE_STEPS)
    elif kind in BACKENDS:
        ctor = BACKENDS[kind]
        try:
            b = ctor()
        except (ImportError, OSError) as exc:
            raise ImportError(f"linear solver kind {kind!r} is not installed here ({exc}); "
                              f"available: {available_backends()}") from exc
        if b.single:
            raise ValueError(f"linear solver kind {kind!r} factors in single precision and serves only under "
                             "refinement in double: use make_solver('auto', symmetric='refine', single=True)")
        if b.symmetric:
            raise ValueError(f"linear solver kind {kind!r} is a symmetric factorization of (A + A^T)/2: it serves "
                             "only under refinement against A, make_solver('auto', symmetric='refine') "
                             f"(${ALLOWED_ENV} selects the backends)")
        kinds = [kind] + [k for k in FALLBACK if k != kind]
    else:
        raise ValueError(f"unknown linear solver kind {kind!r}; choose one of "
                         f"{['auto'] + list(BACKENDS)}")
    return CheckedSolver(kinds, check_tol=check_tol, small_chain=small)
