"""Flexible GMRES with a direct-solver preconditioner: ``CheckedSolver``'s rescue of a stalled
refinement (``linsolve.RESCUE_SOLVES``).

Solves ``A x = b`` with right preconditioning by an approximate inverse ``M^-1`` (the
float32 Cholesky or LDL^T of the symmetric part)::

    z_k = M^-1 v_k,   A z_k = sum_j h_jk v_j            (Arnoldi, v_0 = b / beta, beta = ||b||_2)
    x_k = sum_j y_j z_j,  y = argmin || beta e_1 - H_k y ||_2

so that ``b - A x_k = V_k+1 (beta e_1 - H_k y)`` is known without another product with A
(flexible GMRES, Saad 1993: the z_k are stored, so M may be any fixed operator, rounding of a
float32 factor included).  Each iteration costs one preconditioner solve and one product with
A, like a step of the stationary refinement ``x <- x + M^-1 (b - A x)``, whose iterate lies in
the same Krylov space: GMRES's residual is never larger after the same number of solves, and
it is much smaller when M^-1 A has a few eigenvalues away from 1 -- the case of a symmetric part
S that is nearly singular in a few directions where A's antisymmetric part is not small, on
which the stationary refinement stalls.

Orthogonalization: classical Gram-Schmidt applied twice (two matrix-vector products with the
basis per iteration, as accurate as modified Gram-Schmidt, fewer passes over memory).
"""
import numpy as np


def fgmres(matvec, precond, b, max_solves, accept):
    """Right-preconditioned flexible GMRES from x = 0, at most ``max_solves`` preconditioner solves.

    accept(x, r) -> bool decides on an iterate and its residual ``r = A x - b`` (the caller's
    tests).  There is no early exit on slow progress: with a few outlying eigenvalues GMRES
    stalls for a few steps and then converges, and the budget itself bounds the cost.  Returns ``(x, r, solves, ok)``; ``x`` is the last iterate (None if the
    iteration broke down at its first step).
    """
    n = b.size
    beta = float(np.linalg.norm(b))
    if beta == 0.0:
        x = np.zeros(n)
        return x, x.copy(), 0, bool(accept(x, x.copy()))
    V = np.empty((max_solves + 1, n))
    Z = np.empty((max_solves, n))
    H = np.zeros((max_solves + 1, max_solves))
    V[0] = b / beta
    x = r = None
    for k in range(max_solves):
        Z[k] = precond(V[k])
        w = matvec(Z[k])
        B = V[:k + 1]
        h = B @ w
        w -= h @ B
        h2 = B @ w
        w -= h2 @ B
        H[:k + 1, k] = h + h2
        H[k + 1, k] = hk = float(np.linalg.norm(w))
        if not (np.isfinite(hk) and np.all(np.isfinite(H[:k + 1, k]))):
            return x, r, k + 1, False
        g = np.zeros(k + 2)
        g[0] = beta
        y = np.linalg.lstsq(H[:k + 2, :k + 1], g, rcond=None)[0]
        breakdown = hk <= 1e-14 * beta
        if not breakdown:
            V[k + 1] = w / hk
        x = y @ Z[:k + 1]
        coef = H[:k + 2, :k + 1] @ y - g  # A x - b = V (H y - beta e_1)
        r = coef[:k + 1] @ V[:k + 1] + (coef[k + 1] * V[k + 1] if not breakdown else 0.0)
        if accept(x, r):
            return x, r, k + 1, True
        if breakdown:
            return x, r, k + 1, False
    return x, r, max_solves, False
