"""Finite-rotation kernels (numba), written to work for float64 *and* complex128 inputs.

The complex versions make complex-step differentiation possible: every function is analytic in
its arguments (no ``abs``, ``atan2`` or branch on the value itself except through ``abs`` of a
small-argument test), so ``Im f(x + i h e_k) / h`` is the exact derivative to round-off.

Conventions
-----------
* Quaternions ``q = (w, x, y, z)`` with the scalar first; nodal triads ``Lambda = R(q)`` map
  material to spatial components, their columns are the base vectors g1, g2, g3.
* Rotation vectors ``psi`` (angle ``a = |psi|``), ``R(psi) = exp(skew(psi))``.
* ``T(psi)`` is the *left* Jacobian of the exponential map:
  ``exp(psi + dpsi) = exp(skew(T(psi) dpsi)) exp(psi)`` to first order, i.e.
  ``dR R^T = skew(T dpsi)`` and ``R^T dR = skew(T^T dpsi)``;
  ``T = I + c1 S + c2 S^2``, ``S = skew(psi)``, ``c1 = (1 - cos a)/a^2``, ``c2 = (a - sin a)/a^3``.
All scalar coefficients are functions of ``x = psi.psi`` (analytic) with Taylor series near 0.
"""
import numpy as np
from numba import njit

_SMALL = 1e-2  # |x| = |psi.psi| below which series are used (truncation < 1e-16 relative;
#                 the closed forms of the derivative coefficients cancel badly below it)
_SMALL_ATAN = 1e-4  # tan^2(a/2) below which the atan series is used (truncation < 1e-21)


@njit(cache=True, inline="always")
def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def cross3(a, b):
    out = np.empty(3, dtype=a.dtype)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(cache=True)
def skew(v):
    out = np.zeros((3, 3), dtype=v.dtype)
    out[0, 1] = -v[2]
    out[0, 2] = v[1]
    out[1, 0] = v[2]
    out[1, 2] = -v[0]
    out[2, 0] = -v[1]
    out[2, 1] = v[0]
    return out


@njit(cache=True)
def mm3(A, B):
    """3x3 matrix product by loops (BLAS calls cost more than the work at this size)."""
    out = np.zeros((3, 3), dtype=A.dtype) + 0.0 * B[0, 0]  # promotes to complex if B is
    for i in range(3):
        for k in range(3):
            a = A[i, k]
            for j in range(3):
                out[i, j] += a * B[k, j]
    return out


@njit(cache=True)
def mv3(A, v):
    out = np.zeros(3, dtype=A.dtype) + 0.0 * v[0]
    for i in range(3):
        out[i] = A[i, 0] * v[0] + A[i, 1] * v[1] + A[i, 2] * v[2]
    return out


@njit(cache=True)
def mtv3(A, v):
    """A^T v."""
    out = np.zeros(3, dtype=A.dtype) + 0.0 * v[0]
    for i in range(3):
        out[i] = A[0, i] * v[0] + A[1, i] * v[1] + A[2, i] * v[2]
    return out


# --- scalar coefficients as analytic functions of x = a^2 --------------------------------------

@njit(cache=True)
def _sinc(x):
    """sin(a)/a."""
    if abs(x) < _SMALL:
        return 1.0 - x / 6.0 + x * x / 120.0 - x * x * x / 5040.0 + x ** 4 / 362880.0
    a = np.sqrt(x)
    return np.sin(a) / a


@njit(cache=True)
def _c1(x):
    """(1 - cos a)/a^2."""
    if abs(x) < _SMALL:
        return 0.5 - x / 24.0 + x * x / 720.0 - x * x * x / 40320.0 + x ** 4 / 3628800.0
    a = np.sqrt(x)
    return (1.0 - np.cos(a)) / x


@njit(cache=True)
def _c2(x):
    """(a - sin a)/a^3."""
    if abs(x) < _SMALL:
        return 1.0 / 6.0 - x / 120.0 + x * x / 5040.0 - x * x * x / 362880.0 + x ** 4 / 39916800.0
    a = np.sqrt(x)
    return (a - np.sin(a)) / (x * a)


@njit(cache=True)
def _dc1(x):
    """(dc1/da)/a = 2 dc1/dx."""
    if abs(x) < _SMALL:
        return -1.0 / 12.0 + x / 180.0 - x * x / 6720.0 + x * x * x / 453600.0 - x ** 4 / 47900160.0
    a = np.sqrt(x)
    return np.sin(a) / (x * a) - 2.0 * (1.0 - np.cos(a)) / (x * x)


