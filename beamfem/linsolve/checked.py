"""The checked solver: a chain of backends, the backward-error check, refinement against A of
symmetric (and single-precision) factors, the GMRES rescue and the fallback; ``make_solver``."""
from __future__ import annotations

import os
import warnings

import numpy as np
import scipy.sparse as sp

from beamfem import _sparse_kernels as _sk
from beamfem.linsolve._base import SMALL_N, LinearSolver, LinearSolverError, LinearSolverFallback, _csr, \
    _residual, _same_arrays, _sym_part
from beamfem.linsolve.backends import BACKENDS, available_backends

# measured order, fastest first (see module docstring); the last entry is the robust LU
AUTO_CHAIN = {
    False: ["pardiso", "superlu_sym", "superlu"],
}
FALLBACK = ["superlu"]
SINGLE_CHAIN = ["pardiso_chol32", "pardiso_ldlt32"]
# symmetric="refine": symmetric factorizations of (A + A^T)/2 with refinement against A first,
# then the LU chain on A itself
REFINE_CHAIN = ["pardiso_chol", "cholmod", "pardiso_ldlt", "pardiso", "superlu_sym", "superlu"]


class CheckedSolver(LinearSolver):
    """A chain of backends with the residual check and fallback described in the module docstring.

    Attributes: ``name`` (the backend that produced the last solution),
    ``chain`` (kinds in order), ``fallbacks`` (how many times a backend had to be
    replaced), ``last_residual``.
    Each ``factorize`` starts again from the first backend of the chain, except in refine mode
    right after the symmetric path failed within the same nonlinear solve (``start_solve``):
    then a few factorizations start at the first LU (``LU_AFTER_FAILURE``); and, once a Cholesky
    of the solve has failed, the rest of its factorizations start at the first backend that is not
    a Cholesky.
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
        # refine mode: after the symmetric path failed for a matrix (indefinite or too unsymmetric
        # S, ending in an LU), the next ``_skip`` factorizations start at the first LU backend;
        # ``_backoff`` doubles with every failed retry of the symmetric path (``LU_AFTER_FAILURE``)
        self._skip, self._backoff = 0, LU_AFTER_FAILURE[0]
        self.lu_starts = 0  # factorizations that started at the LU (statistics)
        self._indefinite = False  # a Cholesky of this nonlinear solve failed (``_first_backend``)
        self.cholesky_skips = 0  # factorizations that started past the Cholesky backends (statistics)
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
        transposition map cached per pattern (``_sym_part``, scipy's, costs more: docs/benchmarks.md,
        section 2; the map is ``_sparse_kernels.transpose_positions``, the gather compiled)."""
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
                # the later tangents of this nonlinear solve are alike: they start past the
                # Cholesky backends (``_first_backend``)
                self._indefinite = self._indefinite or (self._backend(i).spd_only and self.refine_steps > 0)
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
        self._factorize_from(self._first_backend())

    def start_solve(self):
        """Forget the symmetric path's failures of the last nonlinear solve."""
        self._skip, self._backoff = 0, LU_AFTER_FAILURE[0]
        self._indefinite = False

    def _first_backend(self):
        """Where this factorization's chain starts: 0; the first LU backend while the symmetric
        path is being skipped after a failure (refine mode); else, once a Cholesky of this
        nonlinear solve has failed (an indefinite symmetric part), the first backend that is not
        a Cholesky (refine mode: its failed attempt costs about a factorization)."""
        if self.refine_steps <= 0:
            return 0
        if self._skip <= 0:
            if not self._indefinite:
                return 0
            first = next((i for i in range(len(self.chain)) if not self._backend(i).spd_only), 0)
            self.cholesky_skips += first > 0
            return first
        self._skip -= 1
        lu = [i for i in range(len(self.chain)) if not self._backend(i).symmetric]
        if not lu:
            return 0
        self.lu_starts += 1
        return lu[0]

    def _symmetric_failed(self):
        """The symmetric path failed for this matrix: skip it for the next ``_backoff``
        factorizations, and twice as many after the next failure (up to the cap)."""
        self._skip = self._backoff
        self._backoff = min(2 * self._backoff, LU_AFTER_FAILURE[1])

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
                # (cond ~1e10 for a stiff cantilever tangent: docs/benchmarks.md, section 2)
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
                    if self._refined(i) and not self._stale:
                        self._backoff = LU_AFTER_FAILURE[0]  # the symmetric path works again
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
                self._symmetric_failed()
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
# many solves (``beamfem._krylov``), before the chain moves on: otherwise hard steps of a
# paper-scale assembly fall through to the double LU of A, the slowest factorization of the chain
# (docs/benchmarks.md, section 2)
RESCUE_SOLVES = 20
# refine mode: after the symmetric path failed for a tangent, the next 2 factorizations of the same
# nonlinear solve start at the LU, 4 after a failed retry, ... up to 32 (its tangents are alike: a failed
# symmetric attempt costs its factorization, the refinement and the GMRES rescue, several LUs)
LU_AFTER_FAILURE = (2, 32)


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
    part first (``pardiso_chol32``, faster to factor than the double one, the same refinement
    history: docs/benchmarks.md, section 2), then a single-precision LDL^T
    (``pardiso_ldlt32``) for a symmetric part that is indefinite (which it factors faster than a
    failed double Cholesky followed by the double LDL^T), then the double chain.  A float32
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
