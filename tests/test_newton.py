"""beamfem.newton.newton on small systems: a failed linear solve is a NewtonFailure (the caller
cuts its step), and the rotation limit caps an increment's largest rotation."""
import numpy as np
import pytest
import scipy.sparse as sp

from beamfem.linsolve import make_solver
from beamfem.newton import NewtonFailure, NewtonSettings, System, limit_rotation, newton


class Singular:
    """A linear solver whose factorization always fails, as a CheckedSolver whose chain is spent."""

    def factorize(self, K, reuse=False):
        raise np.linalg.LinAlgError("every backend failed")

    def solve(self, b):
        raise AssertionError("not factored")


def _system(solver):
    u = np.zeros(2)

    def evaluate(tangent):  # R = u^3 + u - (2, 10): root (1, 2)
        R = u ** 3 + u - np.array([2.0, 10.0])
        return R, (sp.csr_matrix(np.diag(3 * u ** 2 + 1.0)) if tangent else None)

    def apply(du):
        u[:] += du
    none = np.zeros(0, np.int64)
    return u, System(evaluate, apply, u.copy, lambda s: u.__setitem__(slice(None), s), (none, none, none),
                     solver, 10.0)


def test_a_failed_linear_solve_is_a_newton_failure_and_counts_its_tangent():
    u, system = _system(Singular())
    counters = {}
    with pytest.raises(NewtonFailure, match="linear solve failed: every backend failed"):
        newton(system, NewtonSettings(), counters)
    assert counters == {"iterations": 0, "tangents": 1}
    u, system = _system(make_solver("dense"))
    its = newton(system, NewtonSettings(tol_res=1e-12, tol_inc=1e-12))
    np.testing.assert_allclose(u, [1.0, 2.0], rtol=0, atol=1e-12)
    assert 3 <= its <= 12


def test_limit_rotation_scales_the_whole_increment_to_the_cap():
    du = np.array([0.5, -0.9, 3.0, 0.1])
    out = limit_rotation(du, np.array([1, 3]), 0.3)  # largest rotation 0.9 > 0.3: scaled by 1/3
    np.testing.assert_allclose(out, du / 3.0)
    assert limit_rotation(du, np.array([3]), 0.3) is du  # within the cap: unchanged


def test_the_free_dof_system_gives_the_dirichlet_systems_solution():
    """Newton on a nonlinear system with fixed DOFs, solving the free DOFs alone (the masks'
    ``FreeDofs``) and the whole system with identity rows (the same masks as a plain tuple): the
    same iterates to round-off, and the fixed DOFs never move."""
    from beamfem.assembly import Assembler
    rng = np.random.default_rng(3)
    ndof = 24
    maps = np.stack([np.arange(k, k + 6) for k in range(0, ndof - 5, 3)])  # overlapping 6-DOF blocks
    asm = Assembler(ndof, [maps])
    blocks = rng.normal(size=(maps.shape[0], 6, 6))
    blocks = np.einsum("eij,ekj->eik", blocks, blocks) + 6 * np.eye(6)  # SPD blocks
    fixed = np.zeros(ndof, bool)
    fixed[[0, 1, 2, 23]] = True
    b = rng.normal(size=ndof)

    def run(masks):
        u = np.zeros(ndof)

        def evaluate(tangent):  # R = K u + u^3 - b
            K = asm.matrix([blocks])
            R = K @ u + u ** 3 - b
            # the tangent on the assembler's pattern (its diagonal is in it), as a stage gives it
            return R, (_on_pattern(asm, K + sp.diags(3 * u ** 2, format="csr")) if tangent else None)

        def apply(du):
            u[:] += du
        system = System(evaluate, apply, u.copy, lambda s: u.__setitem__(slice(None), s), masks,
                        make_solver("auto"), 10.0)
        its = newton(system, NewtonSettings(tol_res=1e-13, tol_inc=1e-13))
        return u, its

    masks = asm.dirichlet_masks(fixed)
    assert masks.free is not None
    u_free, its_free = run(masks)
    u_full, its_full = run(tuple(masks))
    assert np.all(u_free[fixed] == 0.0) and np.all(u_full[fixed] == 0.0)
    np.testing.assert_allclose(u_free, u_full, rtol=0, atol=1e-12)
    assert its_free == its_full


def _on_pattern(asm, K):
    """K (CSR, a subset of ``asm``'s pattern) with the pattern's indices: the values scattered to
    their positions, zeros elsewhere."""
    K = K.tocsr()
    K.sort_indices()
    out = sp.csr_matrix((np.zeros(asm.nnz), asm.indices, asm.indptr), shape=K.shape)
    rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
    lookup = {(r, c): k for k, (r, c) in enumerate(zip(asm.row_of_entry, asm.indices))}
    for r, c, v in zip(rows, K.indices, K.data):
        out.data[lookup[(r, c)]] = v
    return out


def _atan_system(u0):
    """R = atan(u) - 0 from u0: Newton's iterates grow in magnitude for |u0| > 1.39, so the
    residual rises towards pi/2 and never falls below the start's."""
    u = np.array([u0])

    def evaluate(tangent):
        return np.arctan(u), (sp.csr_matrix(np.array([[1.0 / (1.0 + u[0] ** 2)]])) if tangent else None)

    def apply(du):
        u[:] += du
    none = np.zeros(0, np.int64)
    return u, System(evaluate, apply, u.copy, lambda s: u.__setitem__(slice(None), s), (none, none, none),
                     make_solver("dense"), 1.0)


def test_stall_after_fails_an_attempt_that_never_gets_below_its_start_residual():
    """``stall_after``: an attempt whose residual has not once fallen below its start's after k
    updates fails there (k updates counted), where without it the attempt runs on; an attempt
    that makes progress is not affected."""
    _, system = _atan_system(1.5)
    counters = {}
    with pytest.raises(NewtonFailure, match="no progress in 4 iterations"):
        newton(system, NewtonSettings(tol_res=1e-10, stall_after=4), counters)
    assert counters["iterations"] == 4
    _, system = _atan_system(1.5)
    counters = {}
    with pytest.raises(NewtonFailure):  # (later: the iterates grow until the tangent underflows)
        newton(system, NewtonSettings(tol_res=1e-10), counters)
    assert counters["iterations"] > 4
    # the cubic's residual rises 100x at the first update and falls below its start's at the fifth
    u, system = _system(make_solver("dense"))
    its = newton(system, NewtonSettings(tol_res=1e-12, tol_inc=1e-12, stall_after=5))
    np.testing.assert_allclose(u, [1.0, 2.0], rtol=0, atol=1e-12)
    assert its >= 6
    _, system = _system(make_solver("dense"))
    with pytest.raises(NewtonFailure, match="no progress in 4 iterations"):
        newton(system, NewtonSettings(tol_res=1e-12, tol_inc=1e-12, stall_after=4))