@njit(cache=True)
def _dc2(x):
    """(dc2/da)/a = 2 dc2/dx."""
    if abs(x) < _SMALL:
        return -1.0 / 60.0 + x / 1260.0 - x * x / 60480.0 + x * x * x / 4989600.0 - x ** 4 / 622702080.0
    a = np.sqrt(x)
    return (1.0 - np.cos(a)) / (x * x) - 3.0 * (a - np.sin(a)) / (x * x * a)


@njit(cache=True)
def _c3(x):
    """1/a^2 - (1 + cos a)/(2 a sin a): the S^2 coefficient of T^{-1}."""
    if abs(x) < _SMALL:
        return 1.0 / 12.0 + x / 720.0 + x * x / 30240.0 + x * x * x / 1209600.0 + x ** 4 / 47900160.0
    a = np.sqrt(x)
    return 1.0 / x - (1.0 + np.cos(a)) / (2.0 * a * np.sin(a))


# --- rotation matrices and Jacobians -----------------------------------------------------------

@njit(cache=True)
def rotmat_from_rotvec(psi):
    """R(psi) = I + sinc(a) S + c1 S^2 (Rodrigues)."""
    x = dot3(psi, psi)
    S = skew(psi)
    S2 = mm3(S, S)
    R = _sinc(x) * S + _c1(x) * S2
    for i in range(3):
        R[i, i] += 1.0
    return R


@njit(cache=True)
def tmat(psi):
    """Left Jacobian T(psi) = I + c1 S + c2 S^2 (dR R^T = skew(T dpsi))."""
    x = dot3(psi, psi)
    S = skew(psi)
    T = _c1(x) * S + _c2(x) * mm3(S, S)
    for i in range(3):
        T[i, i] += 1.0
    return T


@njit(cache=True)
def tmat_inv(psi):
    """T(psi)^{-1} = I - S/2 + c3 S^2 (valid for a < 2 pi)."""
    x = dot3(psi, psi)
    S = skew(psi)
    Ti = -0.5 * S + _c3(x) * mm3(S, S)
    for i in range(3):
        Ti[i, i] += 1.0
    return Ti


@njit(cache=True)
def tmat_dir(psi, v):
    """Directional derivative dT(psi)[v] = c1 V + c2 (V S + S V) + (psi.v)(c1'/a S + c2'/a S^2)."""
    x = dot3(psi, psi)
    S = skew(psi)
    V = skew(v)
    pv = dot3(psi, v)
    return (_c1(x) * V + _c2(x) * (mm3(V, S) + mm3(S, V))
            + pv * (_dc1(x) * S + _dc2(x) * mm3(S, S)))


# --- quaternions ------------------------------------------------------------------------------

@njit(cache=True)
def quat_mul(p, q):
    """Hamilton product p q (so R(p q) = R(p) R(q))."""
    out = np.zeros(4, dtype=p.dtype) + 0.0 * q[0]
    out[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3]
    out[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2]
    out[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1]
    out[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]
    return out


@njit(cache=True)
def quat_conj(q):
    out = q.copy()
    out[1] = -q[1]
    out[2] = -q[2]
    out[3] = -q[3]
    return out


@njit(cache=True)
def quat_from_rotvec(psi):
    """exp map: q = (cos(a/2), sin(a/2)/a psi)."""
    x = dot3(psi, psi)
    q = np.empty(4, dtype=psi.dtype)
    if abs(x) < _SMALL:
        y = x / 4.0
        c = 1.0 - y / 2.0 + y * y / 24.0 - y * y * y / 720.0 + y ** 4 / 40320.0
        s = 0.5 * (1.0 - y / 6.0 + y * y / 120.0 - y * y * y / 5040.0 + y ** 4 / 362880.0)
    else:
        a = np.sqrt(x)
        c = np.cos(0.5 * a)
        s = np.sin(0.5 * a) / a
    q[0] = c
    q[1] = s * psi[0]
    q[2] = s * psi[1]
    q[3] = s * psi[2]
    return q


@njit(cache=True)
def rotvec_from_quat(q):
    """log map: psi = 2 atan(|v|/w) v/|v| for the representative with w >= 0 (angle <= pi)."""
    w = q[0]
    v = q[1:4].copy()
    if w.real < 0.0:
        w = -w
        v = -v
    y = dot3(v, v) / (w * w)  # tan^2(a/2)
    if abs(y) < _SMALL_ATAN:
        f = 1.0 - y / 3.0 + y * y / 5.0 - y * y * y / 7.0
    else:
        s = np.sqrt(y)
        f = np.arctan(s) / s
    return (2.0 * f / w) * v


