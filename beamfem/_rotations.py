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

Two forms of every kernel the elements need: numpy arrays (this part: general, used by the
model, post-processing and tests) and stack tuples (the section "Allocation-free 3-vector
kernels" below: the hot element loops; ``quat_mul_t`` is the tuple twin of ``quat_mul``).
"""
import numpy as np
from numba import njit

_SMALL = 1e-2  # |x| = |psi.psi| below which series are used (truncation < 1e-16 relative;
#                 the closed forms of the derivative coefficients cancel badly below it)
_SMALL_ATAN = 1e-4  # tan^2(a/2) below which the atan series is used (truncation < 1e-21)


@njit(cache=True, forceinline=True)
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
def quat_mul_rows(p, q):
    """Hamilton products p[i] q[i] of two (n, 4) arrays of quaternions, row by row (``quat_mul``)."""
    out = np.empty((p.shape[0], 4))
    for i in range(p.shape[0]):
        out[i] = quat_mul(p[i], q[i])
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
def quats_from_rotmats(R):
    """Unit quaternions (n, 4) of rotation matrices R (n, 3, 3): ``quat_from_rotmat`` of each."""
    out = np.empty((R.shape[0], 4))
    for k in range(R.shape[0]):
        out[k] = quat_from_rotmat(np.ascontiguousarray(R[k]))
    return out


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


@njit(cache=True, forceinline=True)
def _horner9(c, x):
    return c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * (c[4] + x * (c[5] + x * (c[6] + x * (c[7] + x * c[8])))))))


@njit(cache=True, forceinline=True)
def _dhorner9(c, x):
    """2 d/dx of the series c (8 terms kept: the 9th coefficient's derivative)."""
    return 2.0 * (c[1] + x * (2.0 * c[2] + x * (3.0 * c[3] + x * (4.0 * c[4] + x * (5.0 * c[5] + x * (
        6.0 * c[6] + x * (7.0 * c[7] + x * 8.0 * c[8])))))))


@njit(cache=True, forceinline=True)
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


# ------------------------------------------------------------------------------------------------
# Allocation-free 3-vector kernels on tuples (numba), for the hot element loops.
#
# numba keeps tuples on the stack, so these cost no heap allocation (small numpy arrays did and
# dominated the element cost).  Rotation operators are applied through cross products:
# ``S v = psi x v``, ``S^2 v = psi x (psi x v)``:
#
# * ``R(psi) v = v + sinc psi x v + c1 psi x (psi x v)``, ``R^T`` flips the sign of the odd term;
# * ``T(psi) v = v + c1 psi x v + c2 psi x (psi x v)`` (left Jacobian), ``T^T`` likewise;
# * ``T^{-1} v = v - 1/2 psi x v + c3 psi x (psi x v)``;
# * a unit quaternion (w, u) rotates ``v + 2 w u x v + 2 u x (u x v)``.
# Works for float64 and complex128 (complex-step differentiation); the scalar coefficients are
# the ones above.
# ------------------------------------------------------------------------------------------------


@njit(cache=True, forceinline=True)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, forceinline=True)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, forceinline=True)
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, forceinline=True)
def axpy(s, a, b):
    """s a + b."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@njit(cache=True, forceinline=True)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, forceinline=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, forceinline=True)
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


@njit(cache=True, forceinline=True)
def qrot(q, v):
    """R(q) v for a unit quaternion q = (w, u) (array of 4)."""
    u = (q[1], q[2], q[3])
    uv = cross(u, v)
    uuv = cross(u, uv)
    w2 = 2.0 * q[0]
    return (v[0] + w2 * uv[0] + 2.0 * uuv[0], v[1] + w2 * uv[1] + 2.0 * uuv[1],
            v[2] + w2 * uv[2] + 2.0 * uuv[2])


@njit(cache=True, forceinline=True)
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

@njit(cache=True, forceinline=True)
def m_skew(v):
    """skew(v): skew(v) u = v x u."""
    z = 0.0 * v[0]
    return (z, -v[2], v[1], v[2], z, -v[0], -v[1], v[0], z)


@njit(cache=True, forceinline=True)
def m_eye(s):
    """s I."""
    z = 0.0 * s
    return (s, z, z, z, s, z, z, z, s)


@njit(cache=True, forceinline=True)
def m_outer(a, b):
    """a b^T."""
    return (a[0] * b[0], a[0] * b[1], a[0] * b[2], a[1] * b[0], a[1] * b[1], a[1] * b[2],
            a[2] * b[0], a[2] * b[1], a[2] * b[2])


@njit(cache=True, forceinline=True)
def m_add(A, B):
    return (A[0] + B[0], A[1] + B[1], A[2] + B[2], A[3] + B[3], A[4] + B[4], A[5] + B[5],
            A[6] + B[6], A[7] + B[7], A[8] + B[8])


@njit(cache=True, forceinline=True)
def m_sub(A, B):
    return (A[0] - B[0], A[1] - B[1], A[2] - B[2], A[3] - B[3], A[4] - B[4], A[5] - B[5],
            A[6] - B[6], A[7] - B[7], A[8] - B[8])


@njit(cache=True, forceinline=True)
def m_axpy(s, A, B):
    """s A + B."""
    return (s * A[0] + B[0], s * A[1] + B[1], s * A[2] + B[2], s * A[3] + B[3], s * A[4] + B[4],
            s * A[5] + B[5], s * A[6] + B[6], s * A[7] + B[7], s * A[8] + B[8])


@njit(cache=True, forceinline=True)
def m_scale(s, A):
    """s A (``m_axpy(s, A, 0)`` without the additions of zero: the same values, but for the sign
    of an exact zero)."""
    return (s * A[0], s * A[1], s * A[2], s * A[3], s * A[4], s * A[5], s * A[6], s * A[7], s * A[8])


@njit(cache=True, forceinline=True)
def m_t(A):
    """A^T."""
    return (A[0], A[3], A[6], A[1], A[4], A[7], A[2], A[5], A[8])


@njit(cache=True, forceinline=True)
def m_mul(A, B):
    """A B."""
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
            A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])


@njit(cache=True, forceinline=True)
def m_tmul(A, B):
    """A^T B."""
    return m_mul(m_t(A), B)


@njit(cache=True, forceinline=True)
def m_mult(A, B):
    """A B^T."""
    return m_mul(A, m_t(B))


@njit(cache=True, forceinline=True)
def m_vec(A, v):
    """A v."""
    return (A[0] * v[0] + A[1] * v[1] + A[2] * v[2], A[3] * v[0] + A[4] * v[1] + A[5] * v[2],
            A[6] * v[0] + A[7] * v[1] + A[8] * v[2])


@njit(cache=True, forceinline=True)
def m_tvec(A, v):
    """A^T v."""
    return (A[0] * v[0] + A[3] * v[1] + A[6] * v[2], A[1] * v[0] + A[4] * v[1] + A[7] * v[2],
            A[2] * v[0] + A[5] * v[1] + A[8] * v[2])


@njit(cache=True, forceinline=True)
def m_sandwich(A, c):
    """A diag(c) A^T (symmetric)."""
    a00 = c[0] * A[0] * A[0] + c[1] * A[1] * A[1] + c[2] * A[2] * A[2]
    a01 = c[0] * A[0] * A[3] + c[1] * A[1] * A[4] + c[2] * A[2] * A[5]
    a02 = c[0] * A[0] * A[6] + c[1] * A[1] * A[7] + c[2] * A[2] * A[8]
    a11 = c[0] * A[3] * A[3] + c[1] * A[4] * A[4] + c[2] * A[5] * A[5]
    a12 = c[0] * A[3] * A[6] + c[1] * A[4] * A[7] + c[2] * A[5] * A[8]
    a22 = c[0] * A[6] * A[6] + c[1] * A[7] * A[7] + c[2] * A[8] * A[8]
    return (a00, a01, a02, a01, a11, a12, a02, a12, a22)


@njit(cache=True, forceinline=True)
def m_diag_right(A, c):
    """A diag(c)."""
    return (A[0] * c[0], A[1] * c[1], A[2] * c[2], A[3] * c[0], A[4] * c[1], A[5] * c[2],
            A[6] * c[0], A[7] * c[1], A[8] * c[2])


@njit(cache=True, forceinline=True)
def m_odd_even(psi, a, b):
    """I + a S + b S^2 with S = skew(psi), S^2 = psi psi^T - (psi.psi) I."""
    x = dot(psi, psi)
    d = 1.0 - b * x
    p0, p1, p2 = psi[0], psi[1], psi[2]
    return (d + b * p0 * p0, -a * p2 + b * p0 * p1, a * p1 + b * p0 * p2,
            a * p2 + b * p1 * p0, d + b * p1 * p1, -a * p0 + b * p1 * p2,
            -a * p1 + b * p2 * p0, a * p0 + b * p2 * p1, d + b * p2 * p2)


@njit(cache=True, forceinline=True)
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


@njit(cache=True, forceinline=True)
def m_quat(q):
    """R(q) of a unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


# --- quaternions as tuples ------------------------------------------------------------------------

@njit(cache=True, forceinline=True)
def quat_mul_t(p, q):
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
