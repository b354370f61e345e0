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
