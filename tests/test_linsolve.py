"""beamfem.linsolve: every installed backend, residual check and fallback, pattern reuse."""
import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from beamfem import linsolve as L
from beamfem import _sparse_kernels as _sk
from beamfem.linsolve import checked

N = 240
# the exact backends (single-precision ones serve only under refinement: their own tests below)
AVAILABLE = [k for k in L.available_backends() if not L.BACKENDS[k]().single]


def _spd(seed=0, n=N):
    """Sparse SPD with beam-like scale spread: R^T D R + small diagonal."""
    rng = np.random.default_rng(seed)
    R = sp.random(n, n, density=0.02, random_state=seed, format="csr") + sp.eye(n)
    d = np.where(rng.random(n) < 0.5, 190.0, 0.03)
    A = (R.T @ sp.diags(d) @ R + 1e-4 * sp.eye(n)).tocsr()
    A = ((A + A.T) * 0.5).tocsr()
    A.sort_indices()
    return A


def _indefinite(seed=0, k=3):
    A = _spd(seed)
    ev = np.linalg.eigvalsh(A.toarray())
    return (A - 0.5 * (ev[k - 1] + ev[k]) * sp.eye(A.shape[0])).tocsr()


def _nonsym(A, eps=1e-6, seed=1):
    rng = np.random.default_rng(seed)
    U = A.copy()
    U.data = rng.uniform(-0.5, 0.5, U.nnz) * np.abs(U.data)
    return (A + eps * (U - U.T)).tocsr()


def _rel(A, x, b):
    return np.linalg.norm(A @ x - b) / np.linalg.norm(b)


def _is_sym(kind):
    return L.BACKENDS[kind]().symmetric


LU_KINDS = [k for k in AVAILABLE if not _is_sym(k)]


def _direct(kind):
    """The solver of one kind: ``make_solver(kind)`` for an LU; a symmetric factorization serves
    only inside the refine chain (its tests below), so here it is the bare backend, on matrices
    that are symmetric."""
    return L.BACKENDS[kind]() if _is_sym(kind) else L.make_solver(kind)


def _backend_of(s, kind):
    return s if not isinstance(s, L.CheckedSolver) else s._backends[kind]


def test_default_backends_present():
    # scipy's SuperLU is always there; cvxopt (CHOLMOD) is a default dependency
    assert {"superlu", "superlu_sym", "cholmod"} <= set(AVAILABLE)


@pytest.mark.parametrize("kind", AVAILABLE)
def test_spd(kind):
    A = _spd()
    b = np.random.default_rng(2).standard_normal(N)
    s = _direct(kind)
    s.factorize(A)
    x = s.solve(b)
    assert _rel(A, x, b) <= 1e-8
    assert s.name == kind and getattr(s, "fallbacks", 0) == 0


@pytest.mark.parametrize("kind", AVAILABLE)
def test_indefinite(kind):
    A = _indefinite()
    b = np.random.default_rng(3).standard_normal(N)
    s = _direct(kind)
    if s.spd_only:  # a Cholesky must not pass an indefinite matrix off as solved
        try:
            s.factorize(A)
            solved = _rel(A, s.solve(b), b) <= 1e-8
        except (ArithmeticError, RuntimeError, np.linalg.LinAlgError):
            solved = False
        assert not solved
        return
    s.factorize(A)
    x = s.solve(b)
    s.factorize(A * 1.1)
    x2 = s.solve(b)
    assert _rel(A, x, b) <= 1e-8
    assert _rel(A * 1.1, x2, b) <= 1e-8
    assert getattr(s, "fallbacks", 0) == 0


@pytest.mark.parametrize("kind", LU_KINDS)
def test_nonsymmetric(kind):
    A = _nonsym(_spd(4), eps=1e-6)
    b = np.random.default_rng(5).standard_normal(N)
    s = L.make_solver(kind)
    s.factorize(A)
    assert _rel(A, s.solve(b), b) <= 1e-8