@njit(cache=True)
def rotmat_from_quat(q):
    """R(q) for a unit quaternion (no normalisation: complex-step safe)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3), dtype=q.dtype)
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@njit(cache=True)
def quat_from_rotmat(R):
    """Unit quaternion of a rotation matrix (Shepperd's method; float64 only)."""
    q = np.empty(4)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        q = -q
    return q / np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)


@njit(cache=True)
def relative_rotvec(qa, qb):
    """Material rotation vector log(R(qa)^T R(qb)), via quaternions."""
    return rotvec_from_quat(quat_mul(quat_conj(qa), qb))


# --- all coefficients at once (real arguments; the fast analytic tangents) -------------------

_SER_BUNDLE = 1.0  # x = a^2 below which the bundle uses its series (9 terms for the values, 8 and 7
#                    for dc and ddc: truncation < 1e-14 relative at x = 1); above it the closed
#                    forms cancel by at most ~50x (ddc2 at x = 1: 4e-13 relative, vs mpmath)
_SER_SINC = (1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0, -1.0 / 39916800.0,
             1.0 / 6227020800.0, -1.0 / 1307674368000.0, 1.0 / 355687428096000.0)
_SER_C1 = (0.5, -1.0 / 24.0, 1.0 / 720.0, -1.0 / 40320.0, 1.0 / 3628800.0, -1.0 / 479001600.0,
           1.0 / 87178291200.0, -1.0 / 20922789888000.0, 1.0 / 6402373705728000.0)
_SER_C2 = (1.0 / 6.0, -1.0 / 120.0, 1.0 / 5040.0, -1.0 / 362880.0, 1.0 / 39916800.0,
           -1.0 / 6227020800.0, 1.0 / 1307674368000.0, -1.0 / 355687428096000.0,
           1.0 / 121645100408832000.0)


@njit(cache=True, inline="always")
def _horner9(c, x):
    return c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * (c[4] + x * (c[5] + x * (c[6] + x * (c[7] + x * c[8])))))))


@njit(cache=True, inline="always")
def _dhorner9(c, x):
    """2 d/dx of the series c (8 terms kept: the 9th coefficient's derivative)."""
    return 2.0 * (c[1] + x * (2.0 * c[2] + x * (3.0 * c[3] + x * (4.0 * c[4] + x * (5.0 * c[5] + x * (
        6.0 * c[6] + x * (7.0 * c[7] + x * 8.0 * c[8])))))))


@njit(cache=True, inline="always")
def _ddhorner9(c, x):
    """4 d^2/dx^2 of the series c."""
    return 4.0 * (2.0 * c[2] + x * (6.0 * c[3] + x * (12.0 * c[4] + x * (20.0 * c[5] + x * (
        30.0 * c[6] + x * (42.0 * c[7] + x * 56.0 * c[8]))))))


@njit(cache=True)
def coef_bundle(x):
    """(sinc, c1, c2, dc1, dc2, ddc1, ddc2) of x = a^2 = psi.psi (float64), one sin/cos.

    sinc = sin a / a, c1 = (1 - cos a)/a^2, c2 = (a - sin a)/a^3 (R = I + sinc S + c1 S^2,
    T = I + c1 S + c2 S^2); dc = 2 dc/dx (so that d c = dc (psi.dpsi)), ddc = 2 d(dc)/dx.
    Closed forms: d sinc = c2 - c1, dc1 = (sinc - 2 c1)/x, dc2 = (c1 - 3 c2)/x,
    ddc1 = (c2 - c1 - 4 dc1)/x, ddc2 = (dc1 - 5 dc2)/x; series below ``_SER_BUNDLE``.
    The second derivatives are needed by the curvature Hessian (d^2 (T^T psi').M / dpsi^2).
    """
    if x < _SER_BUNDLE:
        return (_horner9(_SER_SINC, x), _horner9(_SER_C1, x), _horner9(_SER_C2, x),
                _dhorner9(_SER_C1, x), _dhorner9(_SER_C2, x), _ddhorner9(_SER_C1, x),
                _ddhorner9(_SER_C2, x))
    a = np.sqrt(x)
    s = np.sin(a)
    sinc = s / a
    c1 = (1.0 - np.cos(a)) / x
    c2 = (1.0 - sinc) / x
    dc1 = (sinc - 2.0 * c1) / x
    dc2 = (c1 - 3.0 * c2) / x
    return sinc, c1, c2, dc1, dc2, (c2 - c1 - 4.0 * dc1) / x, (dc1 - 5.0 * dc2) / x
