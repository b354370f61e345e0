"""The drag kernels' tangents against independent derivatives of their forces.

* spin drag (lumped on the triad nodes): the closed-form tangent equals the complex-step
  derivative of the moment under the left (spatial) rotation perturbation that the Newton update
  applies, to round-off, from 1e-9 rad to ~2 rad of rotation in the step;
* translational drag: the consistent tangent equals central differences of the nodal forces
  (relative 1e-7: the O(h^2) truncation at h = 1e-6 of the ~1 um element coordinates).
"""
import numpy as np
import pytest

import oracles
from beamfem import _drag_kernels as dk


def _quat_mul(p, q):
    w1, u1, w2, u2 = p[0], p[1:], q[0], q[1:]
    return np.concatenate([[w1 * w2 - u1 @ u2], w1 * u2 + w2 * u1 + np.cross(u1, u2)])


def _rotation_quat(v):
    a = np.linalg.norm(v)
    return np.concatenate([[np.cos(a / 2)], np.sin(a / 2) * v / a])


@pytest.mark.parametrize("angle", [1e-9, 1e-5, 1e-2, 0.3, 1.0, 2.0])
def test_spin_drag_tangent_equals_complex_step(angle):
    rng = np.random.default_rng(int(1e6 * angle) % 2 ** 32)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        d = rng.normal(size=3)
        qn = _quat_mul(_rotation_quat(angle * d / np.linalg.norm(d)), q)  # the step start, `angle` away
        K = np.empty((3, 3))
        dk._spin_tangent_into(K, q, qn, 2.3e-3, 0.01)
        ref = oracles._spin_tangent_complex_step(q, qn, 2.3e-3, 0.01)
        assert np.abs(K - ref).max() <= 1e-12 * np.abs(ref).max()


def test_spin_drag_tangent_is_the_derivative_of_the_moment():
    """The reference itself: central differences of the moment under q <- exp(h e_k) q."""
    rng = np.random.default_rng(5)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    qn = _quat_mul(_rotation_quat(np.array([0.2, -0.1, 0.3])), q)
    K = np.empty((3, 3))
    dk._spin_tangent_into(K, q, qn, 1.0, 1.0)
    h = 1e-6
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        mp = np.array(dk._spin_moment(_quat_mul(_rotation_quat(e), q), qn, 1.0, 1.0))
        mm = np.array(dk._spin_moment(_quat_mul(_rotation_quat(-e), q), qn, 1.0, 1.0))
        np.testing.assert_allclose(K[:, k], (mp - mm) / (2 * h), rtol=0, atol=1e-8 * np.abs(K).max())


def test_translational_drag_tangent_equals_central_differences():
    rng = np.random.default_rng(3)
    x = np.concatenate([[0, 0, 0], [1, 0.1, 0], [1.0, 0.05, 0.02], [1, -0.1, 0.05]]) + 0.01 * rng.normal(size=12)
    xn = x + 0.02 * rng.normal(size=12)
    jd = np.full(4, 0.5)
    f, K = dk.translational_drag(x, xn, 1.0, jd, 1.3e-3, 2.6e-3, 0.01, True)
    h = 1e-6
    fd = np.empty((12, 12))
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        fd[:, j] = (dk.translational_drag(x + e, xn, 1.0, jd, 1.3e-3, 2.6e-3, 0.01, False)[0]
                    - dk.translational_drag(x - e, xn, 1.0, jd, 1.3e-3, 2.6e-3, 0.01, False)[0]) / (2 * h)
    np.testing.assert_allclose(K, fd, rtol=0, atol=1e-7 * np.abs(K).max())
    f2, K2 = dk.translational_drag(x, xn, 1.0, jd, 1.3e-3, 2.6e-3, 0.01, False)
    np.testing.assert_array_equal(f2, f)
    assert not K2.any()
