"""Sparse direct linear solvers behind one small interface, chosen by measurement.

Use::

    solver = make_solver()            # kind="auto", symmetric=False, check_tol=1e-8
    solver.factorize(K)               # K: scipy sparse, n x n (CSR or CSC)
    du = solver.solve(-r)
    solver.factorize(K_new)           # same indptr/indices: symbolic analysis reused

Every solver returned by :func:`make_solver` is a :class:`CheckedSolver` (``checked.py``): after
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
back (single precision: to the double factorizations; double: to the LU of A).  The symmetric
factorizations serve only so, under refinement against A.

Backends (``backends.BACKENDS``: kind -> constructor; a constructor raises ImportError when its
package is absent), each in its module:

* ``pardiso.py``: MKL PARDISO via pypardiso (a dependency on x86-64; elsewhere absent), LU
  (``pardiso``), Cholesky (``pardiso_chol``), LDL^T with Bunch-Kaufman pivoting
  (``pardiso_ldlt``), and the float32 Cholesky and LDL^T (``pardiso_chol32``,
  ``pardiso_ldlt32``) that serve only under refinement in double;
* ``cholmod.py``: CHOLMOD via cvxopt (``cholmod``), and a dense LAPACK LU (``dense``) for systems
  below ``SMALL_N`` unknowns;
* ``superlu.py``: scipy's SuperLU, MMD on A^T + A in symmetric mode, without pivoting
  (``superlu_sym``) and with threshold pivoting 0.01 (``superlu``, the robust last fallback).

Auto chains (first installed one is the primary, the rest are fallbacks):
``symmetric=False``: pardiso (LU) -> superlu_sym -> superlu;
``symmetric="refine"``: pardiso (Cholesky) -> cholmod -> pardiso (LDL^T, Bunch-Kaufman), each
refined against A, -> pardiso (LU) -> superlu_sym -> superlu (``checked.REFINE_CHAIN``);
``single=True`` puts the float32 factorizations first.  The order is the measured one:
factorization times of every backend on a paper-scale stand-in tangent, and the backends that
were measured and not wrapped, are in docs/benchmarks.md, section 2.
"""
from beamfem.linsolve._base import SMALL_N, LinearSolver, LinearSolverError, LinearSolverFallback
from beamfem.linsolve.backends import BACKENDS, available_backends
from beamfem.linsolve.checked import ALLOWED_ENV, REFINE_RTOL, REFINE_STEPS, RESCUE_SOLVES, CheckedSolver, make_solver
from beamfem.linsolve.cholmod import CholmodSolver, DenseLUSolver
from beamfem.linsolve.pardiso import PardisoSolver
from beamfem.linsolve.superlu import SuperLUSolver

__all__ = [
    "LinearSolver", "CheckedSolver", "make_solver", "available_backends", "BACKENDS",
    "LinearSolverError", "LinearSolverFallback", "SuperLUSolver", "PardisoSolver", "CholmodSolver",
    "DenseLUSolver", "SMALL_N", "REFINE_RTOL", "REFINE_STEPS", "RESCUE_SOLVES", "ALLOWED_ENV",
]