@pytest.mark.parametrize("sym", [False, "refine"])
def test_auto(sym):
    A = _indefinite(6)
    A = A if sym else _nonsym(A, eps=1e-2)
    b = np.ones(N)
    s = L.make_solver("auto", symmetric=sym)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", L.LinearSolverFallback)
        s.factorize(A)
        x = s.solve(b)
    assert _rel(A, x, b) <= 1e-8
    assert s.chain[-1] == "superlu"


@pytest.mark.parametrize("kind", AVAILABLE)
def test_pattern_reuse(kind):
    A = _spd(7)
    b = np.random.default_rng(8).standard_normal(N)
    s = _direct(kind)
    s.factorize(A)
    s.solve(b)
    rng = np.random.default_rng(9)
    for _ in range(2):
        A2 = A.copy()
        A2.data = A.data * rng.uniform(0.8, 1.2)  # new values, same indptr/indices
        A2 = A2 + sp.diags(rng.uniform(0, 1, N))  # still the same pattern (full diagonal)
        A2 = A2.tocsr()
        A2.sort_indices()
        assert np.array_equal(A2.indices, A.indices)
        s.factorize(A2)
        x = s.solve(b)
        np.testing.assert_allclose(x, spsolve(A2.tocsc(), b), rtol=1e-7, atol=1e-10 * np.abs(x).max())
    assert _backend_of(s, kind).analyses == 1 or kind == "dense"  # no symbolic phase
    # a new pattern triggers a new analysis and still gives the right answer
    A3 = (A + 0.1 * (2 * sp.eye(N) + sp.eye(N, k=5) + sp.eye(N, k=-5))).tocsr()  # new pattern, SPD
    s.factorize(A3)
    assert _rel(A3, s.solve(b), b) <= 1e-8
    assert getattr(s, "fallbacks", 0) == 0


@pytest.mark.parametrize("kind", AVAILABLE)
def test_result_does_not_depend_on_the_solvers_history(kind):
    """A matrix solved by a fresh solver and by one that factored the same pattern before gives
    bit-identical answers: a resumed run (fresh solver) must reproduce an uninterrupted one.
    n >= SMALL_N, where the SuperLU backends reuse their ordering."""
    n = L.SMALL_N + 100
    A = _spd(3, n)
    b = np.random.default_rng(4).standard_normal(n)
    D = sp.diags(np.random.default_rng(5).uniform(0.9, 1.1, n))
    A2 = (D @ A @ D + sp.eye(n)).tocsr()  # new values on the same pattern, still SPD (any backend)
    A2.sort_indices()
    assert np.array_equal(A2.indices, A.indices) and np.array_equal(A2.indptr, A.indptr)
    seasoned = _direct(kind)
    seasoned.factorize(A)
    seasoned.solve(b)
    seasoned.factorize(A2)
    fresh = _direct(kind)
    fresh.factorize(A2)
    assert np.array_equal(seasoned.solve(b), fresh.solve(b))


def test_bad_backend_falls_back(monkeypatch):
    class Bad(L.LinearSolver):
        name = "bad"

        def factorize(self, A):
            pass

        def solve(self, b):
            return np.zeros_like(b)

    monkeypatch.setitem(L.BACKENDS, "bad", Bad)
    A = _spd()
    b = np.ones(N)
    s = L.make_solver("bad")
    with pytest.warns(L.LinearSolverFallback, match="bad"):
        s.factorize(A)
        x = s.solve(b)
    assert _rel(A, x, b) <= 1e-8 and s.name == "superlu" and s.fallbacks == 1


def test_singular_raises():
    A = sp.csr_matrix(np.diag([1.0, 1.0, 0.0]) + np.diag([1e-300, 0.0], 1))
    s = L.make_solver("superlu")
    with pytest.raises((L.LinearSolverError, RuntimeError)):
        s.factorize(A)
        s.solve(np.ones(3))


def test_unknown_kind():
    with pytest.raises(ValueError, match="'nonsense'") as e:
        L.make_solver("nonsense")
    assert "superlu" in str(e.value) and "auto" in str(e.value)


