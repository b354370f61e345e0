"""beamfem.newton with ``reuse_factorization``: the same converged state with fewer factorizations,
and ``reuse_below`` gating the reuse by the last update's residual reduction.

The problem: R(u) = A u + c u^3 - b (componentwise cube), A an SPD sparse matrix of 1200 unknowns
(above ``linsolve.SMALL_N``, so the refine-mode solver with Cholesky + refinement is used), with
tangent K = A + 3 c diag(u^2).  Newton from u = 0 has a nonlinear phase (c large), then quadratic
convergence; the exact solution is unique (R is the gradient of a strictly convex function).
"""
import numpy as np
import scipy.sparse as sp

from beamfem.linsolve import make_solver
from beamfem.newton import NewtonSettings, System, newton

N = 1200


def _problem():
    rng = np.random.default_rng(3)
    main = 2.0 + rng.random(N)
    A = sp.diags([-np.ones(N - 1), main, -np.ones(N - 1)], [-1, 0, 1], format="csr")
    b = 5.0 * rng.standard_normal(N)
    return A, b, 4.0


def _solve(settings):
    A, b, c = _problem()
    u = np.zeros(N)
    factorizations = []
    solver = make_solver("auto", symmetric="refine")
    orig = solver.factorize

    def factorize(K, reuse=False):
        factorizations.append(reuse)
        return orig(K, reuse=reuse)
    solver.factorize = factorize
    solve, solver.n_solves = solver.solve, 0

    def counted_solve(b, rtol=None):
        solver.n_solves += 1
        return solve(b, rtol)
    solver.solve = counted_solve

    def evaluate(tangent):
        R = A @ u + c * u ** 3 - b
        return R, (A + sp.diags(3.0 * c * u ** 2)).tocsr() if tangent else None

    def apply(du):
        u[:] += du
    none = np.zeros(0, np.int64)  # Dirichlet masks of no fixed DOF
    counters = {}
    newton(System(evaluate, apply, None, None, (none, none, none), solver, float(np.linalg.norm(b))), settings,
           counters)
    its = counters["tangents"]
    R = A @ u + c * u ** 3 - b
    return u.copy(), its, factorizations, solver, float(np.linalg.norm(R) / np.linalg.norm(b))


def test_reusing_factors_converges_to_the_same_state_with_fewer_factorizations():
    base = NewtonSettings(tol_res=1e-10, tol_inc=1e-12, max_iter=40)
    u0, its0, f0, _, r0 = _solve(base)
    u1, its1, _, s1, r1 = _solve(NewtonSettings(tol_res=1e-10, tol_inc=1e-12, max_iter=40,
                                                 reuse_factorization=True))
    assert r0 <= 1e-10 and r1 <= 1e-10  # both meet the tolerance: ||R|| <= tol_res * scale
    # the state is converged: both agree to the solution's conditioning (A is well conditioned)
    assert np.abs(u1 - u0).max() <= 1e-8 * np.abs(u0).max()
    assert not any(f0)  # without the option every tangent is factored
    assert s1.reuses > 0 and s1.reuses > s1.stale_failures  # some tangents were served by old factors
    assert its1 <= its0 + 1  # refined solves are exact to 1e-4: the tangent count barely moves


def test_reuse_below_gates_the_reuse_on_the_last_residual_reduction():
    """reuse_below = 0: never (no update cuts the residual to zero), so every tangent is factored;
    inf (default) offers every tangent after the first; 0.03 only some."""
    kw = dict(tol_res=1e-10, tol_inc=1e-12, max_iter=40, reuse_factorization=True)
    _, _, f_never, s_never, _ = _solve(NewtonSettings(**kw, reuse_below=0.0))
    _, tangents_all, _, s_all, _ = _solve(NewtonSettings(**kw, reuse_below=np.inf))
    assert not any(f_never) and s_never.reuses == 0
    assert s_all.reuses == tangents_all - 1  # every tangent after the first one was offered for reuse
    _, _, _, s_gate, r_gate = _solve(NewtonSettings(**kw, reuse_below=0.03))
    assert 0 < s_gate.reuses < s_all.reuses and r_gate <= 1e-10


