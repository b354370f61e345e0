"""MKL PARDISO as a backend (LU, Cholesky, LDL^T; double or single precision) through pypardiso's
ctypes binding, its analyses ordered by METIS on the compressed graph (``beamfem._ordering``)."""
from __future__ import annotations

import ctypes
import os

import numpy as np
import scipy.sparse as sp

from beamfem import _sparse_kernels as _sk
from beamfem.linsolve._base import LinearSolver, _csr, _same_arrays

# fill-reducing ordering of PARDISO's analyses: METIS 5 on the compressed graph (beamfem._ordering:
# faster factorizations than PARDISO's own METIS on the DOF graph; docs/benchmarks.md, section 3)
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
    """Set $PYPARDISO_MKL_RT from the ``mkl`` wheel's file list, if it has one: pypardiso
    otherwise globs the whole of ``sys.prefix/lib`` for it, far slower (docs/benchmarks.md,
    section 2)."""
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
        # double against the matrix (CheckedSolver's refine mode): a faster factorization
        # (docs/benchmarks.md, section 2)
        self.single = bool(single)
        self.name = {11: "pardiso", 2: "pardiso_chol", -2: "pardiso_ldlt"}[mtype] + ("32" if single else "")
        self._ps = PyPardisoSolver(mtype=mtype)
        # pypardiso walks site-packages for mkl_rt on every construction: remember the path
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
        (their cost: docs/benchmarks.md, section 2): zero-based indexing (iparm(35) = 1) on the int32 arrays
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
        merely dropped keeps them for the life of the process (a campaign worker's memory grows
        by every dropped solver's factors: docs/benchmarks.md, section 2).  Hence ``__del__`` calls this.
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