def test_symmetric_kind_serves_only_under_refinement():
    with pytest.raises(ValueError, match="refine"):
        L.make_solver("cholmod")
    with pytest.raises(ValueError, match="False or 'refine'"):
        L.make_solver("auto", symmetric=True)


def test_auto_chain_restricted_by_environment(monkeypatch):
    monkeypatch.setenv(L.ALLOWED_ENV, "superlu_sym,superlu")
    assert L.make_solver("auto").chain == ["superlu_sym", "superlu"]
    monkeypatch.setenv(L.ALLOWED_ENV, "superlu,warp_drive")
    with pytest.raises(ValueError, match="warp_drive"):
        L.make_solver("auto")
    monkeypatch.setenv(L.ALLOWED_ENV, "cholmod")
    with pytest.raises(ValueError, match="NETFORCE_SOLVERS"):
        L.make_solver("auto")  # cholmod is not in the unsymmetric auto chain


def test_refine_mode_solves_the_unsymmetric_matrix_with_a_symmetric_factorization():
    """symmetric='refine': a nearly symmetric SPD-part matrix is solved to the backward-error
    tolerance *against A* by a Cholesky of (A + A^T)/2 plus refinement; a strongly unsymmetric
    one falls back to LU of A; both answers agree with a direct solve of A."""
    n = L.SMALL_N + 100
    A0 = (_spd(11, n) + sp.eye(n)).tocsr()  # well conditioned: forward errors comparable
    b = np.random.default_rng(12).standard_normal(n)
    near = _nonsym(A0, eps=1e-5)  # refinement contracts ~500x per step, as on the real tangent
    s = L.make_solver("auto", symmetric="refine", check_tol=1e-12)
    s.factorize(near)
    x = s.solve(b)
    assert L.BACKENDS[s.name]().symmetric and s.refinements > 0 and s.fallbacks == 0
    np.testing.assert_allclose(x, spsolve(near.tocsc(), b), rtol=1e-6, atol=1e-9 * np.abs(x).max())
    plain = L.BACKENDS[s.name]()  # the same factorization of the symmetric part, unrefined: worse
    plain.factorize(((near + near.T) * 0.5).tocsr())
    assert _rel(near, plain.solve(b), b) > 100 * _rel(near, x, b)
    far = _nonsym(A0, eps=0.5)
    s.factorize(far)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", L.LinearSolverFallback)
        x = s.solve(b)
    assert not L.BACKENDS[s.name]().symmetric and s.fallbacks >= 1
    np.testing.assert_allclose(x, spsolve(far.tocsc(), b), rtol=1e-6, atol=1e-9 * np.abs(x).max())


def test_small_matrix_does_not_switch_the_chain_for_good():
    s = L.make_solver("auto")
    s.factorize(_spd(1, 50))
    assert s.chain == ["dense", "superlu"]
    s.factorize(_spd(2, L.SMALL_N + 10))
    assert s.chain[0] == L.make_solver("auto").chain[0]


def test_reused_factors_are_refined_against_the_new_matrix_or_replaced():
    """factorize(A2, reuse=True) keeps A1's factors: A2's solve is refined against A2 (reuses 1,
    no new factorization) when A2 is near A1, and A2 is factored when it is not."""
    n = L.SMALL_N + 100
    A1 = (_spd(21, n) + sp.eye(n)).tocsr()
    b = np.random.default_rng(22).standard_normal(n)
    s = L.make_solver("auto", symmetric="refine", check_tol=1e-12)
    s.factorize(A1)
    A2 = A1.copy()
    A2.data = A1.data * (1 + 1e-4 * np.random.default_rng(23).standard_normal(A1.nnz))
    s.factorize(A2, reuse=True)
    x = s.solve(b)
    assert s.reuses == 1 and s.stale_failures == 0 and s.refinements > 0
    assert np.abs(A2 @ x - b).max() <= L.REFINE_RTOL * np.abs(b).max()
    A3 = (A1 + 50.0 * sp.eye(n)).tocsr()  # far from A1: the old factors cannot serve
    s.factorize(A3, reuse=True)
    x = s.solve(b)
    assert s.reuses == 2 and s.stale_failures == 1
    np.testing.assert_allclose(x, spsolve(A3.tocsc(), b), rtol=1e-8, atol=1e-12 * np.abs(x).max())
    lu = L.make_solver("auto")  # plain mode ignores reuse: a fresh factorization every time
    lu.factorize(A1)
    lu.factorize(A3, reuse=True)
    np.testing.assert_allclose(lu.solve(b), spsolve(A3.tocsc(), b), rtol=1e-8, atol=1e-12 * np.abs(x).max())