def test_estimated_increment_saves_the_confirming_iteration_and_keeps_the_error_within_tol_inc():
    """estimate_increment: an iterate whose residual passes is accepted when one solve with the
    last factors puts its remaining error below tol_inc.  Against a solve converged to round-off,
    the accepted state is within tol_inc (the estimate is the quasi-Newton increment, accurate to
    second order near the solution), and it needs fewer tangents than the increment test on the
    last update, which confirms each converged iterate with one more factorization."""
    exact, *_ = _solve(NewtonSettings(tol_res=1e-14, tol_inc=1e-14, max_iter=60, tol_stall=0.0))
    kw = dict(tol_res=1e-6, tol_inc=1e-6, max_iter=40)
    u0, its0, *_ = _solve(NewtonSettings(**kw))
    ue, itse, *_ = _solve(NewtonSettings(**kw, estimate_increment=True))
    assert itse < its0
    assert np.abs(ue - exact).max() <= 1e-6
    assert np.abs(u0 - exact).max() <= 1e-6


def test_estimated_increment_refuses_an_iterate_whose_estimate_is_too_large():
    """With tol_res 1e-2 the residual test passes while Newton is still far from the solution; the
    estimate must refuse those iterates (solves beyond one per tangent are the refused estimates),
    so the accepted state is still within tol_inc of the solution."""
    exact, *_ = _solve(NewtonSettings(tol_res=1e-14, tol_inc=1e-14, max_iter=60, tol_stall=0.0))
    ue, itse, _, solver, _ = _solve(NewtonSettings(tol_res=1e-2, tol_inc=1e-6, max_iter=40, estimate_increment=True))
    assert solver.n_solves > itse + 1  # at least one estimate was made and refused before the accepted one
    assert np.abs(ue - exact).max() <= 1e-6


def _two_loads(settings):
    """Two solves in a row on one solver, at b and at 1.02 b (a load step), the second from the
    first's solution; returns (u after each, factorize calls of the second solve, solver)."""
    A, b, c = _problem()
    u = np.zeros(N)
    solver = make_solver("auto", symmetric="refine")
    calls, orig = [], solver.factorize

    def factorize(K, reuse=False):
        calls.append(reuse)
        return orig(K, reuse=reuse)
    solver.factorize = factorize
    load = [b]

    def evaluate(tangent):
        R = A @ u + c * u ** 3 - load[0]
        return R, (A + sp.diags(3.0 * c * u ** 2)).tocsr() if tangent else None

    def apply(du):
        u[:] += du
    none = np.zeros(0, np.int64)
    out = []
    for f in (1.0, 1.02):
        load[0] = f * b
        del calls[:]
        newton(System(evaluate, apply, None, None, (none, none, none), solver, float(np.linalg.norm(b))), settings)
        out.append(u.copy())
    return out, list(calls), solver


def test_reuse_first_offers_a_solves_first_tangent_to_the_last_solves_factors():
    """With ``reuse_first`` the second solve's first tangent (at the first solve's solution) goes to
    the factors the first solve left, and the converged state is the same as without it."""
    kw = dict(tol_res=1e-10, tol_inc=1e-12, max_iter=40, reuse_factorization=True, reuse_below=0.0)
    (a0, b0), calls0, s0 = _two_loads(NewtonSettings(**kw))
    (a1, b1), calls1, s1 = _two_loads(NewtonSettings(**kw, reuse_first=True))
    assert not calls0[0] and calls1[0]  # the first tangent: factored, or offered to the old factors
    assert s1.reuses > s1.stale_failures  # ... which served it (a 2 % load step)
    assert np.abs(b1 - b0).max() <= 1e-8 * np.abs(b0).max()
    assert np.abs(a1 - a0).max() == 0.0  # the first solve had no factors to reuse
