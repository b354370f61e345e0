"""Allocation-free 3-vector kernels on tuples (numba), for the hot element loops.

numba keeps tuples on the stack, so these cost no heap allocation (small numpy arrays did and
dominated the element cost).  Rotation operators are applied through cross products:
``S v = psi x v``, ``S^2 v = psi x (psi x v)``:

* ``R(psi) v = v + sinc psi x v + c1 psi x (psi x v)``, ``R^T`` flips the sign of the odd term;
* ``T(psi) v = v + c1 psi x v + c2 psi x (psi x v)`` (left Jacobian), ``T^T`` likewise;
* ``T^{-1} v = v - 1/2 psi x v + c3 psi x (psi x v)``;
* a unit quaternion (w, u) rotates ``v + 2 w u x v + 2 u x (u x v)``.
Works for float64 and complex128 (complex-step differentiation).  Scalar coefficients as in
``beamfem._rotations``.
"""
import numpy as np
from numba import njit

from beamfem._rotations import _c1, _c2, _c3, _dc1, _dc2, _sinc


@njit(cache=True, inline="always")
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always")
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline="always")
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, inline="always")
def axpy(s, a, b):
    """s a + b."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@njit(cache=True, inline="always")
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def _odd_even(psi, v, c_odd, c_even):
    pv = cross(psi, v)
    ppv = cross(psi, pv)
    return (v[0] + c_odd * pv[0] + c_even * ppv[0],
            v[1] + c_odd * pv[1] + c_even * ppv[1],
            v[2] + c_odd * pv[2] + c_even * ppv[2])


@njit(cache=True)
def rot(psi, v):
    """R(psi) v."""
    x = dot(psi, psi)
    return _odd_even(psi, v, _sinc(x), _c1(x))


@njit(cache=True)
def rot_t(psi, v):
    """R(psi)^T v."""
    x = dot(psi, psi)
    return _odd_even(psi, v, -_sinc(x), _c1(x))


@njit(cache=True)
def tmv(psi, v):
    """T(psi) v."""
    x = dot(psi, psi)
    return _odd_even(psi, v, _c1(x), _c2(x))


@njit(cache=True)
def tmv_t(psi, v):
    """T(psi)^T v."""
    x = dot(psi, psi)
    return _odd_even(psi, v, -_c1(x), _c2(x))


@njit(cache=True)
def tinv_t(psi, v):
    """T(psi)^{-T} v."""
    x = dot(psi, psi)
    return _odd_even(psi, v, 0.5, _c3(x))


@njit(cache=True)
def curvature_gradient(psi, psip, M):
    """g with g.u = psip . (dT(psi)[u] M) for all u (the Psi-derivative of K.M at fixed Psi').

    g = c1 M x psip + c2 ((psi x M) x psip + M x (psip x psi)) + s psi,
    s = dc1 psip.(psi x M) + dc2 psip.(psi x (psi x M)).
    """
    x = dot(psi, psi)
    pM = cross(psi, M)
    ppM = cross(psi, pM)
    s = _dc1(x) * dot(psip, pM) + _dc2(x) * dot(psip, ppM)
    t1 = cross(M, psip)
    t2 = add(cross(pM, psip), cross(M, cross(psip, psi)))
    c1 = _c1(x)
    c2 = _c2(x)
    return (c1 * t1[0] + c2 * t2[0] + s * psi[0],
            c1 * t1[1] + c2 * t2[1] + s * psi[1],
            c1 * t1[2] + c2 * t2[2] + s * psi[2])


@njit(cache=True, inline="always")
def qrot(q, v):
    """R(q) v for a unit quaternion q = (w, u) (array of 4)."""
    u = (q[1], q[2], q[3])
    uv = cross(u, v)
    uuv = cross(u, uv)
    w2 = 2.0 * q[0]
    return (v[0] + w2 * uv[0] + 2.0 * uuv[0], v[1] + w2 * uv[1] + 2.0 * uuv[1],
            v[2] + w2 * uv[2] + 2.0 * uuv[2])


@njit(cache=True, inline="always")
def qrot_t(q, v):
    """R(q)^T v."""
    u = (q[1], q[2], q[3])
    uv = cross(u, v)
    uuv = cross(u, uv)
    w2 = -2.0 * q[0]
    return (v[0] + w2 * uv[0] + 2.0 * uuv[0], v[1] + w2 * uv[1] + 2.0 * uuv[1],
            v[2] + w2 * uv[2] + 2.0 * uuv[2])


@njit(cache=True)
def rel_rotvec(qa, qb):
    """log(R(qa)^T R(qb)) as a tuple: the rotation vector of conj(qa) qb (angle <= pi)."""
    w = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3]
    x = qa[0] * qb[1] - qa[1] * qb[0] - qa[2] * qb[3] + qa[3] * qb[2]
    y = qa[0] * qb[2] + qa[1] * qb[3] - qa[2] * qb[0] - qa[3] * qb[1]
    z = qa[0] * qb[3] - qa[1] * qb[2] + qa[2] * qb[1] - qa[3] * qb[0]
    if w.real < 0.0:
        w, x, y, z = -w, -x, -y, -z
    t2 = (x * x + y * y + z * z) / (w * w)  # tan^2(a/2)
    if abs(t2) < 1e-4:
        f = 1.0 - t2 / 3.0 + t2 * t2 / 5.0 - t2 * t2 * t2 / 7.0
    else:
        s = t2 ** 0.5
        f = np.arctan(s) / s
    c = 2.0 * f / w
    return (c * x, c * y, c * z)


# --- 3x3 matrices as row-major 9-tuples (stack-allocated, for the analytic tangents) ----------
# m = (m00, m01, m02, m10, m11, m12, m20, m21, m22); every helper works for float64 tuples.

@njit(cache=True, inline="always")
def m_skew(v):
    """skew(v): skew(v) u = v x u."""
    z = 0.0 * v[0]
    return (z, -v[2], v[1], v[2], z, -v[0], -v[1], v[0], z)


@njit(cache=True, inline="always")
def m_eye(s):
    """s I."""
    z = 0.0 * s
    return (s, z, z, z, s, z, z, z, s)


@njit(cache=True, inline="always")
def m_outer(a, b):
    """a b^T."""
    return (a[0] * b[0], a[0] * b[1], a[0] * b[2], a[1] * b[0], a[1] * b[1], a[1] * b[2],
            a[2] * b[0], a[2] * b[1], a[2] * b[2])


@njit(cache=True, inline="always")
def m_add(A, B):
    return (A[0] + B[0], A[1] + B[1], A[2] + B[2], A[3] + B[3], A[4] + B[4], A[5] + B[5],
            A[6] + B[6], A[7] + B[7], A[8] + B[8])


@njit(cache=True, inline="always")
def m_sub(A, B):
    return (A[0] - B[0], A[1] - B[1], A[2] - B[2], A[3] - B[3], A[4] - B[4], A[5] - B[5],
            A[6] - B[6], A[7] - B[7], A[8] - B[8])


@njit(cache=True, inline="always")
def m_axpy(s, A, B):
    """s A + B."""
    return (s * A[0] + B[0], s * A[1] + B[1], s * A[2] + B[2], s * A[3] + B[3], s * A[4] + B[4],
            s * A[5] + B[5], s * A[6] + B[6], s * A[7] + B[7], s * A[8] + B[8])


@njit(cache=True, inline="always")
def m_scale(s, A):
    """s A (``m_axpy(s, A, 0)`` without the additions of zero: the same values, but for the sign
    of an exact zero)."""
    return (s * A[0], s * A[1], s * A[2], s * A[3], s * A[4], s * A[5], s * A[6], s * A[7], s * A[8])


@njit(cache=True, inline="always")
def m_t(A):
    """A^T."""
    return (A[0], A[3], A[6], A[1], A[4], A[7], A[2], A[5], A[8])


@njit(cache=True, inline="always")
def m_mul(A, B):
    """A B."""
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
            A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])


@njit(cache=True, inline="always")
def m_tmul(A, B):
    """A^T B."""
    return m_mul(m_t(A), B)


@njit(cache=True, inline="always")
def m_mult(A, B):
    """A B^T."""
    return m_mul(A, m_t(B))


@njit(cache=True, inline="always")
def m_vec(A, v):
    """A v."""
    return (A[0] * v[0] + A[1] * v[1] + A[2] * v[2], A[3] * v[0] + A[4] * v[1] + A[5] * v[2],
            A[6] * v[0] + A[7] * v[1] + A[8] * v[2])


@njit(cache=True, inline="always")
def m_tvec(A, v):
    """A^T v."""
    return (A[0] * v[0] + A[3] * v[1] + A[6] * v[2], A[1] * v[0] + A[4] * v[1] + A[7] * v[2],
            A[2] * v[0] + A[5] * v[1] + A[8] * v[2])


@njit(cache=True, inline="always")
def m_sandwich(A, c):
    """A diag(c) A^T (symmetric)."""
    a00 = c[0] * A[0] * A[0] + c[1] * A[1] * A[1] + c[2] * A[2] * A[2]
    a01 = c[0] * A[0] * A[3] + c[1] * A[1] * A[4] + c[2] * A[2] * A[5]
    a02 = c[0] * A[0] * A[6] + c[1] * A[1] * A[7] + c[2] * A[2] * A[8]
    a11 = c[0] * A[3] * A[3] + c[1] * A[4] * A[4] + c[2] * A[5] * A[5]
    a12 = c[0] * A[3] * A[6] + c[1] * A[4] * A[7] + c[2] * A[5] * A[8]
    a22 = c[0] * A[6] * A[6] + c[1] * A[7] * A[7] + c[2] * A[8] * A[8]
    return (a00, a01, a02, a01, a11, a12, a02, a12, a22)


@njit(cache=True, inline="always")
def m_diag_right(A, c):
    """A diag(c)."""
    return (A[0] * c[0], A[1] * c[1], A[2] * c[2], A[3] * c[0], A[4] * c[1], A[5] * c[2],
            A[6] * c[0], A[7] * c[1], A[8] * c[2])


@njit(cache=True, inline="always")
def m_odd_even(psi, a, b):
    """I + a S + b S^2 with S = skew(psi), S^2 = psi psi^T - (psi.psi) I."""
    x = dot(psi, psi)
    d = 1.0 - b * x
    p0, p1, p2 = psi[0], psi[1], psi[2]
    return (d + b * p0 * p0, -a * p2 + b * p0 * p1, a * p1 + b * p0 * p2,
            a * p2 + b * p1 * p0, d + b * p1 * p1, -a * p0 + b * p1 * p2,
            -a * p1 + b * p2 * p0, a * p0 + b * p2 * p1, d + b * p2 * p2)


@njit(cache=True, inline="always")
def m_odd_even_dir(psi, v, a, b, da, db):
    """d/dpsi of (v + a psi x v + b psi x (psi x v)) at fixed v, with a, b functions of
    x = psi.psi and da = 2 da/dx, db = 2 db/dx:

    -a skew(v) - b (skew(psi x v) + skew(psi) skew(v)) + (da psi x v + db psi x (psi x v)) psi^T.
    With (a, b) = (sinc, c1): dR(psi)v; (c1, c2): dT v; (-c1, c2): d(T^T) v; etc.
    """
    pv = cross(psi, v)
    ppv = cross(psi, pv)
    # skew(psi) skew(v) = v psi^T - (psi.v) I
    pdv = dot(psi, v)
    w = (da * pv[0] + db * ppv[0], da * pv[1] + db * ppv[1], da * pv[2] + db * ppv[2])
    nb = -b
    return (nb * (v[0] * psi[0] - pdv) + w[0] * psi[0],
            a * v[2] + b * pv[2] + nb * v[0] * psi[1] + w[0] * psi[1],
            -a * v[1] - b * pv[1] + nb * v[0] * psi[2] + w[0] * psi[2],
            -a * v[2] - b * pv[2] + nb * v[1] * psi[0] + w[1] * psi[0],
            nb * (v[1] * psi[1] - pdv) + w[1] * psi[1],
            a * v[0] + b * pv[0] + nb * v[1] * psi[2] + w[1] * psi[2],
            a * v[1] + b * pv[1] + nb * v[2] * psi[0] + w[2] * psi[0],
            -a * v[0] - b * pv[0] + nb * v[2] * psi[1] + w[2] * psi[1],
            nb * (v[2] * psi[2] - pdv) + w[2] * psi[2])


@njit(cache=True, inline="always")
def m_quat(q):
    """R(q) of a unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


# --- quaternions as tuples ------------------------------------------------------------------------

@njit(cache=True, inline="always")
def quat_mul(p, q):
    """Hamilton product p q as a 4-tuple (R(p q) = R(p) R(q)); p, q arrays or tuples."""
    return (p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
            p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
            p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
            p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0])


@njit(cache=True)
def quat_exp(psi):
    """Unit quaternion (cos(a/2), sin(a/2)/a psi) of a rotation vector (float64)."""
    x = dot(psi, psi)
    if x < 1e-2:
        y = x / 4.0
        c = 1.0 - y / 2.0 + y * y / 24.0 - y * y * y / 720.0 + y ** 4 / 40320.0
        s = 0.5 * (1.0 - y / 6.0 + y * y / 120.0 - y * y * y / 5040.0 + y ** 4 / 362880.0)
    else:
        a = np.sqrt(x)
        c = np.cos(0.5 * a)
        s = np.sin(0.5 * a) / a
    return (c, s * psi[0], s * psi[1], s * psi[2])