def _rss_mb():
    with open("/proc/self/status") as f:
        return int(f.read().split("VmRSS:")[1].split()[0]) / 1024


def _laplacian3d(n):
    L1 = sp.diags([-1.0, 2.1, -1.0], [-1, 0, 1], shape=(n, n))
    I = sp.eye(n)
    A = (sp.kron(sp.kron(L1, I), I) + sp.kron(sp.kron(I, L1), I) + sp.kron(sp.kron(I, I), L1)).tocsr()
    A.sort_indices()
    return A


@pytest.mark.skipif("pardiso" not in AVAILABLE, reason="PARDISO not installed")
def test_dropped_pardiso_solvers_give_their_memory_back():
    """PARDISO keeps its factors in MKL memory: before ``release``/``__del__`` every dropped solver
    leaked them (a campaign worker grew to 11.9 GB over a few pulls).  The factor memory of a
    27k-unknown 3D Laplacian's LU, as PARDISO reports it (iparm(16) + iparm(17), KB: ~78 MB), is
    the yardstick: eight dropped solvers must not grow the process by two factors' worth (the
    leak grew it by eight), and a released solver must still solve."""
    import gc
    A = _laplacian3d(30)
    b = np.ones(A.shape[0])
    s = L.PardisoSolver(mtype=11)
    s.factorize(A)
    x = s.solve(b)
    factor_mb = (int(s._ps.iparm[15]) + int(s._ps.iparm[16])) / 1024
    s.release()
    s.factorize(A)  # usable again after a release: analyses afresh
    assert np.allclose(s.solve(b), x, rtol=1e-12, atol=0)
    del s
    gc.collect()
    assert factor_mb > 10, f"PARDISO reports {factor_mb:.1f} MB for the factors: the yardstick is too small"
    start = _rss_mb()
    for _ in range(8):
        t = L.make_solver("pardiso")
        t.factorize(A)
        t.solve(b)
        del t
        gc.collect()
    grown = _rss_mb() - start
    assert grown < 2 * factor_mb, f"8 dropped solvers grew the process by {grown:.0f} MB (one factor {factor_mb:.0f} MB)"


@pytest.mark.skipif("pardiso_chol32" not in L.available_backends(), reason="PARDISO not installed")
@pytest.mark.parametrize("kind", ["pardiso_chol32", "pardiso_chol", "pardiso_ldlt32"])
def test_pardiso_factors_the_symmetric_part_gathered_from_A(kind):
    """``factorize_symmetric_part(A, tpos)`` (the refine chain's path: S's upper triangle gathered
    from A in one pass) gives the solution of ``factorize(S)`` digit for digit; a refine-mode
    solver that used it solves A x = b, and makes S only for a backend without that path."""
    n = L.SMALL_N + 100
    A = _nonsym((_spd(34, n) + sp.eye(n)).tocsr(), eps=1e-5)
    A.sort_indices()
    S = ((A + A.T) * 0.5).tocsr()
    S.sort_indices()
    b = np.random.default_rng(35).standard_normal(n)
    from beamfem import _sparse_kernels as sk
    tpos, ok = sk.transpose_positions(A.indptr, A.indices)
    assert ok
    one, two = L.BACKENDS[kind](), L.BACKENDS[kind]()
    one.factorize(S)
    two.factorize_symmetric_part(A, tpos)
    np.testing.assert_array_equal(one.solve(b), two.solve(b))
    with pytest.raises(ValueError, match="not a symmetric"):
        L.BACKENDS["pardiso"]().factorize_symmetric_part(A, tpos)
    s = L.make_solver("auto", symmetric="refine", check_tol=1e-12, single=True)
    s.factorize(A)
    x = s.solve(b)
    assert s.name == "pardiso_chol32" and s._S is None
    assert np.abs(A @ x - b).max() <= 1e-12 * (_sk.max_abs_row_sum(A.indptr, A.data) * np.abs(x).max() + np.abs(b).max())


@pytest.mark.skipif("pardiso_chol32" not in L.available_backends(), reason="PARDISO not installed")
def test_single_precision_cholesky_serves_under_refinement_and_hands_over_to_double(monkeypatch):
    """make_solver(..., single=True): the float32 Cholesky of (A + A^T)/2, refined against A in
    double, meets the same backward-error bound as the double chain on a well-conditioned nearly
    symmetric matrix; on ill-conditioned ones (cond ~4e10 and 1.6e7, at and beyond float32's
    1/eps = 1.7e7) its refinement stalls and GMRES with the float32 factors completes it, or,
    without that rescue, the double Cholesky serves, not an LDL^T or LU; on an indefinite one the
    float32 LDL^T serves."""
    n = L.SMALL_N + 100
    A0 = (_spd(31, n) + sp.eye(n)).tocsr()
    near = _nonsym(A0, eps=1e-5)
    b = np.random.default_rng(32).standard_normal(n)
    s = L.make_solver("auto", symmetric="refine", check_tol=1e-12, single=True)
    assert s.chain[0] == "pardiso_chol32"
    s.factorize(near)
    x = s.solve(b)
    assert s.name == "pardiso_chol32" and s.fallbacks == 0 and s.refinements > 0
    np.testing.assert_allclose(x, spsolve(near.tocsc(), b), rtol=1e-6, atol=1e-9 * np.abs(x).max())
    D = sp.diags([np.ones(n - 1), -2.0 * np.ones(n), np.ones(n - 1)], [-1, 0, 1])
    bad = (D @ D).tocsr()  # a clamped-free fourth difference: cond ~4e10, 2400 / eps of float32
    bad.sort_indices()
    stall = (D @ D + 1e-6 * sp.eye(n)).tocsr()  # cond ~1.6e7: the float32 Cholesky factors, but its refinement stalls
    stall.sort_indices()
    for rescue in (0, L.RESCUE_SOLVES):
        monkeypatch.setattr(checked, "RESCUE_SOLVES", rescue)
        s = L.make_solver("auto", symmetric="refine", single=True)  # the default backward-error bound, 1e-8
        s.factorize(bad)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", L.LinearSolverFallback)
            x = s.solve(b)
        if rescue:  # GMRES with the float32 factors completes the stalled refinement
            assert s.name.endswith("32") and s.rescues >= 1
        else:  # the double Cholesky serves, not an LDL^T or LU
            assert s.name == "pardiso_chol" and s.fallbacks >= 1 and s.rescues == 0
        # (the solver's contract: relative residual <= REFINE_RTOL; the double Cholesky does better)
        assert np.abs(bad @ x - b).max() <= (L.REFINE_RTOL if rescue else 1e-6) * np.abs(b).max()
        s = L.make_solver("auto", symmetric="refine", single=True)
        s.factorize(stall)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", L.LinearSolverFallback)
            x = s.solve(b)
        if rescue:
            assert s.name == "pardiso_chol32" and s.fallbacks == 0 and s.rescues == 1
        else:
            assert s.name == "pardiso_chol" and s.fallbacks == 1
        assert np.abs(stall @ x - b).max() <= L.REFINE_RTOL * np.abs(b).max()
    # indefinite (3 negative eigenvalues, well conditioned): the float32 Cholesky fails, the
    # float32 LDL^T serves under refinement, not the double chain (one analysis and one float32
    # factorization instead of a failed double Cholesky, an analysis and a double LDL^T)
    A0 = (_spd(33, n) + sp.eye(n)).tocsr()
    flip = np.zeros(n)
    flip[[5, 300, 600]] = 2 * A0.diagonal()[[5, 300, 600]] + 10  # eigenvalues -1072, -889, -708; cond 8e3
    indef = _nonsym((A0 - sp.diags(flip)).tocsr(), eps=1e-6)
    indef.sort_indices()
    s = L.make_solver("auto", symmetric="refine", check_tol=1e-12, single=True)
    s.factorize(indef)
    x = s.solve(b)
    assert s.name == "pardiso_ldlt32" and s.fallbacks == 1 and s.refinements > 0
    assert np.abs(indef @ x - b).max() <= L.REFINE_RTOL * np.abs(b).max()
    np.testing.assert_allclose(x, spsolve(indef.tocsc(), b), rtol=1e-6, atol=1e-8 * np.abs(x).max())
    with pytest.raises(ValueError, match="single precision"):
        L.make_solver("pardiso_chol32")
    with pytest.raises(ValueError, match="refine"):
        L.make_solver("auto", single=True)


@pytest.mark.skipif("pardiso_chol32" not in L.available_backends(), reason="PARDISO not installed")
def test_a_loose_tolerance_stops_the_refinement_early_and_is_still_met():
    """``solve(b, rtol)`` in refine mode: the refinement stops at the first iterate with
    ||A x - b|| <= rtol ||b|| (fewer solves than the default, which also needs the backward-error
    bound), and that bound holds; an rtol below ``refine_rtol`` changes nothing."""
    n = L.SMALL_N + 100
    A = _nonsym((_spd(36, n) + sp.eye(n)).tocsr(), eps=1e-4)
    A.sort_indices()
    b = np.random.default_rng(37).standard_normal(n)
    counts = {}
    for rtol in (None, 1e-2, 1e-6):
        s = L.make_solver("auto", symmetric="refine", single=True)
        s.factorize(A)
        x = s.solve(b, rtol=rtol)
        counts[rtol] = s.refinements
        bound = rtol if rtol is not None and rtol > L.REFINE_RTOL else L.REFINE_RTOL
        assert np.abs(A @ x - b).max() <= bound * np.abs(b).max()
    assert counts[1e-2] < counts[None] == counts[1e-6]


@pytest.mark.skipif("pardiso_chol32" not in L.available_backends(), reason="PARDISO not installed")
def test_gmres_completes_a_refinement_that_a_few_asymmetric_directions_stall(monkeypatch):
    """A = S + (u v^T - v u^T) with a large rank-2 antisymmetric part: the stationary refinement
    with the factors of S stalls (without the rescue the LU of A serves), while flexible GMRES
    with the same factors converges in a few solves (S^-1 A is the identity plus rank 2), so the
    float32 Cholesky serves and meets the refinement's tests."""
    n = L.SMALL_N + 100
    S = (_spd(38, n) + sp.eye(n)).tocsr()
    rng = np.random.default_rng(39)
    u, v = np.zeros(n), np.zeros(n)
    cols = rng.choice(n, 6, replace=False)
    u[cols[:3]], v[cols[3:]] = rng.standard_normal(3), rng.standard_normal(3)
    N = 50.0 * (np.outer(u, v) - np.outer(v, u))
    A = (S + sp.csr_matrix(N)).tocsr()  # N's pattern is symmetric, so A's is
    A.sort_indices()
    b = rng.standard_normal(n)
    for rescue in (0, L.RESCUE_SOLVES):
        monkeypatch.setattr(checked, "RESCUE_SOLVES", rescue)
        s = L.make_solver("auto", symmetric="refine", single=True)
        s.factorize(A)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", L.LinearSolverFallback)
            x = s.solve(b)
        r = np.abs(A @ x - b).max()
        assert r <= L.REFINE_RTOL * np.abs(b).max()
        assert r <= 1e-8 * (_sk.max_abs_row_sum(A.indptr, A.data) * np.abs(x).max() + np.abs(b).max())
        if rescue:
            assert s.name == "pardiso_chol32" and s.rescues == 1 and s.fallbacks == 0
        else:
            assert s.name == "pardiso" and s.rescues == 0


def test_a_non_finite_solve_falls_back_to_the_next_backend():
    """A backend whose solve overflows (float32 factors of a badly scaled tangent give inf) is
    replaced by the next one of the chain, and the solution is still checked against A."""
    n = 800  # above the small-system size: the sparse chain serves
    rng = np.random.default_rng(5)
    A = sp.diags([np.full(n - 1, -1.0), 4.0 + rng.random(n), np.full(n - 1, -1.0)], [-1, 0, 1], format="csr")
    b = rng.standard_normal(n)
    s = L.make_solver("auto", symmetric="refine")
    s.factorize(A)
    first = s._backend(s._level)
    first.solve = lambda rhs: np.full_like(np.asarray(rhs, float), np.inf)
    x = s.solve(b)
    assert np.abs(A @ x - b).max() <= 1e-8 * np.abs(b).max()
    assert s.fallbacks >= 1


def test_refine_mode_skips_the_symmetric_path_after_it_failed_within_a_solve():
    """After the symmetric path failed for a tangent (S of a strongly unsymmetric A), the next
    LU_AFTER_FAILURE[0] factorizations start at the LU (no new fallback), the one after retries
    the symmetric path, and a failed retry skips it twice as long; ``start_solve`` (a new Newton
    solve) forgets it all.  Every answer is A's own."""
    n = L.SMALL_N + 100
    A0 = (_spd(11, n) + sp.eye(n)).tocsr()
    b = np.random.default_rng(12).standard_normal(n)
    far = _nonsym(A0, eps=0.5)
    s = L.make_solver("auto", symmetric="refine", check_tol=1e-12)
    skip = L.checked.LU_AFTER_FAILURE[0]

    def step():
        s.factorize(far)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", L.LinearSolverFallback)
            x = s.solve(b)
        np.testing.assert_allclose(x, spsolve(far.tocsc(), b), rtol=1e-6, atol=1e-9 * np.abs(x).max())
        return s.fallbacks, s.lu_starts
    s.start_solve()
    f0, _ = step()
    assert f0 >= 1
    for k in range(skip):  # started at the LU: no symmetric attempt, no fallback
        assert step() == (f0, k + 1)
    f1, _ = step()  # the retry fails again ...
    assert f1 > f0
    for k in range(2 * skip):  # ... and is skipped twice as long
        assert step() == (f1, skip + k + 1)
    s.start_solve()
    f2, lu2 = step()  # a new solve tries the symmetric path first again
    assert f2 > f1 and lu2 == 3 * skip
    near = _nonsym(A0, eps=1e-5)
    s.start_solve()
    s.factorize(near)
    s.solve(b)
    assert L.BACKENDS[s.name]().symmetric and s.lu_starts == 3 * skip


@pytest.mark.skipif("pardiso_chol32" not in L.available_backends(), reason="PARDISO not installed")
def test_refine_mode_starts_past_the_cholesky_after_one_failed_within_a_solve():
    """A symmetric indefinite tangent: its first factorization of a Newton solve tries the
    Cholesky (which fails) and is served by an LDL^T; the solve's later factorizations start at
    the LDL^T (no Cholesky attempt, no new fallback); ``start_solve`` tries the Cholesky first
    again.  Every answer is A's own."""
    n = L.SMALL_N + 100
    A = (_spd(11, n) + sp.diags(np.where(np.arange(n) % 7 == 0, -3.0, 1.0))).tocsr()  # indefinite
    b = np.random.default_rng(12).standard_normal(n)
    s = L.make_solver("auto", symmetric="refine", check_tol=1e-10, single=True)

    def step():
        s.factorize(A)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", L.LinearSolverFallback)
            x = s.solve(b)
        # the refine-mode contract (A is ill-conditioned: the residual, not x, is the test)
        assert np.abs(A @ x - b).max() <= s.refine_rtol * np.abs(b).max()
        assert not s._backend(s._level).spd_only
        return s.fallbacks, s.cholesky_skips
    s.start_solve()
    f0, c0 = step()
    assert f0 >= 1 and c0 == 0
    assert step() == (f0, 1) and step() == (f0, 2)
    s.start_solve()
    f1, c1 = step()
    assert f1 > f0 and c1 == 2
